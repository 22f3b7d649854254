"""The projection fit on the partition's cells: more directions, an exemplar set per cell."""

import numpy as np
import pytest
import torch

from tests.training._problems import STRUCTURES, structure_problem
from torchreal.features import LogPowerDecay
from torchreal.nn import fit_classifier
from torchreal.patterns import grid_cells
from torchreal.training import TrainingOptions
from torchreal.training.fitting import fit


@pytest.fixture(scope="module", params=sorted(STRUCTURES))
def problem(request, tmp_path_factory):
    designed, datasets, features = structure_problem(
        request.param,
        tmp_path_factory.mktemp("cache"),
        samples_per_region=8,
        max_regions=3,
        num_test=2,
    )
    return designed, datasets["train"], features


def test_each_variant_separates_the_cells_and_keeps_exemplars_in_every_cell(problem):
    designed, train, features = problem
    cells, classes = grid_cells(designed, train.patterns)
    options = TrainingOptions(
        exemplars_per_class=2, copies=1, epochs=1, fisher_cells=1, shrinkage={"noise_aware": 1e-3}
    )
    fitted = fit(
        train, designed.num_classes, features=features, options=options, partition=designed
    )
    for variant, classifier in fitted.classifiers.items():
        assert classifier.projection.num_components == classes.size - 1, variant
        labels = classifier.similarity.exemplar_labels
        assert labels.tolist() == np.repeat(classes, 2).tolist(), variant
        assert classifier.num_classes == designed.num_classes


def test_without_cells_the_projection_separates_the_classes(problem):
    designed, train, features = problem
    options = TrainingOptions(exemplars_per_class=2, copies=1, epochs=1)
    fitted = fit(train, designed.num_classes, features=features, options=options)
    for classifier in fitted.classifiers.values():
        assert classifier.projection.num_components == designed.num_classes - 1
        assert classifier.similarity.exemplars.shape[0] == 2 * designed.num_classes


def test_the_cells_need_the_partition(problem):
    designed, train, features = problem
    with pytest.raises(ValueError, match="fisher_cells=1 needs the partition"):
        fit(train, designed.num_classes, features=features, options=TrainingOptions(fisher_cells=1))


@pytest.mark.parametrize("cells", [0, 2.5, True])
def test_fisher_cells_is_checked(cells):
    with pytest.raises(ValueError, match="fisher_cells must be None or an integer >= 1"):
        TrainingOptions(fisher_cells=cells)


def test_the_exemplars_start_at_the_cells_means_labelled_by_their_class():
    generator = torch.Generator().manual_seed(0)
    t = torch.arange(400) * 0.01
    rates = torch.rand(60, 1, generator=generator) + 0.2
    responses = torch.exp(-rates * t) * torch.sin(2 * torch.pi * 2.0 * t)
    labels = (rates[:, 0] > 0.7).long()
    cells = labels * 2 + (rates[:, 0] > torch.where(labels == 1, 0.95, 0.45)).long()
    features = LogPowerDecay(window=1.0, num_points=16)
    classifier = fit_classifier(
        responses,
        labels,
        features=features,
        exemplars_per_class=1,
        shrinkage=0.1,
        noise=0.0,
        subclasses=cells,
    )
    assert classifier.projection.num_components == 3
    assert classifier.similarity.exemplar_labels.tolist() == [0, 0, 1, 1]
    embedded = classifier.embed(responses)
    means = torch.stack([embedded[cells == c].mean(0) for c in range(4)])
    torch.testing.assert_close(classifier.similarity.exemplars.detach(), means)
    with pytest.raises(ValueError, match="a subclass holds two classes"):
        fit_classifier(responses, labels, features=features, shrinkage=0.1, subclasses=cells % 2)
    with pytest.raises(ValueError, match="subclasses \\[2\\] have none"):
        empty = torch.where(cells == 2, 3, cells)
        fit_classifier(responses, labels, features=features, shrinkage=0.1, subclasses=empty)
