"""The Space Station Freedom model: its dominant mode, the gimbal's part in it, amplitudes."""

import numpy as np
import pytest

from torchreal.sim import SpaceStation, modal_analysis


def _fft_peak(signal, dt, pad=8):
    spectrum = np.abs(np.fft.rfft(signal - signal.mean(), pad * signal.size))
    return np.fft.rfftfreq(pad * signal.size, dt)[np.argmax(spectrum)]


@pytest.fixture(scope="module")
def bound_responses(station):
    space = station.parameter_space
    return station.simulate(np.stack([space.lower, space.upper, 0.5 * (space.lower + space.upper)]))


def test_shape_and_dtype(station, bound_responses):
    assert station.dt == 0.01 and station.num_samples == 5000
    assert bound_responses.shape == (3, 5000) and bound_responses.dtype == np.float64
    assert station.knots.shape == (4,) and station.knots[-1] == pytest.approx(6e-4)


def test_dominant_mode_is_1_47_hz(station, bound_responses):
    # The README's figure, 1.475 Hz, to the 8x padded FFT's bin of 0.0025 Hz.
    for response in bound_responses:
        assert _fft_peak(response, station.dt) == pytest.approx(1.475, abs=0.0025)


def test_gimbal_takes_part_in_the_dominant_mode(station):
    coefficient = np.mean(station.damping_bounds)
    modes = modal_analysis(station, coefficient)
    k = modes.nearest(1.47)
    assert modes.frequencies[k] == pytest.approx(1.474, abs=0.0005)  # the README's 1.474 Hz
    # The gimbals supply most of the mode's damping at mid-range damping (the README's 87 %)...
    assert round(100 * modes.unknown_share[k]) == 87
    # ...and the modes hidden from them (the wings flapping in phase) exist but are not dominant.
    hidden = modes.unknown_participation < 1e-12 * modes.unknown_participation.max()
    assert hidden.any() and not hidden[k]


def test_the_bounds_damp_the_dominant_mode_as_the_readme_says(station):
    """The README: the lower line damps the mode by about 0.12 % of critical, of the order of
    the structure's own 0.09 %; the upper by about 1.2 % (the gimbals' part: each ratio less
    the structure's, measured 0.116 % and 1.16 % over 0.093 %)."""
    lower, upper = station.damping_bounds
    ratio = {}
    for coefficient in (0.0, lower, upper):
        modes = modal_analysis(station, coefficient)
        ratio[coefficient] = modes.damping_ratios[modes.nearest(1.47)]
    assert round(100 * ratio[0.0], 2) == 0.09
    assert round(100 * (ratio[lower] - ratio[0.0]), 2) == 0.12
    assert round(100 * (ratio[upper] - ratio[0.0]), 1) == 1.2


def test_amplitude_like_the_paper(station, bound_responses):
    """Figs. 5 and 9: a peak of about 0.005 rad/s^2 at the start, decaying over the 50 s.

    The README's figures (``python scripts/simulate.py``): peaks of 0.0049-0.0052 rad/s^2 in
    the first 2 s, and an amplitude at the end of 0.28 of the peak at the lower bound, 0.0028
    at the upper.
    """
    ratios = []
    for response in bound_responses:
        start, end = np.abs(response[:200]).max(), np.abs(response[-200:]).max()
        assert 0.0049 <= round(start, 4) <= 0.0052
        ratios.append(end / start)
    assert round(ratios[0], 2) == 0.28 and round(ratios[1], 4) == 0.0028
    # More damping, faster decay: the decay is what identifies the damping.
    ends = np.abs(bound_responses[:, -500:]).max(axis=1)
    assert ends[1] < ends[2] < ends[0]


def test_maneuver_rates_are_covered_by_the_knots(station):
    """The free decay's gimbal rates stay within the last knot (flat extrapolation unused)."""
    import copy

    import mujoco

    model = copy.copy(station.mj_model)
    station.configure(model, station.parameter_space.lower)
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, station.plan.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    control = station.plan.control
    dof = model.jnt_dofadr[station._joint_id("alpha_starboard")]
    first = station.prelude_samples
    peak = 0.0
    for k in range(control.shape[0]):
        data.ctrl[:] = control[k]
        mujoco.mj_step(model, data)
        if k >= first:
            peak = max(peak, abs(data.qvel[dof]))
    # The README's "about 5.5e-4 rad/s" (measured 5.48e-4), under the last knot, 6e-4.
    assert peak == pytest.approx(5.5e-4, abs=0.05e-4) and peak <= station.knots[-1]


def test_linear_damping_gives_exponential_envelope(station):
    """For f(w) = c w the system is linear: the 1.47 Hz mode decays as exp(sigma t)."""
    coefficient = 1.0e4
    response = station.simulate(coefficient * station.knots)
    window = 136  # two periods of the 1.47 Hz mode
    power = np.convolve(response**2, np.ones(window), "valid")
    t = station.time[: power.size]
    late = (t > 10) & (t < 45)
    slope, intercept = np.polyfit(t[late], np.log(power[late]), 1)
    residual = np.log(power[late]) - (slope * t[late] + intercept)
    assert np.abs(residual).max() < 0.05
    modes = modal_analysis(station, coefficient)
    eigenvalues = modes.eigenvalues
    near = eigenvalues[np.argmin(np.abs(np.abs(eigenvalues.imag) - 2 * np.pi * 1.47))]
    assert slope == pytest.approx(2 * near.real, rel=0.02)


def test_finer_knot_grid_keeps_the_bounds_as_functions_of_rate(station):
    fine = SpaceStation(knots=np.linspace(0, 6e-4, 13)[1:], duration=1.0, nthread=1)
    every_third = fine.parameter_space.lower[2::3], fine.parameter_space.upper[2::3]
    np.testing.assert_allclose(every_third[0], station.parameter_space.lower)
    np.testing.assert_allclose(every_third[1], station.parameter_space.upper)
    # A smooth curve on the fine grid simulates.
    smooth = 1.2e4 * 6e-4 * np.tanh(fine.knots / 3e-4) / np.tanh(2)
    smooth = np.clip(smooth, fine.parameter_space.lower, fine.parameter_space.upper)
    assert fine.simulate(smooth).shape == (100,)
