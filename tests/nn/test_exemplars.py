import pytest
import torch
from scipy import stats

from torchreal.nn import init_exemplars


def test_zero_noise_gives_class_means_class_major():
    x = torch.tensor([[1.0, 2.0], [3.0, 4.0], [10.0, 0.0], [5.0, 5.0]])
    y = torch.tensor([0, 0, 1, 2])
    q, ql = init_exemplars(x, y, 3, noise=0.0)
    assert ql.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2]
    expected = torch.tensor([[2.0, 3.0]] * 3 + [[10.0, 0.0]] * 3 + [[5.0, 5.0]] * 3)
    assert torch.equal(q, expected)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_noise_is_gaussian_scaled_by_feature_std(dtype):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(300, 3, generator=g, dtype=dtype) * torch.tensor([1.0, 10.0, 0.1], dtype=dtype)
    y = torch.arange(300) % 3
    q, ql = init_exemplars(x, y, 400, noise=0.05, generator=g)
    assert q.dtype == dtype
    means = torch.stack([x[y == c].mean(0) for c in range(3)])
    z = (q - means[ql]) / (0.05 * x.std(0, correction=0))
    assert stats.kstest(z.flatten().double().numpy(), "norm").pvalue > 1e-3


def test_generator_makes_it_reproducible_and_bad_input_raises():
    x, y = torch.randn(20, 2), torch.arange(20) % 2
    a = init_exemplars(x, y, 2, generator=torch.Generator().manual_seed(5))[0]
    b = init_exemplars(x, y, 2, generator=torch.Generator().manual_seed(5))[0]
    assert torch.equal(a, b)
    with pytest.raises(ValueError, match="exemplars_per_class"):
        init_exemplars(x, y, 0)
    with pytest.raises(ValueError, match="noise"):
        init_exemplars(x, y, 1, noise=-1.0)
