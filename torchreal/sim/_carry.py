"""What a structure's description can carry: the MJCF's text, its includes inlined, no other file.

A :class:`~torchreal.sim.StructureDescription` keeps the MJCF as one text, so that a model
directory rebuilds the structure anywhere. An ``<include>`` is carried (MuJoCo inlines it), as
long as it lies inside the config's folder or the MJCF's own; any other file the model loads
(a mesh, a texture, a height field, a skin, a flex mesh, an attached model) cannot be carried,
whatever folder the job runs from, and whether the file exists or not.

:func:`check_carried` reads the XML itself, before MuJoCo opens anything, so the refusal is the
same from every working directory and names the file, where MuJoCo would say only "Error
opening file". Paths resolve as MuJoCo resolves them: an include relative to the main file's
folder, else the including file's; an asset relative to the compiler's ``meshdir`` (meshes,
skins, height fields) or ``texturedir`` (textures), themselves relative to the main file's
folder, ``assetdir`` setting both. Names are read as MuJoCo reads them, with no namespaces
(:mod:`torchreal.sim._xml`): ``<include xmlns="u" file=...>`` is an include to MuJoCo, so a
namespace is refused rather than let an element slip past the check.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path

from torchreal.sim._xml import MjcfSyntaxError, parse_mjcf

__all__ = ["check_carried"]

_TEXTURE_FILES = ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback")
_ASSET_FILES = {
    "mesh": ("meshdir", ("file",)),
    "skin": ("meshdir", ("file",)),
    "hfield": ("meshdir", ("file",)),
    "flexcomp": ("meshdir", ("file",)),
    "texture": ("texturedir", _TEXTURE_FILES),
    "model": (None, ("file",)),
}
"""Elements that load a file: the compiler's folder attribute for it, and the file attributes."""


def _parse(path: Path, where: str) -> ElementTree.Element:
    try:
        return parse_mjcf(path.read_bytes())
    except MjcfSyntaxError as error:
        raise ValueError(f"{where}: {str(path)!r} is not well-formed XML: {error}") from None
    except OSError as error:
        raise ValueError(f"{where}: cannot read {str(path)!r}: {error}") from None
    except ValueError as error:  # a declaration or a namespace
        raise ValueError(f"{where}: {str(path)!r}, {error}") from None


def _inside(path: Path, roots: Sequence[Path]) -> bool:
    return any(path.is_relative_to(root) for root in roots)


def _files(
    path: Path, main: Path, roots: Sequence[Path], where: str, seen: tuple[Path, ...]
) -> list[tuple[ElementTree.Element, Path]]:
    """``path``'s elements, includes followed (and checked), each with the file it came from."""
    elements = []
    for element in _parse(path, where).iter():
        elements.append((element, path))
        if element.tag != "include":
            continue
        name = element.get("file")
        if not name:
            raise ValueError(f"{where}: an <include> in {str(path)!r} names no file")
        candidates = [Path(name)] if Path(name).is_absolute() else [main / name, path.parent / name]
        found = next((c.resolve() for c in candidates if c.is_file()), None)
        if found is None:
            raise ValueError(f"{where}: {str(path)!r} includes {name!r}, which is not there")
        if not _inside(found, roots):
            folders = " or ".join(repr(str(root)) for root in roots)
            raise ValueError(
                f"{where}: {str(path)!r} includes {str(found)!r}, outside {folders}; a structure "
                "carries includes from the config's folder and the MJCF's only: move the file "
                "there"
            )
        if found in seen:
            raise ValueError(f"{where}: {str(found)!r} includes itself")
        elements.extend(_files(found, main, roots, where, (*seen, found)))
    return elements


def check_carried(
    path: str | Path, *, config_dir: str | Path | None = None, where: str = "mjcf"
) -> None:
    """Refuse an MJCF that needs a file its description cannot carry, naming the file.

    Args:
        path: the main MJCF file.
        config_dir: the config's folder; includes may lie in it or in the MJCF's folder.
        where: the config key, for messages.

    Raises:
        ValueError: the file (or an include) is not well-formed XML, an include is missing,
            lies outside both folders or includes itself, or an element loads a file (mesh,
            texture, height field, skin, flex mesh, attached model).
    """
    main = Path(path).resolve()
    roots = [main.parent]
    if config_dir is not None and Path(config_dir).resolve() != main.parent:
        roots.append(Path(config_dir).resolve())
    elements = _files(main, main.parent, roots, where, (main,))
    folders = {"meshdir": main.parent, "texturedir": main.parent}
    for element, _ in elements:
        if element.tag == "compiler":
            for attribute in ("assetdir", "meshdir", "texturedir"):
                if element.get(attribute) is not None:
                    targets = ("meshdir", "texturedir") if attribute == "assetdir" else (attribute,)
                    for target in targets:
                        folders[target] = main.parent / element.get(attribute, "")
    for element, source in elements:
        if element.tag not in _ASSET_FILES:
            continue
        folder_key, attributes = _ASSET_FILES[element.tag]
        for attribute in attributes:
            name = element.get(attribute)
            if not name:
                continue
            folder = folders[folder_key] if folder_key else main.parent
            file = (folder / name).resolve()  # an absolute name stays itself
            named = f" name={element.get('name')!r}" if element.get("name") else ""
            label = f"<{element.tag}{named}>"
            raise ValueError(
                f"{where}: the MJCF at {str(main)!r} needs the file {str(file)!r} ({label} "
                f"{attribute}={name!r} in {str(source)!r}), and a structure carries the MJCF's "
                "text only, so a model directory could not rebuild it; replace the "
                f"{element.tag} with primitive geoms or inline data"
            )
