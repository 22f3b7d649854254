"""A griffe extension for the docs: torchreal's reStructuredText roles, rendered as Markdown.

The package's Google-style docstrings write maths and cross-references the Sphinx way
(``:math:`x```, ``.. math::`` blocks, ``:func:`name```, ``:class:`~torchreal.sim.Structure```),
which mkdocstrings would show as literal text. This rewrites each docstring once the whole
package is loaded: maths to arithmatex's ``$...$`` and ``$$...$$``, cross-references to optional
autorefs (a link where the target is rendered on an API page, plain code where it is not, so a
reference to a private helper never breaks ``mkdocs build --strict``). The docstrings in the
code stay as they are.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`")
_MATH = re.compile(r":math:`([^`]+)`")
_DIRECTIVE = re.compile(r"^(\s*)\.\. math::\s*(.*)$")


def _math_blocks(text: str) -> str:
    """``.. math::`` and its indented body as ``$$`` blocks, one per equation."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        match = _DIRECTIVE.match(lines[i])
        if not match:
            out.append(lines[i])
            i += 1
            continue
        indent = len(match.group(1))
        body = [match.group(2).strip()]  # ``.. math:: x`` holds its equation on the line
        i += 1
        while i < len(lines) and (
            not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > indent
        ):
            body.append(lines[i].strip())
            i += 1
        # Equations set apart by blank lines are separate display blocks, as in the source.
        groups: list[list[str]] = [[]]
        for line in body:
            if line:
                groups[-1].append(line)
            elif groups[-1]:
                groups.append([])
        for group in (g for g in groups if g):
            if out and out[-1].strip():
                out.append("")
            # At the left margin: Markdown takes an indented $$ for a paragraph's text (the
            # package's indented equations sit under two- or three-space list items).
            out += ["$$", " ".join(group), "$$", ""]
    return "\n".join(out)


def _lookup(root: griffe.Object, path: str) -> bool:
    try:
        root.modules_collection[path]
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return False
    return True


def _target(obj: griffe.Object, name: str) -> str | None:
    """The dotted path ``name`` means in ``obj``'s docstring, if the package has it."""
    name = name.rstrip("()")
    scopes = [obj, obj.parent, obj.module, obj.package]
    candidates = [name] + [f"{scope.path}.{name}" for scope in scopes if scope is not None]
    for candidate in candidates:
        if _lookup(obj, candidate):
            return candidate
    return None


def _rewrite(obj: griffe.Object, text: str) -> str:
    def role(match: re.Match[str]) -> str:
        short, name = match.group(1) == "~", match.group(2)
        shown = name.rstrip("()").rsplit(".", 1)[-1] if short else name
        target = _target(obj, name)
        if target is None:
            return f"`{shown}`"
        return f'<autoref identifier="{target}" optional><code>{shown}</code></autoref>'

    text = _math_blocks(text)
    text = _MATH.sub(lambda m: f"${m.group(1).strip()}$", text)
    return _ROLE.sub(role, text)


def _walk(obj: griffe.Object, seen: set[str]) -> None:
    if obj.path in seen:
        return
    seen.add(obj.path)
    if obj.docstring is not None:
        obj.docstring.value = _rewrite(obj, obj.docstring.value)
    for member in obj.members.values():
        if not member.is_alias:
            _walk(member, seen)  # type: ignore[arg-type]


class RestructuredTextRoles(griffe.Extension):
    """Rewrite every docstring of a loaded package from Sphinx roles to Markdown."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk the package once it is loaded, every module of it visible to the lookups."""
        _walk(pkg, set())
