"""The first stage with the knot values read off the projection (``model.regression``), on two
structures and through the job: the grid's exemplars, the classes they give, the checkpoint."""

import functools
import json

import numpy as np
import pytest
import torch

from tests.lightning.test_training import TINY
from torchreal.lightning import RealizationModule
from torchreal.lightning.job import main
from torchreal.nn import PatternRegression
from torchreal.patterns import grid_exemplars
from torchreal.training import TrainingOptions
from torchreal.training.fitting import fit


def _accuracy(classifier, dataset):
    with torch.no_grad():
        return float((classifier(dataset.clean) == dataset.labels).double().mean())


def test_the_exemplars_are_the_grid_and_the_clean_records_read_their_class(problem):
    designed, datasets, features = problem
    options = TrainingOptions(
        copies=1,
        epochs=1,
        lr=0.005,
        fisher_cells=1,
        num_components=4,
        regression=2,
        shrinkage={"noise_aware": 1e-3},
    )
    fit_here = functools.partial(
        fit,
        datasets["train"],
        designed.num_classes,
        features=features,
        options=options,
        partition=designed,
    )
    fitted = fit_here()
    points, classes = grid_exemplars(designed)
    for variant, classifier in fitted.classifiers.items():
        assert isinstance(classifier.regression, PatternRegression), variant
        assert classifier.regression.degree == 2
        assert classifier.similarity.exemplar_labels.tolist() == classes.tolist(), variant
        # One LVQ epoch at a small rate leaves the exemplars near the grid.
        moved = classifier.similarity.exemplars.detach().double() - torch.from_numpy(points)
        assert float(moved.abs().max()) < 0.05, variant
        assert float(moved.abs().max()) > 0.0, variant  # but moves them
    # Without LVQ (fit(lvq=False)) the exemplars are the grid exactly.
    kept = fit_here(lvq=False)
    for variant, classifier in kept.classifiers.items():
        exemplars = classifier.similarity.exemplars.detach().double()
        np.testing.assert_allclose(exemplars.numpy(), points, atol=1e-6, err_msg=variant)
    noise_aware = fitted.classifiers["noise_aware"]
    # The knot values it reads on its own training patterns, in unit coordinates.
    space = designed.space
    train = datasets["train"]
    with torch.no_grad():
        read = noise_aware.embed(train.clean).double().numpy()
    unit = (np.asarray(train.patterns) - space.lower) / (space.upper - space.lower)
    error = np.sqrt(((read - unit) ** 2).mean(axis=0))
    axes = np.asarray(designed.partition.tree.axis)
    cut = np.unique(axes[axes >= 0])
    assert float(error[cut].max()) < 0.1  # the knots the classes cut are read well
    assert _accuracy(noise_aware, datasets["uniform"]) >= 0.75


def test_the_regression_needs_the_partition(problem):
    designed, datasets, features = problem
    with pytest.raises(ValueError, match="regression=3 needs the partition"):
        fit(
            datasets["train"],
            designed.num_classes,
            features=features,
            options=TrainingOptions(regression=3),
        )


@pytest.mark.parametrize("degree", [0, 1.5, True])
def test_the_degree_is_checked(degree):
    with pytest.raises(ValueError, match="regression must be None or an integer >= 1"):
        TrainingOptions(regression=degree)


def test_the_ridge_is_checked():
    with pytest.raises(ValueError, match="regression_ridge must be finite and >= 0"):
        TrainingOptions(regression_ridge=-1.0)


# The slow job tests' tiny station, smaller still, and its first stage reading the knot values.
REGRESSION = {
    "--trainer.max_epochs": "1",
    "--data.samples_per_region": "8",
    "--data.num_test": "4",
    "--model.fisher_cells": "1",
    "--model.num_components": "3",
    "--model.regression": "2",
    "--model.lr": "0.005",
}


def test_the_job_ships_and_restores_a_regression_classifier(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    out = tmp_path / "out"
    overrides = [word for pair in REGRESSION.items() for word in pair]
    main(
        ["--config", str(config), "--output-dir", str(out), "--data.cache_dir", str(tmp_path)]
        + overrides
    )
    restored = RealizationModule.load_from_checkpoint(out / "checkpoint.ckpt", weights_only=True)
    classifier = restored.classifiers["noise_aware"]
    assert isinstance(classifier.regression, PatternRegression)
    x = torch.randn(4, 600, generator=torch.Generator().manual_seed(1)) * 1e-3
    scripted = torch.jit.load(str(out / "model.pt"))
    exported = torch.export.load(str(out / "model.pt2")).module()
    assert torch.equal(classifier(x), scripted(x))
    assert torch.equal(exported(x), scripted(x))
    # The first stage's reading of the knot values, and refine starting from it.
    from torchreal.inference import realize, refine
    from torchreal.model import load_model

    model = load_model(out)
    assert json.loads((out / "manifest.json").read_text())["embedding"] == {
        "space": "knot_values",
        "dimensions": 4,
        "degree": 2,
    }
    structure = model.build_structure(nthread=1)
    space = model.partition.space
    pattern = space.lower + np.array([0.3, 0.6, 0.4, 0.7]) * (space.upper - space.lower)
    record = structure.simulate(pattern[None])[0]
    realization = realize(record, model)
    assert realization.estimate is not None and realization.estimate.shape == (4,)
    assert np.all((realization.estimate >= space.lower) & (realization.estimate <= space.upper))
    assert realization.to_dict()["estimate"] == realization.estimate.tolist()
    # The command line prints the reading beside the class's band, a column of the table.
    from torchreal.cli import main as torchreal

    np.save(tmp_path / "record.npy", record)
    capsys.readouterr()
    assert torchreal(["realize", str(tmp_path / "record.npy"), "--model", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    head = next(n for n, line in enumerate(printed) if "read (N m)" in line)
    read = [float(line.split()[-1]) for line in printed[head + 1 : head + 5]]
    np.testing.assert_allclose(read, realization.estimate, rtol=1e-3)
    fitted = refine(record, model, structure=structure)
    assert fitted.converged
    np.testing.assert_allclose(fitted.values, pattern, atol=0.02 * float(space.upper.max()))
