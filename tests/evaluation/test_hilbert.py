"""The Hilbert baseline against exact decays, and the equivalent damping of a curve."""

import numpy as np
import pytest

from tests.sim.conftest import CANTILEVER, CANTILEVER_KNOTS
from torchreal.evaluation.equivalent import equivalent_damping_ratio, equivalent_viscous_damping
from torchreal.evaluation.hilbert import hilbert_damping
from torchreal.sim import SpaceStation, Structure, StructureDescription, modal_analysis


@pytest.mark.parametrize(("frequency", "zeta", "dt"), [(1.5, 0.02, 0.01), (0.6, 0.01, 0.02)])
def test_a_linear_oscillator_gives_its_damping_ratio(frequency, zeta, dt):
    t = dt * np.arange(round(60.0 / dt))
    wn = 2 * np.pi * frequency
    x = 3.0 * np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta**2) * t + 0.3)
    baseline = hilbert_damping(x, dt)
    kept = baseline.amplitude >= 0.01 * baseline.amplitude.max()
    error = np.abs(baseline.damping_ratio[kept] / zeta - 1)
    # Measured: a median error of 1.5 % and 0.9 %; the largest (5 %, 18 %) near the end, where
    # the transform's circular wrap meets the record's smallest amplitudes.
    assert np.median(error) < 0.02 and np.percentile(error, 75) < 0.05
    damped = frequency * np.sqrt(1 - zeta**2)
    np.testing.assert_allclose(baseline.frequency[kept], damped, rtol=0.01)
    expected = 3.0 * np.exp(-zeta * wn * baseline.time)
    assert np.median(np.abs(baseline.amplitude / expected - 1)) < 0.01


def test_the_equivalent_coefficient_of_known_curves():
    w = np.array([0.05, 0.3, 1.0, 2.0])
    # A linear curve is its own equivalent damper, exactly (to rounding).
    np.testing.assert_allclose(
        equivalent_viscous_damping([0.5, 2.0], [1.5, 6.0], w), 3.0, rtol=1e-12
    )
    # Coulomb friction F (a curve reaching F at a tiny knot, flat past it): 4 F / (pi W).
    friction = equivalent_viscous_damping([1e-7], [2.0], w, points=1 << 16)
    np.testing.assert_allclose(friction, 4 * 2.0 / (np.pi * w), rtol=1e-4)
    # Below its first knot a curve is linear: the coefficient is that slope.
    np.testing.assert_allclose(
        equivalent_viscous_damping([2.0, 5.0], [4.0, 5.0], [1.0, 2.0])[0], 2.0
    )
    with pytest.raises(ValueError, match="knots must be positive and increasing"):
        equivalent_viscous_damping([2.0, 1.0], [1.0, 1.0], w)


def _rate_structures():
    """Single-mode structures recording the unknown's rate, with a nonlinear curve each."""
    appendage = StructureDescription.from_config(
        {"appendage": {"duration": 30.0, "sensors": ["qvel:root"]}}
    ).build(nthread=1)
    cantilever = Structure(
        CANTILEVER,
        joints="root",
        sensors=["qvel:root"],
        knots=CANTILEVER_KNOTS,
        duration=30.0,
        keyframe="released",
        upper=lambda x: 2.0 * x,
        nthread=1,
    )
    return {
        "appendage": (appendage, [0.8, 0.5, 0.3, 0.2]),
        "cantilever": (cantilever, [0.9, 0.5, 0.2]),
    }


@pytest.mark.parametrize("name", ["appendage", "cantilever"])
def test_the_baseline_follows_a_nonlinear_curve_on_one_mode(name):
    structure, fractions = _rate_structures()[name]
    space = structure.parameter_space
    theta = space.lower + np.array(fractions) * (space.upper - space.lower)
    baseline = hilbert_damping(structure.simulate(theta), structure.dt)
    modes = modal_analysis(structure)
    truth = equivalent_damping_ratio(space.knots, theta, baseline.amplitude, modes)
    # The curve's damping ratio changes with amplitude by a factor of 1.3-1.4 over the decay
    # (its slope falls past the knots). Over the decade of amplitude below the largest the
    # baseline follows it: measured median errors of 3 % at most, 90th percentiles of 6 %,
    # largest 12 % (the cantilever, whose second mode ripples the start of the decay).
    assert truth.max() / truth.min() > 1.25
    decade = baseline.amplitude >= 0.1 * baseline.amplitude.max()
    error = np.abs(baseline.damping_ratio[decade] / truth[decade] - 1)
    assert np.median(error) < 0.04 and np.percentile(error, 90) < 0.07 and error.max() < 0.15


def test_on_the_station_the_baseline_mixes_its_modes():
    station = SpaceStation(duration=30.0, nthread=1)
    space = station.parameter_space
    baseline = hilbert_damping(station.simulate((space.lower + space.upper) / 2), station.dt)
    # The accelerometers see the 1.47 Hz pair and the modes near 0.5 and 2 Hz: the envelope
    # beats, and the baseline's damping ratio swings with the beat, even negative.
    spread = np.percentile(baseline.damping_ratio, [5, 95])
    assert spread[1] - spread[0] > 0.5 * np.median(baseline.damping_ratio)
