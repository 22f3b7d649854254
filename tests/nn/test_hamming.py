import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.nn import HammingSimilarity, class_scores, hamming_similarity


def test_similarity_is_half_squared_distance_gap_numpy():
    rng = np.random.default_rng(0)
    y, q = rng.normal(size=(7, 4)), rng.normal(size=(5, 4))
    expected = -0.5 * ((y[:, None, :] - q[None]) ** 2).sum(-1) + 0.5 * (y**2).sum(-1)[:, None]
    out = hamming_similarity(torch.from_numpy(y), torch.from_numpy(q))
    np.testing.assert_allclose(out.numpy(), expected, rtol=1e-12, atol=1e-12)
    assert torch.equal(
        out.argmax(-1), torch.cdist(torch.from_numpy(y), torch.from_numpy(q)).argmin(-1)
    )


@settings(max_examples=25, deadline=None)
@given(
    batch=st.lists(st.integers(0, 3), max_size=3),
    n=st.integers(1, 6),
    m=st.integers(1, 5),
    dtype=st.sampled_from([torch.float32, torch.float64]),
)
def test_shapes_dtypes_and_class_scores_against_a_loop(batch, n, m, dtype):
    g = torch.Generator().manual_seed(n * 10 + m)
    y = torch.randn(*batch, m, generator=g, dtype=dtype)
    q = torch.randn(n, m, generator=g, dtype=dtype)
    labels = torch.arange(n) % max(n // 2, 1)
    c = int(labels.max()) + 1
    layer = HammingSimilarity(q, labels)
    u = layer(y)
    assert u.shape == (*batch, n) and u.dtype == dtype
    z = layer.class_scores(y)
    assert z.shape == (*batch, c)
    flat_u, flat_z = u.reshape(-1, n).detach(), z.reshape(-1, c).detach()
    for row_u, row_z in zip(flat_u, flat_z, strict=True):
        for k in range(c):
            assert row_z[k] == max(row_u[i] for i in range(n) if labels[i] == k)


def test_gradcheck_of_class_scores_float64():
    y = torch.randn(3, 4, dtype=torch.float64, requires_grad=True)
    q = torch.randn(6, 4, dtype=torch.float64, requires_grad=True)
    labels = torch.tensor([0, 1, 2, 0, 1, 2])
    assert torch.autograd.gradcheck(
        lambda a, b: class_scores(hamming_similarity(a, b), labels, 3), (y, q)
    )


def test_exemplars_are_a_parameter_and_labels_a_buffer():
    layer = HammingSimilarity(torch.randn(4, 2), torch.tensor([0, 0, 1, 1]))
    assert [name for name, _ in layer.named_parameters()] == ["exemplars"]
    assert "exemplar_labels" in dict(layer.named_buffers())
    assert layer.num_classes == 2 and layer.num_exemplars == 4


def test_bad_input():
    with pytest.raises(ValueError, match=r"\(\.\.\., m\) with m = 3"):
        hamming_similarity(torch.randn(2, 4), torch.randn(5, 3))
    with pytest.raises(ValueError, match=r"exemplars must have shape \(n, m\)"):
        HammingSimilarity(torch.randn(5), torch.zeros(5, dtype=torch.int64))
    with pytest.raises(ValueError, match="exemplars per class"):
        HammingSimilarity(torch.randn(3, 2), torch.tensor([0, 2, 2]))  # class 1 has none
    with pytest.raises(TypeError, match="int64"):
        HammingSimilarity(torch.randn(3, 2), torch.tensor([0, 1, 1], dtype=torch.int32))
    with pytest.raises(ValueError, match=r"exemplar_labels must have shape \(n,\)"):
        HammingSimilarity(torch.randn(3, 2), torch.tensor([0, 1]))
    with pytest.raises(ValueError, match="n = 3 exemplars"):
        class_scores(torch.randn(2, 4), torch.tensor([0, 1, 1]), 2)


@pytest.mark.cuda
def test_cuda_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    layer = HammingSimilarity(torch.randn(6, 3), torch.tensor([0, 1, 2, 0, 1, 2]))
    y = torch.randn(5, 3)
    torch.testing.assert_close(
        layer.cuda().class_scores(y.cuda()).cpu(), layer.cpu().class_scores(y)
    )
