import numpy as np
import pytest
import torch

from tests.problems import WINDOW, damped_responses
from torchreal.features import LogPowerDecay, WaveformComponents
from torchreal.nn import FisherProjection, MaxNet, RealizationClassifier, fit_classifier


def test_fit_is_the_leading_principal_directions():
    x, _ = damped_responses(40, length=300, dtype=torch.float64, seed=1)
    waveform = WaveformComponents.fit(x, 5)
    centred = x.numpy() - x.numpy().mean(axis=0)
    _, values, directions = np.linalg.svd(centred, full_matrices=False)
    basis = waveform.basis.numpy()
    assert waveform.num_components == 5 and basis.shape == (5, 300)
    np.testing.assert_allclose(basis @ basis.T, np.eye(5), atol=1e-12)
    # The same subspace as numpy's SVD (each direction up to its sign).
    np.testing.assert_allclose(np.abs(np.sum(basis * directions[:5], axis=1)), 1.0, atol=1e-9)
    scale = float(np.sqrt(np.mean(x.numpy() ** 2)))
    assert float(waveform.scale) == pytest.approx(scale, rel=1e-12)
    # The components are the coordinates on those directions, in units of the rms.
    expected = centred @ basis.T / scale
    np.testing.assert_allclose(waveform.components(x).numpy(), expected, atol=1e-12)
    # Projecting back recovers all of a response but its trailing directions' share.
    kept = np.sum(values[:5] ** 2) / np.sum(values**2)
    rebuilt = expected @ basis * scale
    assert np.sum(rebuilt**2) / np.sum(centred**2) == pytest.approx(kept, rel=1e-9)


def test_forward_appends_the_components_to_the_features():
    x, _ = damped_responses(12, length=300, seed=2)
    waveform = WaveformComponents.fit(x, 3)
    features = torch.randn(12, 7)
    out = waveform(x, features)
    assert out.shape == (12, 10) and out.dtype == torch.float32
    assert torch.equal(out[:, :7], features)
    assert torch.equal(out[:, 7:], waveform.components(x))
    assert waveform(x[0], features[0]).shape == (10,)


def test_fewer_directions_than_asked_where_the_responses_span_fewer():
    t = torch.linspace(0, 1, 50, dtype=torch.float64)
    x = torch.stack([a * torch.sin(7 * t) for a in (1.0, 2.0, 3.0)])  # one direction
    assert WaveformComponents.fit(x, 8).num_components == 1


def test_bad_arguments():
    x, _ = damped_responses(6, length=100, seed=3)
    with pytest.raises(ValueError, match="at least 1"):
        WaveformComponents.fit(x, 0)
    with pytest.raises(ValueError, match="an integer"):
        WaveformComponents.fit(x, 2.5)
    with pytest.raises(ValueError, match=r"shape \(N, T\) with N >= 2"):
        WaveformComponents.fit(x[:1], 2)
    with pytest.raises(ValueError, match="finite"):
        WaveformComponents.fit(torch.full((3, 100), float("nan")), 2)
    with pytest.raises(ValueError, match="must vary"):
        WaveformComponents.fit(torch.ones(3, 100), 2)
    with pytest.raises(ValueError, match=r"shapes \[100\] and \[2, 99\]"):
        WaveformComponents(torch.zeros(100), torch.zeros(2, 99), 1.0)
    with pytest.raises(ValueError, match="positive and finite"):
        WaveformComponents(torch.zeros(100), torch.zeros(2, 100), 0.0)


@pytest.fixture(scope="module")
def with_waveform():
    torch.set_num_threads(1)
    x, y = damped_responses(160, seed=4)
    return fit_classifier(
        x,
        y,
        shrinkage=1e-3,
        features=LogPowerDecay(window=WINDOW),
        generator=torch.Generator().manual_seed(0),
        waveform=WaveformComponents.fit(x, 6),
    )


def test_classifier_projects_features_and_components(with_waveform):
    clf = with_waveform
    assert clf.projection.in_features == 256 + 6
    x, y = damped_responses(64, seed=5)
    expected = clf.projection(torch.cat([clf.features(x), clf.waveform.components(x)], -1))
    torch.testing.assert_close(clf.embed(x), expected, rtol=0, atol=0)
    assert (clf(x) == y).float().mean() > 0.9
    # Components of a record of another length are refused by the features' own check.
    with pytest.raises(ValueError, match="5000 samples"):
        clf(torch.zeros(2, 300))


def test_classifier_with_components_scripts_and_exports(with_waveform, tmp_path):
    x, _ = damped_responses(8, seed=6)
    scripted = torch.jit.script(with_waveform)
    assert torch.equal(scripted(x), with_waveform(x))
    torch.testing.assert_close(scripted.scores(x), with_waveform.scores(x), rtol=0, atol=0)
    batch = torch.export.Dim("batch", min=1, max=1024)
    program = torch.export.export(with_waveform, (x,), dynamic_shapes=({0: batch},))
    torch.export.save(program, tmp_path / "classifier.pt2")
    loaded = torch.export.load(tmp_path / "classifier.pt2").module()
    other = damped_responses(3, seed=7)[0]
    assert torch.equal(loaded(other), with_waveform(other))


def test_classifier_refuses_components_that_do_not_chain(with_waveform):
    clf = with_waveform
    features = LogPowerDecay(window=WINDOW, num_samples=5000)
    with pytest.raises(ValueError, match=r"features.num_points \+ waveform.num_components = 262"):
        RealizationClassifier(
            features, FisherProjection(256, 3), clf.similarity, MaxNet(), waveform=clf.waveform
        )
    short = WaveformComponents(torch.zeros(300), torch.zeros(6, 300), 1.0)
    with pytest.raises(ValueError, match="features.num_samples = 5000 samples, received 300"):
        RealizationClassifier(features, clf.projection, clf.similarity, MaxNet(), waveform=short)


def test_buffers_are_compact_whatever_the_decomposition_returns():
    x, _ = damped_responses(30, length=200, dtype=torch.float64, seed=8)
    waveform = WaveformComponents.fit(x.to(torch.float32), 4)
    for buffer in (waveform.mean, waveform.basis):
        assert buffer.is_contiguous()
        assert buffer.untyped_storage().nbytes() == buffer.numel() * buffer.element_size()
