"""A structure released farther or with its springs off: the twins refine's nuisances simulate."""

from importlib import resources

import numpy as np
import pytest

from torchreal.sim import Structure, StructureDescription

# A mass on a spring under gravity: it rests 9.81 mm below its spring's reference.
HANGING = """
<mujoco>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body pos="0 0 1">
      <joint name="slide" type="slide" axis="0 0 1" stiffness="1000"/>
      <geom type="sphere" size="0.05" mass="1"/>
    </body>
    <body pos="1 0 1">
      <joint name="free_hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _hanging(**options):
    options = {"initial": {"qpos": {"slide": 0.02}}} | options
    return Structure(
        HANGING,
        joints=["slide"],
        sensors=["qpos:slide"],
        knots=[0.1, 0.2],
        upper=[5.0, 10.0],
        duration=1.0,
        dt=0.001,
        nthread=1,
        **options,
    )


def test_a_release_is_scaled_about_the_equilibrium_under_gravity():
    structure = _hanging(initial={"qpos": {"slide": 0.02}, "qvel": {"slide": 0.1}})
    rest = structure.equilibrium()
    assert rest[0] == pytest.approx(-9.81 / 1000, rel=1e-9)  # m g / k below the reference
    pattern = np.array([1.0, 2.0])
    base = structure.simulate(pattern)
    twice = structure.perturbed(release=2.0)
    moved = twice.simulate(pattern)
    assert moved[0] - rest[0] == pytest.approx(2 * (base[0] - rest[0]), rel=1e-12)
    nq = structure.mj_model.nq
    assert twice.plan.initial_state[1 + nq] == pytest.approx(0.2)  # the release rate doubled
    assert twice.fingerprint != structure.fingerprint
    # The structure itself is untouched, and the neutral twin simulates it bit for bit.
    np.testing.assert_array_equal(structure.simulate(pattern), base)
    neutral = structure.perturbed()
    assert neutral.fingerprint == structure.fingerprint
    np.testing.assert_array_equal(neutral.simulate(pattern), base)


def test_a_stiffness_scale_moves_the_named_springs_only():
    structure = _hanging()
    assert structure.springs == ("slide",)
    stiffer = structure.perturbed(stiffness=1.21, joints=["slide"])
    assert stiffer.mj_model.jnt_stiffness[0] == pytest.approx(1210.0)
    assert structure.mj_model.jnt_stiffness[0] == 1000.0
    # The slide's frequency moves by sqrt(1.21): its first zero crossing comes 1.1 times sooner.
    pattern = np.array([0.1, 0.2])
    rest = -9.81 / 1210, -9.81 / 1000

    def crossing(response, level):
        return int(np.argmax(response < level))

    base, moved = structure.simulate(pattern), stiffer.simulate(pattern)
    ratio = crossing(base, rest[1]) / crossing(moved, rest[0])
    assert ratio == pytest.approx(1.1, rel=0.02)


def test_what_cannot_be_perturbed_is_refused_by_name():
    structure = _hanging()
    with pytest.raises(ValueError, match="release must be a positive factor"):
        structure.perturbed(release=0.0)
    with pytest.raises(ValueError, match="stiffness must be a positive factor"):
        structure.perturbed(stiffness=float("nan"))
    with pytest.raises(ValueError, match="'free_hinge' has no spring"):
        structure.perturbed(stiffness=1.1, joints=["free_hinge"])
    with pytest.raises(ValueError, match="no joint named 'missing'"):
        structure.perturbed(stiffness=1.1, joints=["missing"])
    with pytest.raises(ValueError, match="not a perturbed twin"):
        structure.perturbed(release=1.1).perturbed(stiffness=1.1)
    # Released at rest at its equilibrium, its motion all the prelude's: nothing to scale.
    still = _hanging(initial={"qpos": {"slide": -9.81 / 1000}}, prelude=np.zeros((5, 0)))
    with pytest.raises(ValueError, match="no release amplitude to scale"):
        still.perturbed(release=1.1)


def test_the_station_scales_its_slew():
    station = StructureDescription.station(duration=4.0).build(nthread=1)
    pattern = 0.5 * (station.parameter_space.lower + station.parameter_space.upper)
    base = station.simulate(pattern)
    larger = station.perturbed(release=1.1).simulate(pattern)
    # The slew's feed-forward is linear in its angle; the gimbal damping is not, so the
    # response grows by about, not exactly, 1.1.
    ratio = np.linalg.norm(larger) / np.linalg.norm(base)
    assert ratio == pytest.approx(1.1, abs=0.01) and ratio != pytest.approx(1.1, abs=1e-9)


def test_a_published_pendulum_is_scaled_about_its_hanging_position():
    pytest.importorskip("gymnasium", reason="the model ships with gymnasium (dev)")
    assets = resources.files("gymnasium") / "envs" / "mujoco" / "assets"
    # Gymnasium's double pendulum stands upright at qpos0; hung 0.2 rad off straight down, its
    # equilibrium is the hanging one, nearest the release, not the upright one qpos0 holds.
    structure = Structure(
        assets / "inverted_double_pendulum.xml",
        joints=["hinge"],
        sensors=["qpos:hinge"],
        initial={"qpos": {"hinge": np.pi - 0.2}},
        knots=[0.25, 0.5, 0.75, 1.0],
        upper=lambda w: 2.0 * np.abs(w),
        duration=2.0,
        nthread=1,
    )
    rest = structure.equilibrium()
    hinge = structure.mj_model.jnt_qposadr[structure._joint_id("hinge")]
    assert rest[hinge] == pytest.approx(np.pi, abs=1e-6)
    twin = structure.perturbed(release=1.5)
    assert twin.plan.initial_state[1 + hinge] == pytest.approx(np.pi - 0.3, abs=1e-6)
