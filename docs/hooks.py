"""mkdocs hooks of the documentation site (mkdocs.yml, ``hooks:``).

The docstrings name other objects with Sphinx roles (``:class:`Planner```), which
Markdown renders as the role's text before the code span; the reader only needs the
code span, so the role's text is dropped from every rendered page.
"""

from __future__ import annotations

import re
from typing import Any

_ROLE = re.compile(r":(?:py:)?(?:class|meth|func|data|mod|attr|exc|obj|const):(<code[^>]*>)~?")


def on_page_content(html: str, **_: Any) -> str:
    """The page's HTML without Sphinx role prefixes before code spans."""
    return _ROLE.sub(r"\1", html)
