"""MJCF read as MuJoCo reads it: names as written, no namespaces, no document type, no entities.

MuJoCo's XML parser (tinyxml2) knows no namespaces: to it, ``<include xmlns="u" file="x"/>``
is an include, which it follows (includes are inlined before the schema is checked), and
``<compiler xmlns="u" meshdir="/etc"/>`` a compiler. Python's ElementTree resolves namespaces
and calls them ``{u}include`` and ``{u}compiler``, so a check that compares its tags with
``"include"`` misses them. :func:`parse_mjcf` parses with expat and no namespace processing, so
every name comes back as written, and refuses what no MJCF holds and what would make the two
parsers disagree: a namespace declaration or a prefixed name (MuJoCo's schema refuses both), a
document type declaration and any entity declaration (expat would expand an internal entity,
MuJoCo would not). Checks then compare :func:`local_name` of each name.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from xml.parsers import expat

__all__ = ["MjcfSyntaxError", "local_name", "parse_mjcf"]


class MjcfSyntaxError(ValueError):
    """The text is not well-formed XML."""


def local_name(name: str) -> str:
    """``name`` less any namespace prefix (``m:compiler`` -> ``compiler``)."""
    return name.rpartition(":")[2]


def _refuse_names(tag: str, attributes: dict[str, str], line: int) -> None:
    names = [tag, *attributes]
    for name in names:
        if ":" in name or name == "xmlns":
            raise ValueError(
                f"line {line}: <{tag}> uses an XML namespace ({name!r}); MJCF has none, and "
                "MuJoCo would read the element as if it had no namespace"
            )


def parse_mjcf(text: str | bytes) -> ElementTree.Element:
    """Parse MJCF ``text`` into elements whose tags and attribute names are as written.

    Raises:
        MjcfSyntaxError: ``text`` is not well-formed XML (the message has expat's line).
        ValueError: ``text`` holds a document type or entity declaration, or a namespace
            declaration or prefixed name; the message names the line.
    """
    parser = expat.ParserCreate()  # no namespace_separator: names stay as written
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    builder = ElementTree.TreeBuilder()

    def doctype(name: str, *_: object) -> None:
        raise ValueError(
            f"line {parser.CurrentLineNumber}: a document type declaration (<!DOCTYPE {name}>); "
            "MJCF has none, and its entities would be expanded here but not by MuJoCo"
        )

    def entity(name: str, *_: object) -> None:
        raise ValueError(f"line {parser.CurrentLineNumber}: an entity declaration ({name!r})")

    def start(tag: str, attributes: dict[str, str]) -> None:
        _refuse_names(tag, attributes, parser.CurrentLineNumber)
        builder.start(tag, attributes)

    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as error:
        raise MjcfSyntaxError(str(error)) from None
    return builder.close()
