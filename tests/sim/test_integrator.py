"""RK4 at dt = 0.01 converges; the implicit integrators and Euler at that step do not.

The reference is RK4 at dt = 0.001, itself within 4e-7 of dt = 0.0001."""

import numpy as np
import pytest

from torchreal.sim import SpaceStation


def _relative_error(response, reference, time):
    after = time >= 1.0
    return np.linalg.norm(response[after] - reference[after]) / np.linalg.norm(reference[after])


@pytest.fixture(scope="module")
def case():
    station = SpaceStation(duration=20.0, nthread=1)
    theta = station.parameter_space.sample(1, np.random.default_rng(11))[0]
    reference = SpaceStation(duration=20.0, substeps=10, nthread=1).simulate(theta)
    return station, theta, reference


def test_rk4_at_dt_0_01_is_within_8_5e_4_of_dt_0_001(case):
    # The README's figure: 8.5e-4 (measured 8.46e-4 on this pattern).
    station, theta, reference = case
    error = _relative_error(station.simulate(theta), reference, station.time)
    assert error == pytest.approx(8.5e-4, abs=0.05e-4)


@pytest.mark.parametrize(
    ("integrator", "error"), [("implicitfast", 5.6e-2), ("implicit", 5.6e-2), ("Euler", 9.9e-2)]
)
def test_other_integrators_at_dt_0_01_are_far_worse(case, integrator, error):
    """The README's figures: implicit and implicitfast 5.6e-2, Euler 9.9e-2 (RK4 8.5e-4)."""
    station, theta, reference = case
    other = SpaceStation(duration=20.0, integrator=integrator, nthread=1).simulate(theta)
    assert _relative_error(other, reference, station.time) == pytest.approx(error, abs=0.05e-2)
