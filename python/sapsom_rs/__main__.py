"""``python -m sapsom_rs`` is the ``sapsom`` command."""

from sapsom_rs.cli import main

raise SystemExit(main())
