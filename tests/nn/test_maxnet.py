import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.nn import MaxNet, maxnet


def numpy_maxnet(x: np.ndarray, epsilon: float, max_iter: int = 100_000):
    """Eqs. 9-11 literally, one row at a time: returns (winner, iterations) or (-1, iterations)."""
    lo, hi = x.min(), x.max()
    u = (x - lo) / (hi - lo) if hi > lo else np.ones_like(x)
    for it in range(max_iter + 1):
        positive = u[u > 0]
        if positive.size and positive.min() == positive.max():
            best = np.where(u > 0, x, -np.inf)
            return int(np.argmax(best)), it
        if positive.size == 0 or it == max_iter:
            return -1, it
        u = np.maximum(u - epsilon * (u.sum() - u), 0.0)
    raise AssertionError("unreachable")


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_plain_form_matches_numpy_loop(dtype):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 64))
    result = maxnet(torch.from_numpy(x).to(dtype), epsilon=1 / 65)
    ref = [
        numpy_maxnet(row, 1 / 65)
        for row in x.astype(dtype == torch.float32 and np.float32 or np.float64)
    ]
    assert result.winners.tolist() == [w for w, _ in ref]
    assert bool(result.converged.all())
    # Same iteration up to summation order: iteration counts agree to within one.
    assert np.abs(result.iterations.numpy() - np.array([it for _, it in ref])).max() <= 1
    assert (
        result.iterations.float().mean() > 20
    )  # the plain form is slow: the point of the fast one


@settings(max_examples=60, deadline=None)
@given(
    batch=st.lists(st.integers(1, 4), max_size=2),
    n=st.integers(1, 70),
    dtype=st.sampled_from([torch.float32, torch.float64]),
    ties=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_winner_is_argmax_first_index_on_ties(batch, n, dtype, ties, seed):
    g = torch.Generator().manual_seed(seed)
    if ties:  # few distinct values, so exact ties among the maxima are common
        x = torch.randint(0, 3, (*batch, n), generator=g).to(dtype)
    else:
        x = torch.randn(*batch, n, generator=g, dtype=dtype) * 10 ** float(seed % 7 - 3)
    expected = x.argmax(dim=-1)
    adaptive = maxnet(x)
    assert adaptive.winners.shape == tuple(batch)
    assert torch.equal(adaptive.winners, expected) and bool(adaptive.converged.all())
    plain = maxnet(x, epsilon=1 / (n + 1))
    assert torch.equal(plain.winners, expected)


def test_near_ties_one_ulp_apart():
    for dtype in (torch.float32, torch.float64):
        one = torch.tensor(1.0, dtype=dtype)
        up = torch.nextafter(one, torch.tensor(2.0, dtype=dtype))
        x = torch.stack([one, up, one, -one, torch.nextafter(up, torch.tensor(2.0, dtype=dtype))])
        assert int(maxnet(x).winners) == 4
        assert int(maxnet(x, epsilon=0.19).winners) == 4
    # In float32 the shift onto [0, 1] rounds 1e7 and 1e7 + 1 (over a spread of 2e7) to the
    # same value: a tie inside the network. The read-out of the input still picks index 1.
    merged = torch.tensor([1e7, 1e7 + 1, -1e7], dtype=torch.float32)
    half = merged * 0.5
    assert half[0] - half[2] == half[1] - half[2]  # the shift does merge them
    assert int(maxnet(merged).winners) == 1
    assert int(maxnet(merged, epsilon=0.3).winners) == 1


def test_adaptive_schedule_is_fast():
    """The README's figures: about 6 iterations, where the plain 1/65 form needs 58-69.

    On the inputs of ``benchmarks/classifier.py`` (64 Gaussian scores, 1 and 1024 rows), the
    mean iterations are 6.0 and 5.92 against 58 and 69.0.
    """
    for batch, plain_mean in ((1, 58.0), (1024, 69.0)):
        x = torch.randn(batch, 64, generator=torch.Generator().manual_seed(batch))
        fast, plain = maxnet(x), maxnet(x, epsilon=1 / 65)
        assert torch.equal(fast.winners, x.argmax(-1)) and torch.equal(plain.winners, fast.winners)
        assert round(float(fast.iterations.float().mean())) == 6
        assert float(plain.iterations.float().mean()) == pytest.approx(plain_mean, abs=0.5)


def test_constant_and_single_unit_rows():
    assert maxnet(torch.full((2, 5), 3.0)).winners.tolist() == [0, 0]
    assert maxnet(torch.tensor([[7.0]])).winners.tolist() == [0]
    assert maxnet(torch.zeros(0, 4)).winners.shape == (0,)


def test_non_convergence_is_flagged_and_raised():
    x = torch.tensor([[0.0, 0.5, 0.51, 1.0, 0.99]])
    result = maxnet(x, epsilon=0.01, max_iter=2)
    assert result.winners.tolist() == [-1] and result.converged.tolist() == [False]
    with pytest.raises(RuntimeError, match="did not converge"):
        MaxNet(epsilon=0.01, max_iter=2)(x)
    assert MaxNet(epsilon=0.01, max_iter=2, strict=False)(x).tolist() == [-1]
    assert MaxNet()(x).tolist() == [3]


def test_bad_input():
    with pytest.raises(ValueError, match=r"epsilon must lie in \(0, 1/n\) = \(0, 1/4\)"):
        maxnet(torch.randn(2, 4), epsilon=0.25)
    with pytest.raises(ValueError, match="finite"):
        maxnet(torch.tensor([1.0, float("nan")]))
    with pytest.raises(ValueError, match=r"\(\.\.\., n\) with n >= 1"):
        maxnet(torch.tensor(1.0))
    with pytest.raises(TypeError, match="floating-point"):
        maxnet(torch.tensor([1, 2]))
    with pytest.raises(ValueError, match="max_iter"):
        MaxNet(max_iter=-1)


@pytest.mark.cuda
def test_cuda_matches_argmax():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    x = torch.randn(256, 64, device="cuda")
    assert torch.equal(MaxNet()(x), x.argmax(-1))
    assert torch.equal(MaxNet(epsilon=1 / 65)(x), x.argmax(-1))
