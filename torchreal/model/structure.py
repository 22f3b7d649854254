"""The structure's description as a model directory holds it: MJCF text that names no file.

``structure.json`` (:class:`~torchreal.sim.StructureDescription`'s file) carries the MJCF text the
structure is built from. MuJoCo would open any file the text names: an ``<include>``, a mesh, a
texture, a height field, relative to a ``<compiler meshdir=...>``, ``texturedir`` or
``assetdir``. A model directory must read nothing outside itself, so :func:`read_structure`
refuses, before MuJoCo sees the text, a ``mjcf`` field that is not an MJCF document (a path to
one, say), a document type declaration (MuJoCo's parser has none; Python's would expand its
entities), and every element that names a file: an ``include``, any attribute whose name begins
with ``file`` (``file``, ``fileright``, ...), and the compiler's directories.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

from torchreal.model.manifest import STRUCTURE, ModelDirectoryError, read_json
from torchreal.sim import StructureDescription

__all__ = ["check_mjcf_names_no_file", "read_structure"]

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
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ModelDirectoryError(
            f"{where}: field mjcf must hold MJCF text, not a file name or other text "
            f"(not XML: {error}; received {text!r:.80})"
        ) from None
    if root.tag != "mujoco":
        raise ModelDirectoryError(
            f"{where}: field mjcf must be a <mujoco> document, its root is <{root.tag}>"
        )
    for element in root.iter():
        if element.tag == "include":
            raise ModelDirectoryError(
                f"{where}: field mjcf has an <include> (of {element.get('file')!r}); a model "
                "directory's MJCF is whole, it reads no other file"
            )
        for name, value in element.attrib.items():
            names_file = name.startswith("file") or (
                element.tag == "compiler" and name in _COMPILER_DIRECTORIES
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
    data = read_json(path)
    if isinstance(data, dict):
        check_mjcf_names_no_file(data.get("mjcf"), where=path.name)
    try:
        return StructureDescription.from_dict(data, where=path.name)
    except (ValueError, TypeError) as error:
        raise ModelDirectoryError(str(error)) from None
