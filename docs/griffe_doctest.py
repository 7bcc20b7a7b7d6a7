"""A griffe extension of the documentation site (mkdocs.yml, the python handler's
``extensions``): doctest examples in docstrings become ``pycon`` code blocks.

A docstring's ``>>>`` lines, with their ``...`` continuations and the output up to
the next blank line, would otherwise render as nested Markdown quotes.
"""

from __future__ import annotations

from typing import Any

import griffe


def fence_doctests(text: str) -> str:
    """``text`` with every doctest run wrapped in a fenced ``pycon`` block."""
    out: list[str] = []
    in_run = False
    in_fence = False
    for line in text.split("\n"):
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        if not in_fence and not in_run and line.lstrip().startswith(">>>"):
            out.append("```pycon")
            in_run = True
        elif in_run and not line.strip():
            out.append("```")
            in_run = False
        out.append(line)
    if in_run:
        out.append("```")
    return "\n".join(out)


class DoctestFences(griffe.Extension):
    """Fences the doctests of every object's docstring."""

    def on_instance(self, *, obj: griffe.Object, **_: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = fence_doctests(obj.docstring.value)
