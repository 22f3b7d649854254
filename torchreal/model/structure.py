"""The structure's description as a model directory holds it: MJCF text that names no file.

``structure.json`` (:class:`~torchreal.sim.StructureDescription`'s file) carries the MJCF text the
structure is built from. MuJoCo would open any file the text names: an ``<include>``, a mesh, a
texture, a height field, relative to a ``<compiler meshdir=...>``, ``texturedir`` or
``assetdir``. A model directory must read nothing outside itself, so :func:`read_structure`
refuses, before MuJoCo sees the text, a ``mjcf`` field that is not an MJCF document (a path to
one, say), a document type or entity declaration (MuJoCo's parser has none; Python's would
expand its entities), a namespace (MuJoCo reads ``<compiler xmlns="u" meshdir=...>`` as a
compiler, ElementTree as another element), and every element that names a file: an
``include``, any attribute whose name begins with ``file`` (``file``, ``fileright``, ...), and
the compiler's directories. Names are compared as MuJoCo reads them
(:func:`~torchreal.sim._xml.parse_mjcf`), less any prefix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torchreal.model.manifest import STRUCTURE, ModelDirectoryError, parse_json, read_json
from torchreal.sim import StructureDescription
from torchreal.sim._xml import MjcfSyntaxError, local_name, parse_mjcf

__all__ = ["check_mjcf_names_no_file", "parse_structure", "read_structure"]

_COMPILER_DIRECTORIES = ("meshdir", "texturedir", "assetdir")


def check_mjcf_names_no_file(text: object, *, where: str = STRUCTURE) -> None:
    """Refuse MJCF ``text`` that is not an MJCF document or that names a file.

    Raises:
        ModelDirectoryError: ``text`` is not a string holding one ``<mujoco>`` document, holds a
            document type declaration, or has an element that makes MuJoCo open a file; the
            message names ``where``, the element and the attribute.
    """
    if not isinstance(text, str):
        raise ModelDirectoryError(f"{where}: field mjcf must be MJCF text, received {text!r:.80}")
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ModelDirectoryError(f"{where}: field mjcf holds a document type declaration")
    try:
        root = parse_mjcf(text)
    except MjcfSyntaxError as error:
        raise ModelDirectoryError(
            f"{where}: field mjcf must hold MJCF text, not a file name or other text "
            f"(not XML: {error}; received {text!r:.80})"
        ) from None
    except ValueError as error:  # a declaration or a namespace
        raise ModelDirectoryError(f"{where}: field mjcf: {error}") from None
    if root.tag != "mujoco":
        raise ModelDirectoryError(
            f"{where}: field mjcf must be a <mujoco> document, its root is <{root.tag}>"
        )
    for element in root.iter():
        tag = local_name(element.tag)
        if tag == "include":
            raise ModelDirectoryError(
                f"{where}: field mjcf has an <include> (of {element.get('file')!r}); a model "
                "directory's MJCF is whole, it reads no other file"
            )
        for name, value in element.attrib.items():
            names_file = local_name(name).startswith("file") or (
                tag == "compiler" and local_name(name) in _COMPILER_DIRECTORIES
            )
            if names_file:
                raise ModelDirectoryError(
                    f"{where}: field mjcf has <{element.tag} {name}={value!r}>; a model "
                    "directory's MJCF names no file, it reads nothing outside the directory"
                )


def read_structure(path: Path) -> StructureDescription:
    """Read a model directory's ``structure.json``, its MJCF checked to name no file.

    Raises:
        ModelDirectoryError: the file is not bounded JSON (:func:`~torchreal.model.manifest.
            read_json`), its MJCF is refused by :func:`check_mjcf_names_no_file`, or a field
            is malformed; the message names the file.
    """
    return _structure_from_data(read_json(path), where=path.name)


def parse_structure(data: bytes, *, where: str = STRUCTURE) -> StructureDescription:
    """``structure.json``'s bytes, already read (and checked against the manifest), parsed.

    Raises:
        ModelDirectoryError: as :func:`read_structure`.
    """
    return _structure_from_data(parse_json(data, where), where=where)


def _structure_from_data(data: Any, *, where: str = STRUCTURE) -> StructureDescription:
    """A description from ``structure.json``'s parsed JSON, its MJCF checked to name no file."""
    if isinstance(data, dict):
        check_mjcf_names_no_file(data.get("mjcf"), where=where)
    try:
        return StructureDescription.from_dict(data, where=where)
    except (ValueError, TypeError) as error:
        raise ModelDirectoryError(str(error)) from None
