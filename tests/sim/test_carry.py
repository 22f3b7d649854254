"""An MJCF's description carries its text and its includes, and refuses any other file by name."""

import struct

import mujoco
import numpy as np
import pytest

from torchreal.sim import StructureDescription

BODY = """
    <body name="arm">
      <joint name="root" type="hinge" axis="0 1 0" stiffness="40"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05" mass="1"/>
      {extra}
    </body>
"""


def _model(*, asset="", extra="", compiler="", before=""):
    return f"""<mujoco>
  {compiler}
  {before}
  <asset>{asset}</asset>
  <worldbody>{BODY.format(extra=extra)}</worldbody>
</mujoco>
"""


def _tetrahedron_stl(path):
    """A binary STL MuJoCo can compile: four triangles."""
    corners = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    blob = bytearray(80) + struct.pack("<I", len(faces))
    for face in faces:
        blob += struct.pack("<3f", 0, 0, 0) + corners[list(face)].tobytes() + b"\0\0"
    path.write_bytes(bytes(blob))


def _describe(folder, name="model.xml"):
    return StructureDescription.from_config(
        {
            "mjcf": name,
            "joints": ["root"],
            "sensors": ["qvel:root"],
            "initial": {"qpos": {"root": 0.1}},
            "knots": [0.1, 0.2],
            "upper": 1.0,
            "duration": 1.0,
        },
        base_dir=folder,
        where="data.structure",
    )


MESH = '<mesh name="part" file="part.stl"/>'
MESH_GEOM = '<geom type="mesh" mesh="part" pos="1 0 0"/>'


def test_a_mesh_is_refused_by_name_even_where_mujoco_would_find_it(tmp_path, monkeypatch):
    (tmp_path / "model.xml").write_text(_model(asset=MESH, extra=MESH_GEOM))
    _tetrahedron_stl(tmp_path / "part.stl")
    mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))  # MuJoCo compiles it here
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for folder in (tmp_path, elsewhere):  # the job run from the MJCF's folder, then elsewhere
        monkeypatch.chdir(folder)
        with pytest.raises(ValueError) as refused:
            _describe(tmp_path)
        message = str(refused.value)
        assert message.startswith("data.structure.mjcf: the MJCF at ")
        assert f"needs the file {str((tmp_path / 'part.stl').resolve())!r}" in message
        assert "<mesh name='part'> file='part.stl'" in message


@pytest.mark.parametrize(
    ("asset", "compiler", "named"),
    [
        (MESH, "", "part.stl"),  # and no such file: still our sentence, not MuJoCo's
        ('<texture name="t" type="2d" file="wood.png"/>', "", "wood.png"),
        ('<texture name="sky" type="skybox" fileup="up.png"/>', "", "up.png"),
        ('<hfield name="h" file="terrain.png" size="1 1 1 1"/>', "", "terrain.png"),
        ('<skin file="skin.skn"/>', "", "skin.skn"),
        (MESH, '<compiler meshdir="../shared/meshes"/>', "../shared/meshes/part.stl"),
        (MESH, '<compiler assetdir="/opt/assets"/>', "/opt/assets/part.stl"),
        ('<mesh name="part" file="/opt/meshes/part.stl"/>', "", "/opt/meshes/part.stl"),
    ],
)
def test_files_a_description_cannot_carry_are_refused_naming_them(tmp_path, asset, compiler, named):
    (tmp_path / "model.xml").write_text(_model(asset=asset, compiler=compiler))
    with pytest.raises(ValueError, match="needs the file") as refused:
        _describe(tmp_path)
    assert f"needs the file {str((tmp_path / named).resolve())!r}" in str(refused.value)
    assert "Error opening file" not in str(refused.value)


def test_includes_in_the_folder_are_inlined_and_outside_it_refused(tmp_path):
    configs = tmp_path / "configs"
    (configs / "parts").mkdir(parents=True)
    (configs / "parts" / "tip.xml").write_text(
        '<mujoco><worldbody><body name="tip" pos="2 0 0"><geom size="0.1" mass="1"/>'
        "</body></worldbody></mujoco>"
    )
    (configs / "model.xml").write_text(_model(before='<include file="parts/tip.xml"/>'))
    description = _describe(configs)
    assert 'name="tip"' in description.mjcf and "include" not in description.mjcf
    (configs / "parts" / "tip.xml").unlink()  # the text carries it
    assert description.build().mj_model.nbody == 3

    (tmp_path / "shared.xml").write_text("<mujoco><option timestep='0.01'/></mujoco>")
    (configs / "model.xml").write_text(_model(before='<include file="../shared.xml"/>'))
    with pytest.raises(
        ValueError, match=r"includes '.*shared.xml', outside '[^']*configs'; a structure"
    ):
        _describe(configs)
    (configs / "model.xml").write_text(_model(before='<include file="missing.xml"/>'))
    with pytest.raises(ValueError, match="includes 'missing.xml', which is not there"):
        _describe(configs)


def test_an_include_brings_its_own_files_under_the_same_check(tmp_path):
    (tmp_path / "assets.xml").write_text(f"<mujoco><asset>{MESH}</asset></mujoco>")
    (tmp_path / "model.xml").write_text(_model(before='<include file="assets.xml"/>'))
    with pytest.raises(ValueError, match=r"needs the file .*part.stl.* in '.*assets.xml'"):
        _describe(tmp_path)


def test_xml_that_is_not_well_formed_is_named(tmp_path):
    (tmp_path / "model.xml").write_text("<mujoco><worldbody></mujoco>")
    with pytest.raises(ValueError, match="model.xml' is not well-formed XML"):
        _describe(tmp_path)


@pytest.mark.parametrize(
    "element",
    [
        '<include xmlns="urn:x" file="../shared.xml"/>',
        '<m:include xmlns:m="urn:x" file="../shared.xml"/>',
        '<compiler xmlns="urn:x" meshdir="/etc"/>',
    ],
)
def test_a_namespace_cannot_hide_an_element_from_the_check(tmp_path, element):
    # MuJoCo reads names as written: <include xmlns="urn:x" file=...> is an include it follows
    # (ElementTree would call it {urn:x}include), so an outside file would be built unchecked.
    configs = tmp_path / "configs"
    configs.mkdir()
    (tmp_path / "shared.xml").write_text(
        '<mujoco><worldbody><body name="other"><geom size="0.1" mass="1"/></body></worldbody>'
        "</mujoco>"
    )
    (configs / "model.xml").write_text(_model(before=element))
    with pytest.raises(ValueError, match=r"model.xml', line \d+: <[a-z:]+> uses an XML namespace"):
        _describe(configs)


def test_a_document_type_declaration_is_refused_by_line(tmp_path):
    text = '<!DOCTYPE m [<!ENTITY part SYSTEM "/etc/hostname">]>\n' + _model()
    (tmp_path / "model.xml").write_text(text)
    with pytest.raises(ValueError, match="model.xml', line 1: a document type declaration"):
        _describe(tmp_path)
