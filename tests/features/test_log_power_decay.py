import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.features import LogPowerDecay, log_power_decay, log_power_features, sample_indices
from torchreal.nn import fit_classifier

WINDOW = 1.36
"""The window of the 1.47 Hz test responses, s: two periods (136 samples of 0.01 s)."""

TOL = {torch.float32: dict(rtol=1e-5, atol=2e-5), torch.float64: dict(rtol=1e-12, atol=1e-12)}


def reference(a: np.ndarray, w=136, left=25, right=25, num_points=256, floor=None):
    """Direct NumPy form of eqs. 15-16: windowed sums, log, centred average, sampling."""
    a = np.asarray(a, dtype=np.float64)
    floor = np.finfo(np.float64).tiny if floor is None else floor
    q = np.array([[np.sum(row[k : k + w] ** 2) for k in range(row.size - w + 1)] for row in a])
    r = np.log(np.maximum(q, floor))
    width = left + right + 1
    s = np.array([[np.mean(row[k : k + width]) for k in range(row.size - width + 1)] for row in r])
    n = s.shape[1]
    idx = [j * (n - 1) // max(num_points - 1, 1) for j in range(num_points)]
    return s[:, idx]


def decaying(batch, length=5000, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(length, dtype=dtype) * 0.01
    rate = 0.05 + 0.2 * torch.rand(batch, 1, generator=g, dtype=dtype)
    phase = torch.rand(batch, 1, generator=g, dtype=dtype)
    return torch.exp(-rate * t) * torch.sin(2 * math.pi * 1.47 * t + phase)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_matches_direct_numpy_reference(dtype):
    a = decaying(3, dtype=torch.float64)
    out = log_power_decay(a.to(dtype), window=WINDOW)
    assert out.shape == (3, 256) and out.dtype == dtype
    expected = torch.from_numpy(reference(a.numpy()))
    torch.testing.assert_close(out.double(), expected, **TOL[dtype])


def test_exponential_decay_gives_exact_straight_line():
    # a = exp(-lam t): q(t) = exp(-2 lam t) sum_i exp(-2 lam i dt), so s(t) = log C - 2 lam t at
    # the documented sample times t_j = (left + k_j) dt.
    lam, dt, w, left = 0.3, 0.01, 136, 25
    t = torch.arange(5000, dtype=torch.float64) * dt
    out = log_power_decay(torch.exp(-lam * t), window=WINDOW)
    c = sum(math.exp(-2 * lam * i * dt) for i in range(w))
    k = sample_indices(5000 - w + 1 - 50, 256).double()
    expected = math.log(c) - 2 * lam * (left + k) * dt
    torch.testing.assert_close(out, expected, rtol=0, atol=1e-11)


def test_no_cancellation_in_a_long_decay():
    # Power falls by ~140 decades over the record: a cumulative-sum difference would return
    # noise (or zeros) in the tail; the block-split sums keep full relative precision.
    t = torch.arange(5000, dtype=torch.float64) * 0.01
    a = torch.exp(-3.3 * t) * torch.cos(2 * math.pi * 1.47 * t)
    out = log_power_decay(a[None], window=WINDOW)
    torch.testing.assert_close(
        out, torch.from_numpy(reference(a[None].numpy())), rtol=1e-12, atol=1e-9
    )


def test_floor_on_silence():
    zeros = torch.zeros(2, 600)
    out = log_power_decay(zeros, window=WINDOW, num_points=16)
    assert torch.equal(out, torch.full((2, 16), math.log(torch.finfo(torch.float32).tiny)))
    assert torch.allclose(
        log_power_decay(zeros, window=WINDOW, num_points=16, floor=1e-3),
        torch.tensor(math.log(1e-3)),
    )


def test_sample_indices_spread_over_the_whole_valid_part():
    idx = sample_indices(4815, 256)
    assert idx[0] == 0 and idx[-1] == 4814
    assert bool((idx[1:] > idx[:-1]).all())
    assert sample_indices(7, 1).tolist() == [0]


@settings(max_examples=25, deadline=None)
@given(
    batch=st.lists(st.integers(0, 3), min_size=0, max_size=3),
    extra=st.integers(0, 40),
    num_points=st.integers(1, 12),
    dtype=st.sampled_from([torch.float32, torch.float64]),
)
def test_any_leading_shape_equals_row_by_row(batch, extra, num_points, dtype):
    layer = LogPowerDecay(dt=0.01, window=0.1, left=2, right=3, num_points=num_points)
    length = layer.min_samples + extra
    g = torch.Generator().manual_seed(len(batch) + extra)
    x = torch.randn(*batch, length, generator=g, dtype=dtype)
    out = layer(x)
    assert out.shape == (*batch, num_points) and out.dtype == dtype
    flat = x.reshape(-1, length)
    rows = [layer(row) for row in flat]
    if rows:
        torch.testing.assert_close(out.reshape(-1, num_points), torch.stack(rows), rtol=0, atol=0)
        expected = reference(
            flat.double().numpy(),
            w=10,
            left=2,
            right=3,
            num_points=num_points,
            floor=torch.finfo(dtype).tiny,
        )
        torch.testing.assert_close(
            out.reshape(-1, num_points).double(), torch.from_numpy(expected), **TOL[dtype]
        )


def test_gradcheck_float64():
    x = torch.randn(2, 30, dtype=torch.float64, requires_grad=True)
    f = lambda a: log_power_decay(a, dt=0.01, window=0.05, left=2, right=2, num_points=6)  # noqa: E731
    assert torch.autograd.gradcheck(f, (x,))


@pytest.mark.parametrize(
    "bad, match",
    [
        (torch.randn(3, 440), "at least .* = 441 samples"),
        (torch.tensor(1.0), "at least one dimension"),
        (torch.full((2, 5000), float("nan")), "finite"),
        (torch.randn(5000).index_fill(0, torch.tensor([7]), float("inf")), "finite"),
        (torch.full((5000,), 1e20), "squares do not overflow"),
    ],
)
def test_bad_input_raises_value_error(bad, match):
    with pytest.raises(ValueError, match=match):
        log_power_decay(bad, window=WINDOW)


def test_nan_between_sparse_sample_points_is_caught():
    # With 2 output points most log-power values are never averaged; the check still sees them.
    x = torch.randn(1000).index_fill(0, torch.tensor([500]), float("nan"))
    with pytest.raises(ValueError, match="finite"):
        log_power_decay(x, window=WINDOW, num_points=2)


def test_a_given_window_is_used_as_given():
    # 0.5 s is 50 samples: the features are the reference's with w = 50, not the station's 136.
    a = decaying(4, length=1000)
    out = log_power_decay(a, window=0.5)
    torch.testing.assert_close(out, torch.from_numpy(reference(a.numpy(), w=50)), **TOL[a.dtype])
    assert not torch.allclose(out, log_power_decay(a, window=WINDOW))
    layer = LogPowerDecay(window=0.5)
    assert layer.window == 0.5 and layer.window_samples == 50
    torch.testing.assert_close(layer(a), out, rtol=0, atol=0)
    np.testing.assert_array_equal(log_power_features(a.numpy(), window=0.5), out.numpy())
    classifier = fit_classifier(
        a, torch.tensor([0, 1, 0, 1]), exemplars_per_class=1, shrinkage=0.5, features=layer
    )
    assert classifier.features.window_samples == 50


def test_no_window_is_deprecated_and_takes_the_station_s():
    # 0.2's default, the station's 1.36 s, stays for one minor release with a warning.
    a = decaying(4, length=1000)
    station = log_power_decay(a, window=1.36)
    with pytest.warns(DeprecationWarning, match=r"log_power_decay without window .* 1\.36 s"):
        torch.testing.assert_close(log_power_decay(a), station, rtol=0, atol=0)
    with pytest.warns(DeprecationWarning, match=r"log_power_features without window"):
        np.testing.assert_array_equal(log_power_features(a.numpy()), station.numpy())
    with pytest.warns(DeprecationWarning, match=r"LogPowerDecay without window"):
        assert LogPowerDecay().window_samples == 136
    with pytest.warns(DeprecationWarning, match=r"fit_classifier without window") as caught:
        classifier = fit_classifier(
            a, torch.tensor([0, 1, 0, 1]), exemplars_per_class=1, shrinkage=0.5
        )
    assert classifier.features.window_samples == 136
    assert {w.filename for w in caught} == {__file__}  # points at the caller, not torchreal


def test_bad_types_and_options():
    with pytest.raises(TypeError, match="floating-point"):
        log_power_decay(torch.ones(5000, dtype=torch.int64), window=WINDOW)
    with pytest.raises(ValueError, match="dt"):
        LogPowerDecay(dt=0.0, window=WINDOW)
    with pytest.raises(ValueError, match="left and right"):
        LogPowerDecay(window=WINDOW, left=-1)
    with pytest.raises(ValueError, match="floor"):
        LogPowerDecay(window=WINDOW, floor=0.0)
    with pytest.raises(ValueError, match="num_points"):
        log_power_decay(torch.randn(5000), window=WINDOW, num_points=0)


def test_scripted_module_matches_eager():
    layer = LogPowerDecay(window=WINDOW)
    x = decaying(2, dtype=torch.float32)
    torch.testing.assert_close(torch.jit.script(layer)(x), layer(x), rtol=0, atol=0)


@pytest.mark.cuda
def test_cuda_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    x = decaying(4, dtype=torch.float64)
    torch.testing.assert_close(
        log_power_decay(x.cuda(), window=WINDOW).cpu(),
        log_power_decay(x, window=WINDOW),
        rtol=1e-12,
        atol=1e-12,
    )
