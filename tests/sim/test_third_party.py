"""Published MJCF models used as they ship: joint quantities, the release by joint name, the probe.

Gymnasium's ``inverted_double_pendulum.xml`` (a cart on a slide joint, two hinged poles, gravity,
no sensor, no keyframe), ``inverted_pendulum.xml`` (a hinge with limits) and ``reacher.xml``
(two hinges in the horizontal plane, two slide joints with ``ref``), read from the installed
package, unedited.
"""

import copy
from importlib import resources

import mujoco
import numpy as np
import pytest

from tests.sim.conftest import CANTILEVER
from torchreal.sim import APPENDAGE_MJCF, SpaceStation, Structure
from torchreal.sim._warp import simulate_warp

pytest.importorskip("gymnasium", reason="the published models ship with gymnasium (dev extra)")
ASSETS = resources.files("gymnasium") / "envs" / "mujoco" / "assets"
DOUBLE_PENDULUM = ASSETS / "inverted_double_pendulum.xml"
INVERTED_PENDULUM = ASSETS / "inverted_pendulum.xml"
REACHER = ASSETS / "reacher.xml"
HANGING = {"qpos": {"hinge": 2.94}}  # the poles hang 0.2 rad off the vertical, below the cart
KNOTS = np.array([0.25, 0.5, 0.75, 1.0])
PATTERN = np.array([0.3, 0.6, 0.4, 1.5])  # a zig-zag inside [0, 2 w]


def _pendulum(sensors, *, path=DOUBLE_PENDULUM, joints=("hinge",), **options):
    options.setdefault("initial", HANGING)
    options.setdefault("duration", 2.0)
    return Structure(
        path,
        joints=joints,
        sensors=sensors,
        knots=KNOTS,
        upper=lambda w: 2.0 * np.abs(w),
        nthread=1,
        **options,
    )


def _state_reference(structure, theta):
    """qpos, qvel, qacc (num_samples, nq or nv) from a Python ``mj_step`` loop on the same model.

    Read from ``MjData`` after ``mj_forward`` at the start of each recorded step, where
    MuJoCo computes the sensors; no sensor and no rollout involved.
    """
    model = copy.copy(structure.mj_model)
    structure.configure(model, theta)
    data = mujoco.MjData(model)
    plan = structure.plan
    mujoco.mj_setState(model, data, plan.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rows, recorded = set(plan.rows.tolist()), []
    for step in range(plan.nstep):
        data.ctrl[:] = plan.control[step]
        if step in rows:
            mujoco.mj_forward(model, data)
            recorded.append((data.qpos.copy(), data.qvel.copy(), data.qacc.copy()))
        mujoco.mj_step(model, data)
    return [np.array(column) for column in zip(*recorded, strict=True)]


def _joint(model, name):
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])


@pytest.mark.parametrize(
    ("quantity", "joint"), [("qpos", "slider"), ("qvel", "hinge"), ("qacc", "hinge2")]
)
def test_joint_quantities_are_the_state_a_python_loop_reads(quantity, joint):
    structure = _pendulum([f"{quantity}:{joint}"], substeps=2)
    qpos, qvel, qacc = _state_reference(structure, PATTERN)
    qpos_adr, dof_adr = _joint(structure.mj_model, joint)
    expected = {"qpos": qpos[:, qpos_adr], "qvel": qvel[:, dof_adr], "qacc": qacc[:, dof_adr]}
    response = structure.simulate(PATTERN)
    assert np.abs(expected[quantity]).max() > 0.05  # the joint moves
    # Unconstrained (the cart stays clear of its limits): the very same numbers.
    np.testing.assert_array_equal(response, expected[quantity])


def test_the_response_is_the_mean_of_its_entries():
    entries = ["qpos:slider", "qvel:hinge", "qacc:hinge2"]
    parts = np.stack([_pendulum([entry]).simulate(PATTERN) for entry in entries])
    np.testing.assert_allclose(_pendulum(entries).simulate(PATTERN), parts.mean(axis=0), 1e-12)


@pytest.mark.parametrize(
    ("sensors", "label"),
    [
        (["qpos:slider"], "slider position (m)"),
        (["qacc:hinge2"], "hinge2 angular acceleration (rad/s$^2$)"),
        (["qvel:hinge", "qvel:hinge2"], "mean rate of hinge, hinge2 (rad/s)"),
        (["qpos:slider", "qvel:hinge"], "response (mean of qpos:slider, qvel:hinge)"),
    ],
)
def test_the_response_label_names_the_quantity_the_joints_and_the_unit(sensors, label):
    assert _pendulum(sensors).response_label == label


def test_qacc_under_active_joint_limits_is_the_solvers_to_its_tolerance():
    # The pole of the unedited inverted pendulum falls onto its 90 degree limit.
    structure = _pendulum(
        ["qacc:hinge"],
        path=INVERTED_PENDULUM,
        joints=("slider",),
        initial={"qpos": {"hinge": 0.3}},
        duration=3.0,
    )
    _, _, qacc = _state_reference(structure, PATTERN)
    expected = qacc[:, _joint(structure.mj_model, "hinge")[1]]
    response = structure.simulate(PATTERN)
    assert np.abs(expected).max() > 100  # the limit's impact
    np.testing.assert_allclose(response, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_qvel_is_the_models_own_jointvel_sensor_bit_for_bit():
    def appendage(sensor):
        return Structure.from_mjcf(
            APPENDAGE_MJCF,
            joint="root",
            sensors=[sensor],
            knots=[0.11, 0.22, 0.33, 0.44],
            upper=lambda w: 3.0 * w,
            keyframe="released",
            duration=3.0,
            nthread=1,
        )

    by_sensor, by_state = appendage("root_rate"), appendage("qvel:root")
    patterns = np.outer([0.5, 1.6, 2.9], by_sensor.knots)
    np.testing.assert_array_equal(by_state.simulate(patterns), by_sensor.simulate(patterns))
    # The response's sensor form compiles the model as before: nothing is added to it.
    assert by_sensor.mj_model.nsensor == 2 and by_state.mj_model.nsensor == 3
    assert by_state.fingerprint != appendage("qpos:root").fingerprint


def test_the_release_by_joint_name_is_the_keyframe_it_spells():
    def appendage(**start):
        return Structure.from_mjcf(
            APPENDAGE_MJCF,
            joint="root",
            sensors=["tip_angacc"],
            knots=[0.11, 0.22],
            duration=2.0,
            nthread=1,
            **start,
        )

    keyframe = appendage(keyframe="released")
    named = appendage(
        initial={"qpos": {"root": 0.1, "bend1": 0.0111, "bend2": 0.0137, "bend3": 0.009}}
    )
    np.testing.assert_array_equal(named.plan.initial_state, keyframe.plan.initial_state)
    np.testing.assert_array_equal(named.simulate([0.02, 0.04]), keyframe.simulate([0.02, 0.04]))
    assert named.fingerprint == keyframe.fingerprint


def test_joints_left_out_keep_their_reference_position_and_rest():
    structure = _pendulum(
        ["qvel:joint0"],
        path=REACHER,
        joints=("joint0",),
        initial={"qpos": {"joint1": 0.5}, "qvel": {"joint0": 2.0}},
    )
    model, state = structure.mj_model, structure.plan.initial_state
    qpos, qvel = state[1 : 1 + model.nq], state[1 + model.nq : 1 + model.nq + model.nv]
    # The target's slide joints have ref = .1 and -.1 in the file: qpos0, not zero.
    np.testing.assert_array_equal(qpos, [0.0, 0.5, 0.1, -0.1])
    np.testing.assert_array_equal(qvel, [2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(model.qpos0, [0.0, 0.0, 0.1, -0.1])


BALL = """
<mujoco>
  <worldbody>
    <body name="link">
      <joint name="ball" type="ball"/>
      <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05" mass="1"/>
      <body name="tip" pos="0 0 -1">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.1" mass="1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        (
            {"keyframe": "released", "initial": {"qpos": {"root": 0.1}}},
            ValueError,
            "keyframe and initial both set the start .*keyframe='released'.*initial=",
        ),
        ({"initial": {"qpos": {"nope": 0.1}}}, ValueError, r"initial.qpos.nope: .*no joint"),
        ({"initial": {"qacc": {"root": 0.1}}}, ValueError, r"initial: unknown keys \['qacc'\]"),
        ({"initial": {"qvel": {"root": float("nan")}}}, ValueError, "must be a finite number"),
        ({"initial": {"qvel": {"root": "fast"}}}, TypeError, "must be a finite number"),
        ({"initial": {"qvel": [0.1]}}, TypeError, "initial.qvel must map joint names"),
        ({"initial": [0.1]}, TypeError, "initial must be a mapping"),
        ({"sensors": ["qvel:nope"]}, ValueError, "'qvel:nope': the model has no joint named"),
        ({"sensors": ["qvel:"]}, ValueError, "names no joint"),
        ({"sensors": ["root_rate", 3]}, TypeError, "sensors must be names"),
    ],
)
def test_bad_joint_options_name_the_option(options, error, match):
    settings = {"joints": "root", "sensors": ["tip_angacc"], "knots": [0.05, 0.1], **options}
    settings.setdefault("keyframe", None)
    with pytest.raises(error, match=match):
        Structure(CANTILEVER, duration=1.0, **settings)


def test_ball_and_free_joints_are_not_named_one_value_at_a_time():
    with pytest.raises(ValueError, match="initial.qpos.ball: 'ball' is a ball joint"):
        Structure(
            BALL,
            joints="hinge",
            sensors=["qvel:hinge"],
            knots=[1.0],
            initial={"qpos": {"ball": 0.1}},
        )
    with pytest.raises(ValueError, match="'qvel:ball': 'ball' is a ball joint"):
        Structure(BALL, joints="hinge", sensors=["qvel:ball"], knots=[1.0])


def test_a_start_outside_a_joints_range_is_refused():
    with pytest.raises(ValueError, match=r"initial.qpos.hinge = 2.0 lies outside .*\[-1.5708"):
        _pendulum(["qvel:hinge"], path=INVERTED_PENDULUM, initial={"qpos": {"hinge": 2.0}})


def test_a_sensor_spelled_like_a_joint_quantity_is_ambiguous():
    spelled = CANTILEVER.replace('name="root_rate"', 'name="qvel:root"')
    with pytest.raises(ValueError, match="names both a sensor of the model and the joint"):
        Structure(spelled, joints="root", sensors=["qvel:root"], knots=[0.05])


def test_the_warp_backend_refuses_qacc_before_it_needs_warp():
    structure = _pendulum(["qacc:hinge"])
    with pytest.raises(NotImplementedError, match="not qacc:JOINT"):
        simulate_warp(structure.plan, PATTERN[None])


# -- the release ---------------------------------------------------------------------------------


def test_a_structure_at_rest_at_an_equilibrium_is_refused():
    # The reacher as it ships: at rest, gravity along its hinges' axes.
    resting = Structure(
        REACHER,
        joints=["joint0", "joint1"],
        sensors=["qvel:joint0"],
        knots=KNOTS,
        duration=2.0,
        nthread=1,
    )
    with pytest.raises(
        ValueError,
        match="the structure does not move at the release: .*peaks "
        r"at 0 rad/s, under 1% of the first knot \(0.25 rad/s\)",
    ):
        resting.check_release()


def test_a_structure_that_barely_moves_is_refused_and_one_that_moves_is_not():
    def released(angle):
        return _pendulum(["qvel:hinge"], initial={"qpos": {"hinge": np.pi - angle}})

    with pytest.raises(ValueError, match="the structure barely moves at the release"):
        released(1e-5).check_release()
    assert released(0.2).check_release() > KNOTS[0]


def test_the_probe_passes_the_station_and_the_appendage():
    station = SpaceStation(duration=10.0, nthread=1)
    assert station.check_release() > station.knots[0]
    appendage = Structure.from_mjcf(
        APPENDAGE_MJCF,
        joint="root",
        sensors=["tip_angacc"],
        knots=[0.11, 0.22, 0.33, 0.44],
        lower=lambda w: 0.2 * w,
        upper=lambda w: 3.0 * w,
        keyframe="released",
        duration=20.0,
        nthread=1,
    )
    assert appendage.check_release() > appendage.knots[0]


def test_the_probe_reads_the_abscissa_a_python_loop_reads():
    structure = _pendulum(["qvel:hinge"], duration=5.0)
    centre = 0.5 * (structure.parameter_space.lower + structure.parameter_space.upper)
    _, qvel, _ = _state_reference(structure, centre)
    window = int(np.ceil(0.1 * structure.num_samples))  # the probe's tenth of the record
    dof = _joint(structure.mj_model, "hinge")[1]
    assert structure.check_release() == np.abs(qvel[:window, dof]).max()
