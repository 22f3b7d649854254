import numpy as np
import pytest
import scipy.linalg
import torch
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

from torchreal.nn import FisherProjection, fisher_directions, scatter_matrices


def blobs(n_per_class=80, num_classes=4, d=6, seed=0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    means = 3.0 * torch.randn(num_classes, d, generator=g, dtype=dtype)
    mixing = torch.randn(d, d, generator=g, dtype=dtype) + 2 * torch.eye(d, dtype=dtype)
    labels = torch.arange(num_classes).repeat_interleave(n_per_class)
    x = means[labels] + torch.randn(labels.numel(), d, generator=g, dtype=dtype) @ mixing
    return x, labels


def projector(v: np.ndarray) -> np.ndarray:
    """Orthogonal projector onto the column span of v (d, m)."""
    qr, _ = np.linalg.qr(v)
    return qr @ qr.T


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_same_subspace_and_directions_as_sklearn_eigen_lda(dtype):
    x, y = blobs(dtype=dtype)
    directions, eigenvalues = fisher_directions(x, y)
    assert directions.shape == (3, 6) and directions.dtype == dtype
    lda = LinearDiscriminantAnalysis(solver="eigen").fit(x.double().numpy(), y.numpy())
    ref = lda.scalings_[:, :3]
    tol = 1e-5 if dtype == torch.float32 else 1e-10
    np.testing.assert_allclose(projector(directions.double().T.numpy()), projector(ref), atol=tol)
    # Distinct eigenvalues: each direction matches sklearn's column up to sign.
    cosines = np.abs(
        np.sum(directions.double().numpy() * (ref / np.linalg.norm(ref, axis=0)).T, axis=1)
    )
    np.testing.assert_allclose(cosines, 1.0, atol=tol)
    ratio = (eigenvalues / eigenvalues.sum()).double().numpy()
    np.testing.assert_allclose(ratio, lda.explained_variance_ratio_[:3], rtol=tol * 10)


@pytest.mark.parametrize("shrinkage", [0.0, 0.3])
def test_eigenvalues_match_scipy_generalised_eigh(shrinkage):
    x, y = blobs(seed=1)
    sw, sb = scatter_matrices(x, y)
    d = sw.shape[0]
    sw_reg = (1 - shrinkage) * sw + shrinkage * torch.trace(sw) / d * torch.eye(d, dtype=sw.dtype)
    lam_ref, vec_ref = scipy.linalg.eigh(sb.numpy(), sw_reg.numpy())
    v, lam = fisher_directions(x, y, num_components=3, shrinkage=shrinkage)
    np.testing.assert_allclose(lam.numpy(), lam_ref[::-1][:3], rtol=1e-9)
    # Each row solves S_b v = lambda S_w v, and agrees with scipy's vector up to scale.
    residual = sb @ v.T - (sw_reg @ v.T) * lam
    assert residual.abs().max() < 1e-9 * sb.abs().max()
    ref = vec_ref[:, ::-1][:, :3]
    cos = np.abs(np.sum(v.numpy() * (ref / np.linalg.norm(ref, axis=0)).T, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_scatter_matrices_sum_to_total_covariance():
    x, y = blobs(seed=2)
    sw, sb = scatter_matrices(x.float(), y)
    total = np.cov(x.numpy().T, bias=True)
    np.testing.assert_allclose((sw + sb).numpy(), total, rtol=1e-5, atol=1e-5)
    assert sw.dtype == torch.float64


def test_rows_unit_norm_sorted_and_sign_fixed():
    x, y = blobs(seed=3)
    v, lam = fisher_directions(x, y)
    torch.testing.assert_close(torch.linalg.vector_norm(v, dim=1), torch.ones(3, dtype=v.dtype))
    assert bool((lam[:-1] >= lam[1:]).all())
    pivot = v.abs().argmax(dim=1)
    assert bool((v.gather(1, pivot[:, None]) > 0).all())
    v2, _ = fisher_directions(-x, y)  # flipping the data must not flip the sign convention
    torch.testing.assert_close(v2.abs(), v.abs())
    assert bool((v2.gather(1, v2.abs().argmax(dim=1, keepdim=True)) > 0).all())


def test_singular_within_scatter_needs_shrinkage():
    x, y = blobs(n_per_class=2, num_classes=3, d=10)  # N = 6 < d: S_w is singular
    with pytest.raises(ValueError, match="singular.*shrinkage > 0"):
        fisher_directions(x, y)
    v, lam = fisher_directions(x, y, shrinkage=0.1)
    assert v.shape == (2, 10) and bool(torch.isfinite(v).all())


def test_module_is_frozen_buffers_in_state_dict():
    x, y = blobs()
    proj = FisherProjection().fit(x, y, num_components=2)
    assert list(proj.parameters()) == []
    assert not proj.weight.requires_grad
    state = proj.state_dict()
    assert set(state) == {"weight", "eigenvalues"} and state["weight"].shape == (2, 6)
    clone = FisherProjection(6, 2, dtype=torch.float64)
    clone.load_state_dict(state)
    z = torch.randn(4, 5, 6, dtype=torch.float64)
    torch.testing.assert_close(clone(z), z @ proj.weight.T)
    assert clone(z).shape == (4, 5, 2)
    scripted = torch.jit.script(clone)
    torch.testing.assert_close(scripted(z), clone(z))


def test_bad_input():
    x, y = blobs()
    with pytest.raises(ValueError, match=r"shape \(N, d\)"):
        fisher_directions(x[None], y)
    with pytest.raises(ValueError, match=r"labels must have shape \(N,\)"):
        fisher_directions(x, y[:-1])
    with pytest.raises(TypeError, match="int64"):
        fisher_directions(x, y.int())
    with pytest.raises(ValueError, match=r"classes \[4, 5\] have none"):
        fisher_directions(x, y, num_classes=6)  # classes 4, 5 have no sample
    with pytest.raises(ValueError, match="num_components"):
        fisher_directions(x, y, num_components=7)
    with pytest.raises(ValueError, match="shrinkage"):
        fisher_directions(x, y, shrinkage=1.5)
    with pytest.raises(ValueError, match="finite"):
        fisher_directions(x.index_fill(0, torch.tensor([0]), float("nan")), y)
    proj = FisherProjection().fit(x, y)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 6\)"):
        proj(torch.randn(3, 5, dtype=torch.float64))


@pytest.mark.cuda
def test_cuda_fit_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    x, y = blobs()
    v_cpu, lam_cpu = fisher_directions(x, y)
    v_gpu, lam_gpu = fisher_directions(x.cuda(), y.cuda())
    torch.testing.assert_close(v_gpu.cpu(), v_cpu, rtol=1e-8, atol=1e-8)
    torch.testing.assert_close(lam_gpu.cpu(), lam_cpu, rtol=1e-8, atol=1e-8)
