"""The knot values read off the projection: the polynomial layer, its fit, export, classifier."""

import numpy as np
import pytest
import torch

from torchreal.features import LogPowerDecay
from torchreal.nn import FeatureCentring, PatternRegression, RealizationClassifier, fit_classifier


def _inputs(n=400, m=3, seed=0):
    return torch.rand(n, m, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_a_cubic_of_the_inputs_is_recovered_exactly():
    y = _inputs()
    targets = torch.stack(
        [1.0 + y[:, 0] - 2.0 * y[:, 1] * y[:, 2], y[:, 0] ** 3 - 0.5 * y[:, 1] ** 2], dim=1
    )
    layer = PatternRegression(3, 2, degree=3).fit(y, targets, ridge=0.0)
    torch.testing.assert_close(layer(_inputs(seed=1)), _expected(_inputs(seed=1)))
    assert layer.weight.dtype == torch.float64 and layer.terms.shape == (20, 3)  # C(6, 3)


def _expected(y):
    return torch.stack(
        [1.0 + y[:, 0] - 2.0 * y[:, 1] * y[:, 2], y[:, 0] ** 3 - 0.5 * y[:, 1] ** 2], dim=1
    )


def test_a_lower_degree_cannot_and_the_ridge_shrinks():
    y = _inputs()
    targets = _expected(y)
    quadratic = PatternRegression(3, 2, degree=2).fit(y, targets, ridge=0.0)
    assert float((quadratic(y) - targets).abs().max()) > 1e-3  # x0^3 is not quadratic
    plain = PatternRegression(3, 2, degree=3).fit(y, targets, ridge=0.0)
    shrunk = PatternRegression(3, 2, degree=3).fit(y, targets, ridge=1.0)
    assert float(shrunk.weight.norm()) < float(plain.weight.norm())


def test_the_fit_is_checked():
    layer = PatternRegression(3, 2, degree=3)
    y, targets = _inputs(), _expected(_inputs())
    with pytest.raises(ValueError, match=r"projected must have shape \(N, 3\)"):
        layer.fit(y[:, :2], targets)
    with pytest.raises(ValueError, match=r"targets must have shape \(400, 2\)"):
        layer.fit(y, targets[:, :1])
    with pytest.raises(ValueError, match="ridge must be finite and >= 0"):
        layer.fit(y, targets, ridge=-1.0)
    with pytest.raises(ValueError, match="without a ridge it needs at least as many samples"):
        layer.fit(y[:10], targets[:10], ridge=0.0)
    layer.fit(y[:10], targets[:10], ridge=1e-3)  # a ridge makes it solvable
    bad = targets.clone()
    bad[0, 0] = float("nan")
    with pytest.raises(ValueError, match="must be finite"):
        layer.fit(y, bad)
    with pytest.raises(ValueError, match="degree must be an integer >= 1"):
        PatternRegression(3, 2, degree=0)
    with pytest.raises(ValueError, match=r"projected features must have shape \(\.\.\., 3\)"):
        layer(y[:, :2])


def _classifier():
    """A classifier with a regression on decays whose rate is the one knot value."""
    generator = torch.Generator().manual_seed(0)
    t = torch.arange(400) * 0.01
    rates = torch.rand(200, 1, generator=generator) + 0.2
    responses = torch.exp(-rates * t) * torch.sin(2 * torch.pi * 2.0 * t)
    labels = (rates[:, 0] > 0.7).long()
    grid = (torch.tensor([[0.25], [0.75]], dtype=torch.float64), torch.tensor([0, 1]))
    classifier = fit_classifier(
        responses,
        labels,
        features=LogPowerDecay(window=1.0, num_points=16),
        shrinkage=0.1,
        targets=(rates - 0.2).double(),  # unit coordinates: rates span [0.2, 1.2]
        grid=grid,
    )
    return classifier, responses, labels, rates


def test_the_classifier_reads_the_knot_value_and_takes_the_grid_exemplars():
    classifier, responses, labels, rates = _classifier()
    assert isinstance(classifier.regression, PatternRegression)
    assert classifier.similarity.exemplars.shape == (2, 1)
    assert classifier.similarity.exemplar_labels.tolist() == [0, 1]
    with torch.no_grad():
        read = classifier.embed(responses)[:, 0] + 0.2
        winners = classifier(responses)
    assert float((read - rates[:, 0]).abs().max()) < 0.02
    # The grid's bisector is 0.5 in unit coordinates, the classes' cut at a rate of 0.7.
    far = (rates[:, 0] - 0.7).abs() > 0.02
    assert torch.equal(winners[far], labels[far])


def test_a_regression_classifier_scripts_exports_and_reloads(tmp_path):
    classifier, responses, _, _ = _classifier()
    classifier = classifier.float()
    x = responses[:8].float()
    expected = classifier(x)
    scripted = torch.jit.script(classifier)
    assert torch.equal(scripted(x), expected)
    torch.testing.assert_close(scripted.scores(x), classifier.scores(x))
    exported = torch.export.export(classifier, (x,)).module()
    assert torch.equal(exported(x), expected)
    rebuilt = RealizationClassifier(
        classifier.features,
        classifier.projection,
        classifier.similarity,
        classifier.maxnet,
        PatternRegression(classifier.projection.num_components, 1, degree=3),
        FeatureCentring(torch.zeros(classifier.features.num_points)),
    )
    rebuilt.load_state_dict(classifier.state_dict())
    assert torch.equal(rebuilt(x), expected)


def test_float32_reads_the_knot_values_float64_reads():
    """The features less their training mean go into the projection (FeatureCentring): in
    float32 the classifier reads the knot values it reads in float64 to 1e-4 of the range."""
    classifier, responses, _, _ = _classifier()
    assert float(classifier.centring.mean.abs().max()) > 1.0  # log-power features sit far off 0
    with torch.no_grad():
        exact = classifier.double().embed(responses.double())
        error = (classifier.float().embed(responses.float()).double() - exact).abs().max()
    assert float(error) < 1e-4


def test_the_stages_must_chain():
    classifier, *_ = _classifier()
    with pytest.raises(ValueError, match="regression.in_features must equal"):
        RealizationClassifier(
            classifier.features,
            classifier.projection,
            classifier.similarity,
            classifier.maxnet,
            PatternRegression(classifier.projection.num_components + 1, 1),
        )
    with pytest.raises(ValueError, match="regression.out_features = 2 columns"):
        RealizationClassifier(
            classifier.features,
            classifier.projection,
            classifier.similarity,
            classifier.maxnet,
            PatternRegression(classifier.projection.num_components, 2),
        )
    with pytest.raises(ValueError, match="centring goes with a regression"):
        RealizationClassifier(
            classifier.features,
            classifier.projection,
            classifier.similarity,
            classifier.maxnet,
            centring=FeatureCentring(torch.zeros(classifier.features.num_points)),
        )
    with pytest.raises(ValueError, match="targets need grid"):
        fit_classifier(
            torch.randn(20, 400),
            torch.arange(20) % 2,
            features=LogPowerDecay(window=1.0, num_points=16),
            shrinkage=0.1,
            targets=torch.rand(20, 1, dtype=torch.float64),
        )


def test_the_exported_regression_matches_numpy_monomials():
    layer = PatternRegression(2, 1, degree=2).fit(
        _inputs(m=2), _inputs(m=2)[:, :1] * _inputs(m=2)[:, 1:], ridge=0.0
    )
    y = _inputs(5, m=2, seed=3)
    z = ((y - layer.mean) / layer.scale).numpy()
    monomials = np.stack(
        [np.ones(5), z[:, 0], z[:, 1], z[:, 0] ** 2, z[:, 0] * z[:, 1], z[:, 1] ** 2], axis=1
    )
    np.testing.assert_allclose(layer.expand(y).numpy(), monomials, rtol=1e-12)
