"""The deployable appendage: its root-hinge mode, the decay between the bounds, the knots.

The expected figures are those measured in the comment at the top of ``appendage.xml``.
"""

import itertools
from importlib import resources

import numpy as np
import pytest

from torchreal.sim import Structure, modal_analysis

MJCF = resources.files("torchreal.sim") / "assets" / "appendage.xml"
KNOTS = np.linspace(0.0, 0.44, 5)[1:]
LOWER, UPPER = 0.2, 3.0  # N m s/rad, the viscous lines bounding the root damping
LINES = (LOWER, UPPER, 0.5 * (LOWER + UPPER))  # the bounds and the mid line 1.6 w


def _appendage(sensor="tip_angacc", **options):
    return Structure.from_mjcf(
        MJCF,
        joint="root",
        sensors=[sensor],
        knots=KNOTS,
        lower=lambda w: LOWER * w,
        upper=lambda w: UPPER * w,
        keyframe="released",
        duration=20.0,
        dt=0.01,
        nthread=1,
        **options,
    )


def _fft_peak(signal, dt, pad=8):
    spectrum = np.abs(np.fft.rfft(signal - signal.mean(), pad * signal.size))
    return np.fft.rfftfreq(pad * signal.size, dt)[np.argmax(spectrum)]


def _vertices(space):
    """(16, 4) corners of the parameter box: the steepest and the extreme patterns."""
    corners = itertools.product([False, True], repeat=space.dim)
    return np.array([np.where(corner, space.upper, space.lower) for corner in corners])


@pytest.fixture(scope="module")
def appendage():
    return _appendage()


@pytest.fixture(scope="module")
def bound_responses(appendage):
    """(3, 2000) responses to the viscous ``LINES``."""
    return appendage.simulate(np.outer(LINES, appendage.knots))


def test_model_size_and_record(appendage, bound_responses):
    assert appendage.mj_model.nv == 4
    assert bound_responses.shape == (3, 2000) and bound_responses.dtype == np.float64
    # The root's own damping is 1 % of the lower bound: the unknown dominates.
    assert appendage.mj_model.dof_damping[0] == pytest.approx(0.01 * LOWER)
    # A MuJoCo sensor's unit is the model's: its figures name the sensor alone.
    assert appendage.response_label == "sensor tip_angacc"


def test_fundamental_mode_is_the_root_hinge(appendage):
    modes = modal_analysis(appendage, 0.0)
    assert modes.frequencies == pytest.approx([0.656, 3.57, 11.08, 18.88], abs=0.01)
    shape = modes.mode_shapes[:, 0]
    strain_energy = appendage.mj_model.jnt_stiffness * shape**2
    assert strain_energy[0] / strain_energy.sum() == pytest.approx(0.906, abs=0.005)


def test_fft_peak_is_the_modal_frequency(appendage, bound_responses):
    """Within one bin of the 8x zero-padded FFT, 1/(8 T) = 0.00625 Hz, at every damping."""
    resolution = 1.0 / (8 * appendage.num_samples * appendage.dt)
    for response, coefficient in zip(bound_responses, LINES, strict=True):
        frequency = modal_analysis(appendage, coefficient).frequencies[0]
        assert _fft_peak(response, appendage.dt) == pytest.approx(frequency, abs=resolution)


def test_damping_ratio_at_the_bounds(appendage):
    low, high = modal_analysis(appendage, LOWER), modal_analysis(appendage, UPPER)
    assert modal_analysis(appendage, 0.0).damping_ratios[0] == pytest.approx(0.0010, abs=5e-5)
    assert low.damping_ratios[0] == pytest.approx(0.0057, abs=1e-4)
    assert high.damping_ratios[0] == pytest.approx(0.071, abs=1e-3)
    assert low.unknown_share[0] == pytest.approx(0.82, abs=0.01)
    assert high.unknown_share[0] == pytest.approx(0.99, abs=0.01)


def test_end_to_peak_ratio_spans_the_bounds(bound_responses):
    """The decay over the 20 s tells the bounds apart: 0.64 at the lower, 0.0043 at the upper."""
    start = np.abs(bound_responses[:, :200]).max(axis=1)
    end = np.abs(bound_responses[:, -200:]).max(axis=1)
    ratio = end / start
    assert start == pytest.approx([2.33, 2.47, 2.32], abs=0.02)
    assert ratio[0] == pytest.approx(0.636, abs=0.01)
    assert ratio[1] == pytest.approx(0.00434, rel=0.03)
    assert ratio[2] == pytest.approx(0.0546, rel=0.03)
    assert ratio[0] / ratio[1] == pytest.approx(146, rel=0.05)


def test_linear_damping_gives_exponential_envelope(appendage):
    """For f(w) = c w the decay of the windowed power is twice the mode's eigenvalue's real part."""
    coefficient = 1.0
    response = appendage.simulate(coefficient * appendage.knots)
    window = 305  # two periods of the 0.656 Hz mode
    power = np.convolve(response**2, np.ones(window), "valid")
    t = appendage.time[: power.size]
    late = (t > 2) & (t < 16)
    slope, intercept = np.polyfit(t[late], np.log(power[late]), 1)
    residual = np.log(power[late]) - (slope * t[late] + intercept)
    assert np.abs(residual).max() < 0.05
    modes = modal_analysis(appendage, coefficient)
    eigenvalues = modes.eigenvalues
    near = eigenvalues[
        np.argmin(np.abs(np.abs(eigenvalues.imag) - 2 * np.pi * modes.frequencies[0]))
    ]
    assert slope == pytest.approx(2 * near.real, rel=0.005)


def test_root_rates_are_covered_by_the_knots():
    """Over the box's corners the decay's root rate peaks at 0.409 rad/s, just inside 0.44."""
    structure = _appendage("root_rate")
    rates = structure.simulate(_vertices(structure.parameter_space))
    peak = np.abs(rates).max()
    assert peak == pytest.approx(0.409, abs=0.002)
    assert 0.9 * KNOTS[-1] < peak < KNOTS[-1]


def test_every_pattern_is_gentle_for_rk4(appendage):
    """The step ratio is convex in the pattern, so the box's corners bound it: 0.23 at most."""
    space = appendage.parameter_space
    assert appendage.step_ratio(space.upper)[0] == pytest.approx(0.0605, abs=5e-4)
    assert appendage.step_ratio(_vertices(space)).max() == pytest.approx(0.230, abs=1e-3)


def test_rk4_at_dt_0_01_converges(appendage):
    """Against 10 substeps, after 1 s: 7e-6 on the upper line, 1.6e-3 on a zig-zag of the bounds."""
    space = appendage.parameter_space
    zigzag = np.where([True, False, True, False], space.upper, space.lower)
    patterns = np.stack([space.upper, zigzag])
    reference = _appendage(substeps=10).simulate(patterns)
    after = appendage.time >= 1.0
    error = np.linalg.norm(
        appendage.simulate(patterns)[:, after] - reference[:, after], axis=1
    ) / np.linalg.norm(reference[:, after], axis=1)
    assert error[0] < 2e-5
    assert error[1] < 3e-3
