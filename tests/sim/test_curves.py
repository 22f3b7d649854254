"""An unknown of several curves: a joint's stiffness and damping, each through its own knots.

Checked against MuJoCo's own passive spring and damper (the same model with ``stiffness`` and
``damping`` on its joints) on a slider of ours and on Gymnasium's ``reacher.xml`` used as it
ships, and through the description, the release probe and the modal analysis.
"""

import math
from importlib import resources

import mujoco
import numpy as np
import pytest

from torchreal.patterns import Partition, PiecewiseLinearSpace
from torchreal.sim import Structure, StructureDescription, modal_analysis
from torchreal.sim.curves import UnknownCurve

MASS, K, C, X0 = 1.0, 100.0, 0.4, 0.02  # kg, N/m, N s/m, m: 1.59 Hz, 2 % of critical

SLIDER = """
<mujoco model="slider">
  <option timestep="0.002" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="mass">
      <joint name="slide" type="slide" axis="1 0 0" stiffness="{k}" damping="{c}"/>
      <geom type="box" size="0.05 0.05 0.05" mass="{m}"/>
    </body>
    <body name="idle" pos="1 0 0">
      <joint name="idle" type="slide" axis="1 0 0" stiffness="10"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1"/>
    </body>
  </worldbody>
  <keyframe><key name="released" qpos="{x0} 0"/></keyframe>
</mujoco>
"""
DEFLECTIONS = X0 * np.array([0.25, 0.5, 0.75, 1.0])
RATES = 0.25 * np.array([0.25, 0.5, 0.75, 1.0])  # the release's rate peaks at 0.2 m/s


def _curves(**overrides):
    stiffness = {"kind": "stiffness", "knots": DEFLECTIONS.tolist(), "lower": 0.5 * K}
    damping = {"kind": "damping", "knots": RATES.tolist(), "upper": 3 * C}
    stiffness.update(overrides.get("stiffness", {}))
    damping.update(overrides.get("damping", {}))
    stiffness["upper"] = stiffness.get("upper", 1.5 * K)
    return [stiffness, damping]


def _slider(k=0.0, c=0.0, **options):
    options.setdefault("duration", 3.0)
    options.setdefault("joints", "slide")
    return Structure(
        SLIDER.format(k=k, c=c, m=MASS, x0=X0),
        sensors=["qvel:slide"],
        dt=0.002,
        keyframe="released",
        nthread=1,
        **options,
    )


def test_the_space_of_several_curves_splits_resamples_and_evaluates_per_curve():
    space = PiecewiseLinearSpace([1.0, 2.0, 0.5, 1.0, 1.5], [0] * 5, [4, 8, 1, 2, 3], sizes=(2, 3))
    theta = np.array([2.0, 4.0, 0.5, 1.0, 1.5])
    assert space.num_curves == 2 and space.segments == (slice(0, 2), slice(2, 5))
    first, second = space.split(theta)
    np.testing.assert_array_equal(first, [2.0, 4.0])
    np.testing.assert_array_equal(second, [0.5, 1.0, 1.5])
    np.testing.assert_allclose(space.curve(theta, [-1.5, 3.0], index=0), [-3.0, 4.0])
    np.testing.assert_allclose(space.curve(theta, [0.25, 2.0], index=1), [0.25, 1.5])
    with pytest.raises(ValueError, match="say which with index="):
        space.curve(theta, [1.0])
    assert space.part(1).knots.tolist() == [0.5, 1.0, 1.5]
    finer = PiecewiseLinearSpace([0.5, 1, 1.5, 2, 0.75, 1.5], [0] * 6, [9] * 6, sizes=(4, 2))
    np.testing.assert_allclose(space.resample(theta, finer), [1.0, 2.0, 3.0, 4.0, 0.75, 1.5])
    with pytest.raises(ValueError, match="cannot resample 2 curves onto a space of 1"):
        space.resample(theta, space.part(0))
    # Knots increase within each curve, not across: the second may start below the first's end.
    with pytest.raises(ValueError, match="strictly increasing"):
        PiecewiseLinearSpace([1.0, 2.0, 1.0, 0.5], [0] * 4, [1] * 4, sizes=(2, 2))
    with pytest.raises(ValueError, match="summing to 4"):
        PiecewiseLinearSpace([1.0, 2.0, 1.0, 0.5], [0] * 4, [1] * 4, sizes=(2, 1))
    assert "sizes=(2, 3)" in repr(space)


def test_a_partition_of_several_curves_keeps_its_sizes_in_its_file(tmp_path):
    structure = _slider(unknown=_curves())
    space = structure.parameter_space
    partition = Partition.from_dict(
        {
            "knots": space.knots.tolist(),
            "lower": space.lower.tolist(),
            "upper": space.upper.tolist(),
            "sizes": list(space.sizes),
            "tree": {"axis": [-1], "cut": [0.0], "left": [-1], "right": [-1], "leaf": [0]},
            "variations": [0.0],
            "threshold": None,
        }
    )
    assert Partition.load(partition.save(tmp_path / "p.json")).space.sizes == (4, 4)
    with pytest.raises(ValueError, match="field 'sizes'"):
        Partition.from_dict(partition.to_dict() | {"sizes": "4, 4"})


def test_a_stiffness_and_a_damping_together_are_mujocos_own_spring_and_damper():
    """Linear curves inside their knots are the native spring and damper, step for step."""
    structure = _slider(unknown=_curves())
    native = _slider(k=K, c=C, unknown=_curves(stiffness={"lower": 0.0}))
    theta = np.concatenate([K * DEFLECTIONS, C * RATES])
    assert structure.unknown == ("stiffness", "damping")
    assert structure.parameter_space.sizes == (4, 4)
    ours = structure.simulate(theta)
    reference = native.simulate(np.concatenate([1e-9 * DEFLECTIONS, np.zeros(4)]))
    assert np.abs(ours).max() < RATES[-1]  # the motion stays where the curves are linear
    np.testing.assert_allclose(ours, reference, atol=2e-7 * np.abs(reference).max())
    # And each curve acts: without the damper the decay is the structure's own (none).
    undamped = structure.simulate(np.concatenate([K * DEFLECTIONS, np.zeros(4)]))
    assert np.abs(undamped[-500:]).max() > 1.4 * np.abs(ours[-500:]).max()  # 2 % of critical


def test_curves_at_other_joints_of_a_published_model_are_its_own_spring_and_damper():
    """Gymnasium's reacher, unedited: a stiffness shared by both hinges, a damper at one."""
    pytest.importorskip("gymnasium", reason="the model ships with gymnasium (dev)")
    path = resources.files("gymnasium") / "envs" / "mujoco" / "assets" / "reacher.xml"
    angles, rates, k, c = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.5, 1.0, 1.5, 2.0]), 4.0, 0.5
    curves = [
        UnknownCurve("stiffness", angles, upper=lambda x: 2 * k * np.abs(x)),
        UnknownCurve("damping", rates, upper=lambda w: 2 * c * np.abs(w), joints=("joint1",)),
    ]
    options = {
        "joints": ("joint0", "joint1"),
        "sensors": ["qvel:joint0", "qvel:joint1"],
        "initial": {"qpos": {"joint0": 0.3, "joint1": -0.2}},
        "duration": 4.0,
        "nthread": 1,
    }
    structure = Structure(path, unknown=curves, **options)
    spec = mujoco.MjSpec.from_file(str(path))
    # MuJoCo 4 keeps a polynomial per joint: its first coefficient is the linear one.
    for joint in ("joint0", "joint1"):
        stiffness = np.array(spec.joint(joint).stiffness, dtype=float)
        stiffness.flat[0] += k
        spec.joint(joint).stiffness = stiffness
    damping = np.array(spec.joint("joint1").damping, dtype=float)
    damping.flat[0] += c
    spec.joint("joint1").damping = damping
    native = Structure(spec, unknown=curves, **options)
    theta = np.concatenate([k * angles, c * rates])
    ours = structure.simulate(theta)
    reference = native.simulate(np.concatenate([1e-9 * angles, np.zeros(4)]))
    np.testing.assert_allclose(ours, reference, atol=1e-6 * np.abs(reference).max())
    assert structure.units(0) == ("rad", "N m") and structure.units(1) == ("rad/s", "N m")
    assert structure.axis_labels(1)[0] == "joint1 rate (rad/s)"
    assert structure.axis_labels(0)[0] == "joint deflection (rad)"  # shared by both hinges


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"knots": DEFLECTIONS}, r"do not give \['knots'\] beside it"),
        ({"unknown": _curves() + [_curves()[1]]}, "joint 'slide' carries two damping curves"),
        ({"unknown": [{"kind": "friction", "knots": [1.0]}]}, "'damping' or 'stiffness'"),
        ({"unknown": [{"knots": [1.0]}]}, r"unknown\[0\]: missing \['kind'\]"),
        ({"unknown": [{"kind": "damping", "knots": [1.0], "gain": 2}]}, r"unknown keys \['gain'\]"),
        ({"unknown": [{"kind": "damping", "knots": [1.0], "upper": [1, 2]}]}, "one value per knot"),
        ({"unknown": [{"kind": "damping", "knots": [1.0], "joints": "hinge"}]}, "no joint named"),
        ({"unknown": []}, "at least one curve"),
        ({"unknown": [{"kind": "damping", "knots": [1.0], "upper": "a"}]}, r"unknown\[0\].upper"),
        ({"unknown": [{"kind": "damping", "knots": [True, 2.0]}]}, r"unknown\[0\].knots"),
        ({"unknown": ["damping"]}, r"unknown\[0\] must be a mapping"),
    ],
)
def test_a_malformed_list_of_curves_is_refused_naming_what_is_wrong(options, message):
    options.setdefault("unknown", _curves())
    with pytest.raises((ValueError, TypeError), match=message):
        _slider(**options)


def test_a_config_curve_without_knots_is_refused_naming_it(tmp_path):
    path = tmp_path / "slider.xml"
    path.write_text(SLIDER.format(k=0.0, c=0.0, m=MASS, x0=X0))
    config = {"mjcf": str(path), "joints": ["slide"], "sensors": ["qvel:slide"]}
    config |= {"keyframe": "released", "duration": 1.0, "dt": 0.002}
    curves = [_curves()[0], {"kind": "damping", "knot": [0.1, 0.2], "upper": 2.0}]
    with pytest.raises(ValueError, match=r"structure: unknown\[1\]: unknown keys \['knot'\]"):
        StructureDescription.from_config({**config, "unknown": curves})


def test_a_curve_whose_joint_does_not_move_is_refused_at_the_release():
    curves = _curves()
    curves[1]["joints"] = ["idle"]  # released at rest, it never moves
    structure = _slider(unknown=curves)
    with pytest.raises(ValueError, match="does not move at the release.*rate of 'idle'"):
        structure.check_release()
    assert _slider(unknown=_curves()).check_release() == pytest.approx(X0)  # the first curve


def test_a_description_of_several_curves_round_trips_and_builds_on_finer_grids(tmp_path):
    path = tmp_path / "slider.xml"
    path.write_text(SLIDER.format(k=0.0, c=0.0, m=MASS, x0=X0))
    config = {
        "mjcf": str(path),
        "joints": ["slide"],
        "sensors": ["qvel:slide"],
        "keyframe": "released",
        "duration": 2.0,
        "dt": 0.002,
        "unknown": _curves(stiffness={"upper": (1.5 * K * DEFLECTIONS).tolist()}),
    }
    description = StructureDescription.from_config(config)
    again = StructureDescription.load(description.save(tmp_path / "structure.json"))
    structure = description.build()
    assert again.build().fingerprint == structure.fingerprint
    assert structure.fingerprint != _slider(unknown=_curves()[:1]).fingerprint
    fine = description.build(knots=[np.linspace(0.001, 0.02, 20), np.linspace(0.01, 0.25, 5)])
    assert fine.parameter_space.sizes == (20, 5)
    # The per-knot bound is the curve through its values: the finer grid keeps it.
    np.testing.assert_allclose(fine.parameter_space.upper[:20], 1.5 * K * fine.knots[:20])
    with pytest.raises(ValueError, match="one grid per curve"):
        description.build(knots=[np.linspace(0.001, 0.02, 20)])
    with pytest.raises(ValueError, match="missing"):
        StructureDescription.from_config({k: v for k, v in config.items() if k != "unknown"})


def test_modes_take_one_slope_per_curve_and_the_law_past_the_last_knot():
    """1 DOF: f = sqrt(k / m) / 2 pi and zeta = c / (2 sqrt(k m)), released at the last knot."""
    structure = _slider(unknown=_curves())
    modes = modal_analysis(structure, [K, C])
    omega = math.sqrt(K / MASS)
    index = int(np.argmin(np.abs(modes.frequencies - omega / (2 * math.pi))))
    assert modes.frequencies[index] == pytest.approx(omega / (2 * math.pi), rel=1e-6)
    assert modes.damping_ratios[index] == pytest.approx(C / (2 * math.sqrt(K * MASS)), rel=1e-6)
    assert modes.unknown_share[index] == pytest.approx(1.0, rel=1e-6)
    # The participation is the curves' joints', whatever joints the structure names.
    elsewhere = _slider(unknown=[dict(c, joints=["slide"]) for c in _curves()], joints="idle")
    moved = modal_analysis(elsewhere, [K, C])
    assert moved.damping_ratios[index] == pytest.approx(modes.damping_ratios[index], rel=1e-9)
    assert moved.unknown_participation[index] == pytest.approx(1 / MASS, rel=1e-6)
    assert moved.unknown_share[index] == pytest.approx(1.0, rel=1e-6)
    # One curve takes a slope of any real type.
    single = _slider(k=K, knots=RATES, upper=lambda w: 3 * C * np.abs(w))
    for slope in (0.4, np.float32(0.4), np.array(0.4)):
        assert modal_analysis(single, slope).unknown_share.max() > 0.99
    with pytest.raises(ValueError, match="one slope per curve"):
        modal_analysis(structure, 1.0)
    with pytest.raises(ValueError, match=r"one slope per curve \(2\), received 3"):
        modal_analysis(structure, [1.0, 2.0, 3.0])
