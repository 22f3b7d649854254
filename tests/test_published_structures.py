"""Published MJCF models trained as they ship: gravity, slide joints, a shared unknown, pendulums.

Gymnasium's ``inverted_double_pendulum.xml`` has no sensor and no keyframe; hung below its cart
(``initial``) it is a double pendulum whose swing gravity governs, on a cart that slides. The
job trains it end to end once; the other structures (the unknown at the slide joint, one unknown
shared by both hinges, a single pendulum written in the style of DeepMind's ``pendulum.xml``)
go through the release probe and the dichotomy, the steps where a structure's kind matters.
"""

import functools
import json
import re
import shutil
from importlib import resources

import numpy as np
import pytest

from torchreal.features import log_power_features
from torchreal.inference import realize
from torchreal.lightning.job import main
from torchreal.model import load_model
from torchreal.patterns import dichotomy
from torchreal.sim import APPENDAGE_MJCF, StructureDescription

pytest.importorskip("gymnasium", reason="the published models ship with gymnasium (dev extra)")
ASSETS = resources.files("gymnasium") / "envs" / "mujoco" / "assets"
DOUBLE_PENDULUM = ASSETS / "inverted_double_pendulum.xml"

TINY = """
repeats: 1
trainer: {max_epochs: 2, logger: false, enable_progress_bar: false}
data:
  structure:
    mjcf: inverted_double_pendulum.xml   # Gymnasium's, as it ships
    joints: [hinge]
    sensors: ["qvel:hinge"]
    initial: {qpos: {hinge: 2.94}}       # hanging, 0.2 rad off the vertical
    knots: [0.25, 0.5, 0.75, 1.0]        # pole rates, rad/s; the swing peaks at 0.76
    upper: 2.0                           # f(w) <= 2 |w| N m
    duration: 8.0
  features: {window: 3.1}                # two periods of the 0.65 Hz swing
  samples_per_region: 6
  max_regions: 3
  num_test: 6
  fine_knots: 8
  batch_size: 8
  progress: false
model: {exemplars_per_class: 2, copies: 1}
"""

# A pendulum in the style of DeepMind Control's pendulum.xml: a massless-looking pole and a bob,
# hung from the world, its only restoring torque gravity's.
PENDULUM = """
<mujoco model="pendulum">
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="pole" pos="0 0 2">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.005"/>
      <geom name="pole" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="0.1"/>
      <geom name="mass" type="sphere" pos="0 0 -0.5" size="0.05" mass="1"/>
    </body>
  </worldbody>
</mujoco>
"""

STRUCTURES = {
    "the unknown at the slide joint": {
        "mjcf": str(DOUBLE_PENDULUM),
        "joints": ["slider"],
        "sensors": ["qacc:slider"],
        "initial": {"qpos": {"hinge": 2.94}},
        "knots": [0.05, 0.1, 0.15, 0.2],  # cart rates, m/s; they peak at 0.18
        "upper": 20.0,  # N s/m
    },
    "one unknown shared by two hinges": {
        "mjcf": str(DOUBLE_PENDULUM),
        "joints": ["hinge", "hinge2"],
        "sensors": ["qvel:hinge", "qvel:hinge2"],
        "initial": {"qpos": {"hinge": 2.94}},
        "knots": [0.25, 0.5, 0.75, 1.0],
        "upper": 1.0,
    },
    "a pendulum that gravity swings": {
        "mjcf": "pendulum.xml",
        "joints": ["hinge"],
        "sensors": ["qacc:hinge"],
        "initial": {"qpos": {"hinge": 0.5}},
        "knots": [0.4, 0.8, 1.2, 1.6],  # rad/s; the swing peaks at 1.9
        "upper": 0.5,
    },
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    configs = tmp_path_factory.mktemp("configs")
    shutil.copy(DOUBLE_PENDULUM, configs / "inverted_double_pendulum.xml")
    (configs / "tiny.yaml").write_text(TINY)
    work = tmp_path_factory.mktemp("work")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(work)
        main(
            ["--config", str(configs / "tiny.yaml"), "--output-dir", str(work / "model")]
            + ["--data.cache_dir", str(work / "cache")]
        )
    return work / "model", configs


def test_the_job_trains_a_published_model_as_it_ships(trained):
    out, configs = trained
    assert (configs / "inverted_double_pendulum.xml").read_bytes() == DOUBLE_PENDULUM.read_bytes()
    results = json.loads((out / "results.json").read_text())
    assert results["num_classes"] == 3
    model = load_model(out)
    assert model.structure.options["sensors"] == ["qvel:hinge"]
    assert model.structure.options["initial"] == {"qpos": {"hinge": 2.94}}
    shutil.rmtree(configs)  # the model directory rebuilds it from the text it kept
    structure = model.build_structure(nthread=1)
    centres = np.array([region.centre for region in model.partition.regions])
    hits = sum(
        realize(response, model).class_index == c
        for c, response in enumerate(structure.simulate(centres))
    )
    assert hits >= 2


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_each_kind_of_structure_designs_classes_like_the_station(tmp_path, name):
    (tmp_path / "pendulum.xml").write_text(PENDULUM)
    description = StructureDescription.from_config(
        {**STRUCTURES[name], "duration": 8.0}, base_dir=tmp_path
    )  # the release probe passes
    structure = description.build(nthread=1)
    space = structure.parameter_space
    assert structure.step_ratio(space.upper)[0] < 0.1
    responses = structure.simulate(np.stack([space.lower, space.upper]))
    decay = np.abs(responses[:, -100:]).max(axis=1) / np.abs(responses[:, :100]).max(axis=1)
    assert decay[1] < 0.5 * decay[0]  # the unknown damps the swing
    window = 2.8 if "pendulum" in name else 3.1  # two periods of the swing
    designed = dichotomy(
        space,
        structure.simulate,
        samples_per_region=6,
        max_regions=3,
        features=functools.partial(log_power_features, dt=structure.dt, window=window),
        seed=0,
    )
    whole = designed.threshold / designed.info["relative_threshold"]
    assert designed.num_classes == 3
    assert np.all(designed.variations < 0.7 * whole)  # classes tighter than the space


def test_gravity_sets_the_pendulums_frequency_and_without_it_nothing_moves(tmp_path):
    swing = {**STRUCTURES["a pendulum that gravity swings"], "duration": 20.0}
    swing["initial"] = {"qpos": {"hinge": 0.05}}  # small: the linear frequency holds to 2e-4
    (tmp_path / "pendulum.xml").write_text(PENDULUM)
    structure = StructureDescription.from_config(swing, base_dir=tmp_path).build(nthread=1)
    # sqrt(m g l / I) by hand: a 0.1 kg rod of 0.5 m and a 1 kg ball of radius 0.05 at its end.
    inertia = 0.1 * 0.5**2 / 3 + 1.0 * (0.4 * 0.05**2 + 0.5**2)
    frequency = np.sqrt(9.81 * (0.1 * 0.25 + 1.0 * 0.5) / inertia) / (2 * np.pi)
    response = structure.simulate(structure.parameter_space.lower)
    spectrum = np.abs(np.fft.rfft(response - response.mean(), 8 * response.size))
    peak = np.fft.rfftfreq(8 * response.size, structure.dt)[np.argmax(spectrum)]
    assert peak == pytest.approx(frequency, abs=1 / (8 * 20.0))  # one bin of the padded FFT
    (tmp_path / "pendulum.xml").write_text(PENDULUM.replace("0 0 -9.81", "0 0 0"))
    with pytest.raises(ValueError, match="the structure does not move at the release"):
        StructureDescription.from_config(swing, base_dir=tmp_path)


REACHER = str(ASSETS / "reacher.xml")
MESH = (
    '<mujoco><asset><mesh name="part" file="part.stl"/></asset><worldbody><body>'
    '<joint name="root"/><geom type="mesh" mesh="part"/></body></worldbody></mujoco>'
)


@pytest.mark.parametrize(
    ("structure", "message"),
    [
        pytest.param(
            "{mjcf: boom.xml, joints: [root], sensors: [tip_angacc], knots: [0.1], "
            "keyframe: released, initial: {qpos: {root: 0.1}}}",
            "data.structure: keyframe and initial both set the start",
            id="keyframe-and-initial",
        ),
        pytest.param(
            f"{{mjcf: {REACHER}, joints: [joint0], sensors: ['qvel:joint0'], knots: [0.5]}}",
            "data.structure: the structure does not move at the release",
            id="at-rest",
        ),
        pytest.param(
            "{mjcf: mesh.xml, joints: [root], sensors: ['qvel:root'], knots: [0.5]}",
            "data.structure.mjcf: the MJCF at .* needs the file .*part.stl",
            id="mesh",
        ),
        pytest.param(
            "{mjcf: boom.xml, joints: [root], sensors: ['qvel:nope'], knots: [0.1]}",
            "data.structure: sensors: 'qvel:nope': the model has no joint named 'nope'",
            id="no-such-joint",
        ),
        pytest.param(
            "{mjcf: boom.xml, joints: [root], sensors: [tip_angacc], knots: [0.1], "
            "initial: {qpos: [0.1]}}",
            "data.structure.initial must be a mapping",
            id="initial-type",
        ),
        pytest.param(
            "{mjcf: boom.xml, joints: [root], sensors: [tip_angacc], knots: [0.1], "
            "initial: {qpos: {tip: 0.1}}}",
            "data.structure: initial.qpos.tip: the model has no joint named 'tip'",
            id="initial-joint",
        ),
    ],
)
def test_a_bad_published_structure_is_an_error_and_exit_2(tmp_path, capsys, structure, message):
    shutil.copy(APPENDAGE_MJCF, tmp_path / "boom.xml")
    (tmp_path / "mesh.xml").write_text(MESH)
    config = tmp_path / "bad.yaml"
    config.write_text(f"data:\n  structure: {structure}\n  cache_dir: {tmp_path / 'cache'}\n")
    with pytest.raises(SystemExit) as stopped:
        main(["--config", str(config), "--output-dir", str(tmp_path / "out")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert re.search(f"error: {message}", err), err[-2000:]
    assert "Traceback" not in err
    assert not (tmp_path / "cache").exists()
