"""The first stage with the records' waveform components beside their log-power features
(``model.waveform_components``), on two structures and through the job."""

import json

import pytest
import torch

from tests.lightning.test_training import TINY
from tests.training.test_regression import REGRESSION
from torchreal.features import WaveformComponents
from torchreal.features.waveform import NoWaveform
from torchreal.lightning import RealizationModule
from torchreal.lightning.job import main
from torchreal.training import TrainingOptions
from torchreal.training.fitting import fit


def test_both_variants_read_the_clean_responses_components(problem):
    designed, datasets, features = problem
    train = datasets["train"]
    options = TrainingOptions(
        copies=1,
        epochs=1,
        lr=0.005,
        fisher_cells=1,
        num_components=4,
        regression=2,
        shrinkage={"noise_aware": 1e-3},
        waveform_components=6,
    )
    fitted = fit(
        train, designed.num_classes, features=features, options=options, partition=designed
    )
    expected = WaveformComponents.fit(train.clean, 6)
    for variant, classifier in fitted.classifiers.items():
        waveform = classifier.waveform
        assert isinstance(waveform, WaveformComponents), variant
        assert classifier.projection.in_features == features.num_points + 6, variant
        # The directions of the clean training set, not of the noise-aware variant's copies.
        torch.testing.assert_close(waveform.basis, expected.basis, rtol=0, atol=0)
        torch.testing.assert_close(waveform.mean, expected.mean, rtol=0, atol=0)
    with torch.no_grad():
        classes = fitted.classifiers["noise_aware"](datasets["uniform"].clean)
    assert float((classes == datasets["uniform"].labels).double().mean()) >= 0.75
    plain = fit(
        train,
        designed.num_classes,
        features=features,
        options=TrainingOptions(copies=1, epochs=1, shrinkage={"noise_aware": 1e-3}),
        partition=designed,
    )
    assert isinstance(plain.classifiers["noise_aware"].waveform, NoWaveform)


@pytest.mark.parametrize("count", [-1, 1.5, True])
def test_the_count_is_checked(count):
    with pytest.raises(ValueError, match="waveform_components must be an integer >= 0"):
        TrainingOptions(waveform_components=count)


def test_the_job_ships_and_restores_a_classifier_with_components(tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    out = tmp_path / "out"
    options = {**REGRESSION, "--model.waveform_components": "5"}
    overrides = [word for pair in options.items() for word in pair]
    main(
        ["--config", str(config), "--output-dir", str(out), "--data.cache_dir", str(tmp_path)]
        + overrides
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["waveform_components"] == 5
    assert "waveform_components" not in manifest["features"]  # those are the log-power's
    restored = RealizationModule.load_from_checkpoint(out / "checkpoint.ckpt", weights_only=True)
    classifier = restored.classifiers["noise_aware"]
    assert isinstance(classifier.waveform, WaveformComponents)
    assert classifier.waveform.num_components == 5 and float(classifier.waveform.scale) > 0
    x = torch.randn(4, 600, generator=torch.Generator().manual_seed(1)) * 1e-3
    scripted = torch.jit.load(str(out / "model.pt"))
    exported = torch.export.load(str(out / "model.pt2")).module()
    assert torch.equal(classifier(x), scripted(x))
    assert torch.equal(exported(x), scripted(x))
    torch.testing.assert_close(classifier.scores(x), scripted.scores(x), rtol=0, atol=0)
