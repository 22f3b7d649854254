"""MkDocs hooks: the README as the site's front page, and the top level's table of names.

``docs/index.md`` is a placeholder: the site's home page is the repository's README.md, its links
into ``docs/`` made relative to the site. ``docs/api/index.md`` gets a table of the names
``import torchreal`` holds, read from ``torchreal._API``, each linked to its home's API page, so
a name added to the top level appears there and ``mkdocs build --strict`` fails if its home page
does not document it.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TOP_LEVEL_MARKER = "<!-- top-level names -->"


def readme_as_home(readme: str) -> str:
    """The README's Markdown with its links into ``docs/`` made relative to the site's root."""
    return re.sub(r"\]\(docs/", "](", readme)


def _identifier(home: str, name: str) -> str:
    # A function named like its module file (torchreal.patterns.dichotomy) is documented at
    # the file's path: the package attribute is the function, the dotted path the module.
    if importlib.util.find_spec(f"{home}.{name}") is not None:
        return f"{home}.{name}.{name}"
    return f"{home}.{name}"


def top_level_table() -> str:
    """A Markdown table of ``torchreal._API``: each name, linked to its home's page."""
    import torchreal

    lines = ["| name | home |", "| --- | --- |"]
    for name, home in sorted(torchreal._API.items()):
        lines.append(f"| [`torchreal.{name}`][{_identifier(home, name)}] | `{home}` |")
    return "\n".join(lines)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """Swap the home page for the README, and fill the top level's table."""
    if page.file.src_uri == "index.md":
        return readme_as_home((ROOT / "README.md").read_text(encoding="utf-8"))
    if TOP_LEVEL_MARKER in markdown:
        return markdown.replace(TOP_LEVEL_MARKER, top_level_table())
    return markdown
