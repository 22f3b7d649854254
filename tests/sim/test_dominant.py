"""The dominant mode read off a structure's own response, and the default window it sets.

Each structure against a reference found another way: the station and the appendage against
their modal analysis (the linearisation is exact for their small motions), a published
pendulum released far from its equilibrium against the zero crossings of its swing.
"""

from importlib import resources

import numpy as np
import pytest

from torchreal.sim import (
    APPENDAGE_MJCF,
    SpaceStation,
    Structure,
    StructureDescription,
    default_window,
    dominant_frequency,
    modal_analysis,
)
from torchreal.sim._release import probe_pattern


def test_the_station_s_window_is_two_periods_of_its_1_47_hz_mode():
    station = SpaceStation(duration=20.0, nthread=1)
    mode = modal_analysis(station).frequencies
    frequency = dominant_frequency(station)
    assert frequency == pytest.approx(mode[np.argmin(np.abs(mode - frequency))], abs=5e-3)
    assert frequency == pytest.approx(1.474, abs=2e-3)
    assert default_window(station) == 1.36  # the paper's window, a whole number of samples


@pytest.mark.parametrize("duration", [30.0, 50.0])  # the quick and paper configurations'
def test_the_packaged_station_configurations_keep_the_papers_window(duration):
    # They give no window: the derived one must be the paper's, or their results would change.
    assert default_window(SpaceStation(duration=duration, nthread=1)) == 1.36


def test_the_appendage_s_window_is_two_periods_of_its_root_mode():
    appendage = Structure(
        APPENDAGE_MJCF,
        joints="root",
        sensors=["tip_angacc"],
        knots=[0.11, 0.22, 0.33, 0.44],
        lower=lambda w: 0.2 * np.abs(w),
        upper=lambda w: 3.0 * np.abs(w),
        keyframe="released",
        duration=20.0,
        nthread=1,
    )
    root = modal_analysis(appendage).frequencies[0]
    assert dominant_frequency(appendage) == pytest.approx(root, abs=2e-3)
    assert default_window(appendage) == 3.05
    assert default_window(appendage, periods=1.0) == 1.53
    with pytest.raises(ValueError, match="periods must be a positive number, received 0"):
        default_window(appendage, periods=0)


def test_a_published_pendulum_swung_far_from_equilibrium_sets_its_own_period():
    gymnasium = pytest.importorskip("gymnasium", reason="the model ships with gymnasium")
    assets = resources.files(gymnasium) / "envs" / "mujoco" / "assets"
    pendulum = Structure(
        assets / "inverted_double_pendulum.xml",
        joints="hinge",
        sensors=["qvel:hinge"],
        knots=[0.25, 0.5, 0.75, 1.0],
        upper=lambda w: 2.0 * np.abs(w),
        initial={"qpos": {"hinge": 2.94}},  # hanging, 0.2 rad off the vertical
        duration=8.0,
        nthread=1,
    )
    space = pendulum.parameter_space
    response = pendulum.simulate(probe_pattern(space.lower, space.upper))
    signs = np.signbit(response - response.mean())
    crossings = np.flatnonzero(signs[1:] != signs[:-1]) * pendulum.dt
    period = 2 * (crossings[-1] - crossings[0]) / (crossings.size - 1)
    assert 1 / dominant_frequency(pendulum) == pytest.approx(period, rel=0.01)
    assert default_window(pendulum) == pytest.approx(2 * period, abs=0.03)


def test_a_response_that_does_not_oscillate_is_refused_with_what_to_set():
    damped = """
    <mujoco><worldbody><body>
      <joint name="x" type="slide" axis="1 0 0" damping="5"/>
      <geom type="sphere" size="0.1" mass="1"/>
    </body></worldbody></mujoco>
    """
    cart = Structure(
        damped,
        joints="x",
        sensors=["qvel:x"],
        knots=[0.1, 0.2],
        upper=[1.0, 2.0],
        initial={"qvel": {"x": 0.5}},  # pushed, it coasts to rest: no oscillation
        duration=5.0,
        nthread=1,
    )
    with pytest.raises(ValueError, match=r"sensors \['qvel:x'\]\).*periods over the 5 s record"):
        dominant_frequency(cart)
    with pytest.raises(ValueError, match="pass the window in seconds instead"):
        default_window(cart)


@pytest.mark.parametrize(
    "config", [{"appendage": {"duration": 20.0}}, {"station": {"duration": 20.0}}]
)
def test_a_perturbed_structure_moves_its_dominant_mode_as_its_springs_and_masses(config):
    """Stiffness x (1 + e) raises the modes by sqrt(1 + e); masses x (1 + e) lower them."""
    description = StructureDescription.from_config(config)
    nominal = dominant_frequency(description.build(nthread=1))
    stiffer = description.perturbed(stiffness=1.05).build(nthread=1)
    heavier = description.perturbed(inertia=1.05).build(nthread=1)
    assert stiffer.mj_model.jnt_stiffness == pytest.approx(
        1.05 * description.build(nthread=1).mj_model.jnt_stiffness
    )
    assert dominant_frequency(stiffer) / nominal == pytest.approx(np.sqrt(1.05), rel=2e-3)
    assert dominant_frequency(heavier) / nominal == pytest.approx(1 / np.sqrt(1.05), rel=2e-3)
    with pytest.raises(ValueError, match="inertia must be a positive factor, received 0"):
        description.perturbed(inertia=0)
