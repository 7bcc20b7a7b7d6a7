"""mkdocs hooks of the documentation site (mkdocs.yml, ``hooks:``).

The docstrings name other objects with Sphinx roles (``:class:`Planner```), which
Markdown renders as the role's text before the code span; the reader only needs the
code span, so the role's text is dropped from every rendered page.

BENCHMARKS.md and TUNING.md live at the repository's root, where a code host shows
them, and are pages of the site too (docs/benchmarks.md, docs/tuning.md include
them). Their links are written from the root (``TUNING.md#...``,
``docs/results/tasks.md``), so the include is expanded here with each link
rewritten to the page the site has for it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

_ROLE = re.compile(r":(?:py:)?(?:class|meth|func|data|mod|attr|exc|obj|const):(<code[^>]*>)~?")
_ROOT = Path(__file__).resolve().parents[1]
#: The root files the site shows, and their pages.
_ROOT_PAGES = {"BENCHMARKS.md": "benchmarks.md", "TUNING.md": "tuning.md"}
_INCLUDE = re.compile(r'^--8<-- "(BENCHMARKS\.md|TUNING\.md)"$', re.MULTILINE)
_LINK = re.compile(r"\]\((BENCHMARKS\.md|TUNING\.md|docs/)")


def _from_root(text: str) -> str:
    """``text`` (a root file) with its links made relative to docs/."""
    return _LINK.sub(lambda m: "](" + _ROOT_PAGES.get(m.group(1), ""), text)


def on_page_markdown(markdown: str, **_: Any) -> str:
    """The page's Markdown with the root files it includes expanded."""
    return _INCLUDE.sub(lambda m: _from_root((_ROOT / m.group(1)).read_text()), markdown)


def on_page_content(html: str, **_: Any) -> str:
    """The page's HTML without Sphinx role prefixes before code spans."""
    return _ROLE.sub(r"\1", html)
