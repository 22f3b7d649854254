"""Training without Lightning: the same steps as the job's, a model directory that loads."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from torchreal.lightning.job import main as job
from torchreal.model import load_model
from torchreal.training import TrainingOptions

# The job's configuration and the same training in plain torch. One batch per epoch (64 >= the
# 18 training samples), so the order the two loops shuffle in does not move the faithful
# variant's vectorised LVQ steps: its exemplars must agree but for summation order.
TINY = """
repeats: 1
trainer: {max_epochs: 3, logger: false, enable_progress_bar: false}
data:
  structure: {station: {duration: 10.0}}
  samples_per_region: 6
  max_regions: 3
  num_test: 8
  fine_knots: 8
  batch_size: 64
  progress: false
model: {exemplars_per_class: 2, copies: 1}
"""

PLAIN = """
import json, sys
from torchreal.sim import StructureDescription, default_window
from torchreal.features import LogPowerDecay
from torchreal.training import TrainingOptions, design_classes, experiment_datasets, train_model

cache, out = sys.argv[1], sys.argv[2]
description = StructureDescription.station(duration=10.0)
structure = description.build(nthread=1)
designed = design_classes(
    structure, features={}, samples_per_region=6, max_regions=3, cache_dir=cache, progress=False
)
datasets = experiment_datasets(
    description, structure, designed, num_test=8, fine_knots=8, cache_dir=cache, progress=False
)
features = LogPowerDecay(
    dt=structure.dt, window=default_window(structure), num_samples=structure.num_samples
)
options = TrainingOptions(exemplars_per_class=2, copies=1, epochs=3, batch_size=64)
results = train_model(
    out, description=description, structure=structure, designed=designed, datasets=datasets,
    features=features, options=options, repeats=1, plots=False,
)
print(json.dumps({"lightning": "lightning" in sys.modules, "classes": results["num_classes"]}))
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("fit")
    config = root / "tiny.yaml"
    config.write_text(TINY)
    cache = root / "cache"
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        job(
            ["--config", str(config), "--output-dir", str(root / "job")]
            + ["--data.cache_dir", str(cache)]
        )
    done = subprocess.run(
        [sys.executable, "-c", PLAIN, str(cache), str(root / "plain")],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return root / "job", root / "plain", json.loads(done.stdout.strip().splitlines()[-1])


def _exemplars(path):
    return torch.jit.load(str(path)).similarity.exemplars.detach().numpy()


def test_the_plain_loop_never_imports_lightning_and_ships_a_model(runs):
    _, plain, info = runs
    assert info == {"lightning": False, "classes": 3}
    model = load_model(plain)  # verified whole against its manifest
    assert model.num_classes == 3
    results = json.loads((plain / "results.json").read_text())
    assert results["training_noise"]["snrs"] == ["inf", 30.0, 15.0, 10.0, 7.5]


def test_the_plain_loop_takes_the_jobs_steps(runs):
    job_dir, plain, _ = runs
    faithful = [_exemplars(d / "model_faithful.pt") for d in (job_dir, plain)]
    np.testing.assert_allclose(faithful[1], faithful[0], rtol=1e-5, atol=1e-6)
    # The noise-aware copies follow the shuffled order, which differs: close, not equal.
    aware = [_exemplars(d / "model.pt") for d in (job_dir, plain)]
    assert aware[0].shape == aware[1].shape
    assert not np.allclose(aware[0], aware[1], rtol=1e-5, atol=1e-6)
    accuracy = [
        json.loads((d / "results.json").read_text())["fixed_noise"][0]["accuracy"]
        for d in (job_dir, plain)
    ]
    assert abs(accuracy[0] - accuracy[1]) <= 1 / 8 + 1e-9  # at most one of 8 clean cases


def test_options_are_checked():
    with pytest.raises(ValueError, match="lvq_mode must be one of"):
        TrainingOptions(lvq_mode="bogus")
    with pytest.raises(ValueError, match="exemplars_per_class must be at least 1"):
        TrainingOptions(exemplars_per_class=0)


def test_the_proportional_copies_take_the_features_window():
    options = TrainingOptions(train_levels=(0.1, 0.2))
    noise = options.noise(1.0, window_samples=305)  # the appendage's 3.05 s at 0.01 s
    windows = [t.window_samples for t in noise.transforms if hasattr(t, "window_samples")]
    assert windows == [305, 305]
    with pytest.raises(ValueError, match=r"levels \[0.1, 0.2\] need window_samples"):
        options.noise(1.0)
    assert len(TrainingOptions().noise(1.0).transforms) == 5  # white noise alone needs none
