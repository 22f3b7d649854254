"""The MuJoCo Warp backend against the CPU engine: same experiment, one world per pattern.

MuJoCo Warp computes in float32, the CPU engine in float64, so the responses agree to a relative
error, max|warp - cpu| / max|cpu| per pattern. Measured on warp's CPU device (mujoco-warp 4.0.0,
warp-lang 1.19.0), random patterns and the bounds of the parameter space:

- the cantilever (no prelude, 5 s), 12 patterns: at most 7.3e-6;
- the short station (12 s slew, then 5 s), 18 patterns: at most 9.1e-4, largest in the first
  samples and halving over the 5 s, so it is made during the slew, not in the free decay.
  Float32 is enough to explain it: rounding only the slew's controls to float32 in the float64
  engine already moves the response by 4e-5.

The bounds asserted below leave a factor of about 2 over those figures. On a GPU the same bounds
are asserted; they were not measured there (no CUDA device was at hand when they were set).
"""

import functools
import sys

import numpy as np
import pytest

from tests.sim.conftest import make_cantilever
from torchreal.sim import SimulationError
from torchreal.sim._warp import simulate_warp as simulate_plan_on_warp
from torchreal.sim._warp import warp_available

CANTILEVER_BOUND = 2e-5
STATION_BOUND = 2e-3


@functools.cache
def _available(device):
    """Whether warp runs on ``device``, and why not; asked when a test needs it (warp's init
    takes seconds, which the suites that skip these tests should not pay at collection)."""
    return warp_available(device)


def _require(device):
    ok, reason = _available(device)
    if not ok:
        pytest.skip(reason)


def needs_warp_cpu(test):
    """Warp's CPU device: slow (its kernels compile for half a minute), skipped without warp."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        _require("cpu")
        return test(*args, **kwargs)

    return pytest.mark.slow(run)


def needs_cuda(test):
    """A CUDA device that warp can use; skipped, with warp's reason, without one."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        _require("cuda:0")
        return test(*args, **kwargs)

    return run


def simulate_warp(structure, torques, device=None):
    """The warp backend on ``structure``'s plan, without ``simulate``'s dispatch: the patterns
    (N, K) or (K,) checked by the structure, the responses (N, T) or (T,)."""
    responses = simulate_plan_on_warp(structure.plan, structure.validate(torques), device=device)
    return responses[0] if np.ndim(torques) == 1 else responses


def patterns(structure, n, seed=0):
    """The parameter space's two bounds and n - 2 random patterns between them, (n, K)."""
    lower, upper = structure.parameter_space.lower, structure.parameter_space.upper
    rng = np.random.default_rng(seed)
    inner = lower + rng.random((n - 2, structure.num_knots)) * (upper - lower)
    return np.vstack([lower, upper, inner])


def assert_matches_cpu(structure, torques, device, bound):
    reference = structure.simulate(torques)
    response = simulate_warp(structure, torques, device=device)
    assert response.shape == reference.shape and response.dtype == np.float64
    scale = np.abs(reference).max(axis=1)
    error = np.abs(response - reference).max(axis=1) / scale
    assert np.all(error < bound), f"relative errors {error} exceed {bound}"
    # Any two patterns' responses differ by more than twice the bound, so a batch that gave a
    # world another world's pattern would fail.
    pairwise = np.abs(reference[:, None] - reference[None]).max(axis=2) / scale[:, None]
    np.fill_diagonal(pairwise, np.inf)
    assert pairwise.min() > 2 * bound, pairwise.min()


def diverging_cantilever():
    """A cantilever whose steepest pattern drives RK4 far past its stability limit."""
    return make_cantilever(upper=lambda x: 1e6 * x, max_step_ratio=float("inf"), nthread=1)


# -- without the packages -----------------------------------------------------------------------


@pytest.fixture
def without_warp(monkeypatch):
    """Make ``import warp`` and ``import mujoco_warp`` fail, as where they are not installed."""
    for name in ("warp", "mujoco_warp"):
        monkeypatch.setitem(sys.modules, name, None)  # import then raises ModuleNotFoundError


def test_missing_packages_name_the_extra(without_warp, cantilever):
    with pytest.raises(ImportError, match=r"pip install torchreal\[warp\]"):
        simulate_warp(cantilever, cantilever.parameter_space.upper)
    available, reason = warp_available()
    assert not available and "pip install torchreal[warp]" in reason


# -- warp's CPU device --------------------------------------------------------------------------


@needs_warp_cpu
def test_cantilever_matches_cpu_engine_on_warp_cpu(cantilever):
    assert_matches_cpu(cantilever, patterns(cantilever, 4), "cpu", CANTILEVER_BOUND)


@needs_warp_cpu
def test_single_pattern_gives_one_response(cantilever):
    upper = cantilever.parameter_space.upper
    response = simulate_warp(cantilever, upper, device="cpu")
    assert response.shape == (cantilever.num_samples,)
    np.testing.assert_allclose(
        response, simulate_warp(cantilever, upper[None], device="cpu")[0], rtol=0, atol=0
    )


@needs_warp_cpu
def test_divergence_raises_simulation_error_naming_the_pattern_on_warp_cpu():
    structure = diverging_cantilever()
    torques = np.vstack([structure.parameter_space.lower, structure.parameter_space.upper])
    with pytest.raises(SimulationError, match="pattern 1"):
        structure.simulate(torques)
    with pytest.raises(SimulationError, match="pattern 1"):
        simulate_warp(structure, torques, device="cpu")


@needs_warp_cpu
def test_bad_patterns_and_devices_are_refused(cantilever):
    with pytest.raises(ValueError, match="torques must be"):
        simulate_warp(cantilever, np.ones((2, 5)), device="cpu")
    with pytest.raises(TypeError, match="device must be a string"):
        simulate_warp(cantilever, cantilever.parameter_space.upper, device=0)


@pytest.mark.slow  # asks warp, whose start takes seconds
def test_cuda_without_a_gpu_says_why(cantilever):
    _require("cpu")
    if _available("cuda:0")[0]:
        pytest.skip("a CUDA device is present")
    with pytest.raises(RuntimeError, match="no CUDA device"):
        simulate_warp(cantilever, cantilever.parameter_space.upper, device="cuda:0")


@needs_warp_cpu
def test_short_station_matches_cpu_engine_on_warp_cpu(short_station):
    assert_matches_cpu(short_station, patterns(short_station, 4), "cpu", STATION_BOUND)


# -- a CUDA device ------------------------------------------------------------------------------


@pytest.mark.cuda
@needs_cuda
def test_short_station_matches_cpu_engine_on_cuda(short_station):
    assert_matches_cpu(short_station, patterns(short_station, 8), "cuda:0", STATION_BOUND)


@pytest.mark.cuda
@needs_cuda
def test_cantilever_matches_cpu_engine_on_cuda(cantilever):
    assert_matches_cpu(cantilever, patterns(cantilever, 8), "cuda:0", CANTILEVER_BOUND)


@pytest.mark.cuda
@needs_cuda
def test_divergence_raises_simulation_error_on_cuda():
    structure = diverging_cantilever()
    torques = np.vstack([structure.parameter_space.lower, structure.parameter_space.upper])
    with pytest.raises(SimulationError, match="pattern 1"):
        simulate_warp(structure, torques, device="cuda:0")


def test_simulate_refuses_an_unknown_backend_and_warp_on_an_executor(cantilever):
    from concurrent.futures import ThreadPoolExecutor

    theta = cantilever.parameter_space.upper
    with pytest.raises(ValueError, match="backend must be 'mujoco' or 'warp'"):
        cantilever.simulate(theta, backend="jax")
    with ThreadPoolExecutor(1) as pool, pytest.raises(ValueError, match="give no executor"):
        cantilever.simulate(theta, backend="warp", executor=pool)


@needs_warp_cpu
def test_simulate_with_the_warp_backend_is_simulate_warp(cantilever):
    torques = patterns(cantilever, 3)
    chunks = []
    got = cantilever.simulate(
        torques, backend="warp", device="cpu", on_chunk=lambda o, b: chunks.append(o)
    )
    np.testing.assert_array_equal(got, simulate_warp(cantilever, torques, device="cpu"))
    assert chunks == [0]
    single = cantilever.simulate(torques[1], backend="warp", device="cpu")
    assert single.shape == (cantilever.num_samples,)
