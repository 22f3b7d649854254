"""The first stage's levers on the suite of structures: the paper's layers, the regression, data.

    python benchmarks/first_stage.py [--models DIR] [--structures NAME ...] [--json PATH]

For every structure the suite has trained (``benchmarks/structures.py``'s ``--output-dir``,
default ``outputs/structures``), the noise-aware first stage is fit again in plain torch
(:func:`torchreal.training.fitting.fit`) on the very training set of the suite's model, with
the suite's noise, copies, shrinkage and 8 LVQ epochs, and one lever changed at a time:

- ``paper layers``: the projection on the cells of the cuts, 2 exemplars per cell started at
  the cells' means, LVQ at 0.05 (the suite's first stage before ``model.regression``);
- ``regression, ridge 1e-3``: the knot values read off the projection's ten leading
  directions, a cubic, with the ridge first tried;
- ``regression``: the same at the default ridge (1e-6), the suite's configuration before
  ``model.waveform_components``;
- ``regression, 64 per class``: the same on the first 64 training patterns of every class
  (the suite's earlier size, on the same classes);
- ``regression, no LVQ``: that configuration with its exemplars as fit, the grid of
  :func:`torchreal.patterns.grid_exemplars` on which the nearest exemplar is the partition's
  class of the knot values read (what LVQ's 8 epochs add, or take away);
- ``regression, 16 directions``: the regression on the projection's sixteen leading
  directions;
- ``regression, waveform``: the same with the record's 32 leading waveform components beside
  its 256 log-power features (:class:`~torchreal.features.WaveformComponents`), the suite's
  configuration;
- ``regression, waveform, 10 directions``: the components on ten directions, as measured on
  the packaged appendage (``results/appendage_waveform.json``);
- ``regression, waveform, SNR 7.5 alone``: the suite's configuration trained on 8 noisy copies
  of each pattern at SNR 7.5 and no other (a specialist: how much of the gap at SNR 7.5 is
  the noise-aware fit's spread over cleaner records);
- ``MLP on all 256 features`` and ``MLP on the waveform``: not first stages but probes of
  what the records hold for a reader trained on these simulations: scikit-learn's
  ``MLPClassifier`` (two hidden layers of 256, at most 200 epochs) decides the class from all
  256 log-power features, or from the record itself (standardised, their 40 leading principal
  components, whitened), trained on the same noisy copies as the regression. Where neither
  does better than the regression on ten Fisher directions, the gap to the Bayes estimate
  (which weighs each record against the simulator itself) is not the regression's alone.

Each is scored on the validation set (the protocol's ``val``: where the choices were made),
on the uniform test set (the suite's cases) and on the smooth curves (``smooth``: curves of
another form than the model's piecewise-linear one, classed by their values at the knots),
clean and at SNR 100, 30, 15 and 7.5 (white noise at the training set's rms over the SNR), 3
draws a case from one ``SeedSequence`` (a stream per set: adding a set leaves the others'
draws as they were). About 10 to 13 minutes for the five structures on one core.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from torch import Tensor

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers import report
from benchmarks._peers.paper import model_data, model_or_exit, write_json
from benchmarks._peers.records import noisy
from benchmarks._tables import first_stage_markdown
from benchmarks.accuracy import window_samples
from benchmarks.structures import SNRS, require_suite_models, suite_settings
from torchreal.data import SimulatedResponses
from torchreal.features import LogPowerDecay
from torchreal.training.fitting import TrainingOptions, fit
from torchreal.training.variants import noisy_copies

ROOT = Path(__file__).resolve().parents[1]
SUITE = ("station", "appendage", "slider", "pendulum", "beam")
SETS = ("val", "uniform", "smooth")
DRAWS = 3
# The suite's training options (benchmarks/structures/*.yaml) besides the lever.
COMMON: dict[str, Any] = {
    "shrinkage": {"noise_aware": 1e-5},
    "copies": 2,
    "epochs": 8,
    "fisher_cells": 1,
}
# The regression on ten directions (the suite's first stage before the waveform components).
REGRESSION: dict[str, Any] = {"num_components": 10, "regression": 3, "lr": 0.005}
VARIANTS: dict[str, dict[str, Any]] = {
    "paper layers": {"exemplars_per_class": 2, "lr": 0.05},
    "regression, ridge 1e-3": {**REGRESSION, "regression_ridge": 1e-3},
    "regression": REGRESSION,
    "regression, 64 per class": REGRESSION,
    "regression, no LVQ": REGRESSION,
    "regression, 16 directions": {**REGRESSION, "num_components": 16},
    "regression, waveform": {**REGRESSION, "num_components": 16, "waveform_components": 32},
    "regression, waveform, 10 directions": {**REGRESSION, "waveform_components": 32},
    "regression, waveform, SNR 7.5 alone": {
        **REGRESSION,
        "num_components": 16,
        "waveform_components": 32,
        "train_snrs": (7.5,),
        "copies": 8,
    },
}
SMALL = 64
PROBES = {"MLP on all 256 features": "features", "MLP on the waveform": "waveform"}
PROBE_OPTIONS: dict[str, Any] = {"components": 40, "hidden": (256, 256), "epochs": 200, "seed": 0}


def _first_per_class(train: SimulatedResponses, count: int) -> SimulatedResponses:
    """The first ``count`` training patterns of every class, with their responses as they are.

    A shallow copy holding those rows (the dataset has no subset of its own; simulating them
    again would cost the station a minute for the same numbers).
    """
    labels = train.labels.numpy()
    keep = np.sort(np.concatenate([np.flatnonzero(labels == c)[:count] for c in np.unique(labels)]))
    subset = copy.copy(train)
    subset.patterns = np.asarray(train.patterns)[keep]
    subset._clean = train.clean[torch.from_numpy(keep)]
    subset.labels = train.labels[torch.from_numpy(keep)]
    return subset


def _records(
    clean: np.ndarray, rms: float, seed: np.random.SeedSequence, window: int
) -> dict[str, Any]:
    """``{setting key: (DRAWS, n, T) float32}`` at the suite's SNRs, one stream a setting."""
    settings = suite_settings()
    out = {}
    for setting, child in zip(settings, seed.spawn(len(settings)), strict=True):
        rng = np.random.default_rng(child)
        count = 1 if setting.clean else DRAWS
        draws = [noisy(clean, setting, rms, rng, window_samples=window) for _ in range(count)]
        out[setting.key] = np.stack(draws).astype(np.float32)
    return out


def structure_rows(name: str, directory: Path, cache_dir: Path) -> dict[str, Any]:
    """Every variant's accuracy on both sets, per SNR, for one structure."""
    model = model_or_exit(directory)
    data = model_data(model, directory, cache_dir)
    train = data.datasets["train"]
    partition = data.partition
    assert partition is not None  # set up by model_data
    rms = float(train.clean.pow(2).mean().sqrt())
    features = LogPowerDecay(dt=model.dt, num_samples=model.num_samples, **model.feature_options)
    root = np.random.SeedSequence([2026, SUITE.index(name)])
    sets = {}
    for key, child in zip(SETS, root.spawn(len(SETS)), strict=True):
        dataset = data.datasets[key]
        clean = dataset.clean.double().numpy()
        sets[key] = (dataset.labels.numpy(), _records(clean, rms, child, window_samples(model)))
    rows: dict[str, Any] = {}
    for variant, lever in VARIANTS.items():
        source = _first_per_class(train, SMALL) if variant.endswith("per class") else train
        options = TrainingOptions(**{**COMMON, **lever})
        start = time.perf_counter()
        fitted = fit(
            source,
            partition.num_classes,
            features=features,
            options=options,
            partition=partition,
            lvq=not variant.endswith("no LVQ"),
        )
        classifier = fitted.classifiers["noise_aware"]
        seconds = time.perf_counter() - start
        rows[variant] = {"training_patterns": len(source), "fit_seconds": seconds}
        for key, (labels, records) in sets.items():
            accuracy = {}
            for setting, batch in records.items():
                with torch.no_grad():
                    hits = [
                        (classifier(torch.from_numpy(r)).numpy() == labels).mean() for r in batch
                    ]
                accuracy[setting] = float(np.mean(hits))
            rows[variant][key] = accuracy
        _progress(name, variant, rows[variant], len(source), seconds)
    for probe, reads in PROBES.items():
        start = time.perf_counter()
        read = mlp_probe(train, rms, features, TrainingOptions(**COMMON), reads)
        seconds = time.perf_counter() - start
        rows[probe] = {"training_patterns": len(train), "fit_seconds": seconds}
        for key, (labels, records) in sets.items():
            rows[probe][key] = {
                setting: float(np.mean([(read(r) == labels).mean() for r in batch]))
                for setting, batch in records.items()
            }
        _progress(name, probe, rows[probe], len(train), seconds)
    return rows


def _progress(name: str, variant: str, row: dict[str, Any], patterns: int, seconds: float) -> None:
    cells = " ".join(f"{100 * v:6.1f}" for v in row["uniform"].values())
    print(f"[{name}] {variant:26} {cells}   ({patterns} patterns, {seconds:.0f} s)", flush=True)


def mlp_probe(
    train: SimulatedResponses,
    reference_rms: float,
    features: LogPowerDecay,
    options: TrainingOptions,
    reads: str = "features",
) -> Callable[[np.ndarray], np.ndarray]:
    """A classifier of the records, as :data:`PROBE_OPTIONS` say, from what ``reads`` names.

    ``"features"``: all the log-power features; ``"waveform"``: the record itself (the
    principal components are then the waveform's, fit on the noisy copies). Trained on the
    noise-aware variant's noisy copies of ``train`` (its noise at ``reference_rms``, the
    training set's rms; its number of copies, its seed), their classes the targets.
    """
    from sklearn.decomposition import PCA
    from sklearn.neural_network import MLPClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    noise = options.noise(reference_rms, window_samples=features.window_samples, dt=features.dt)
    generator = torch.Generator().manual_seed(options.seed)
    responses, labels = noisy_copies(train.clean, train.labels, noise, options.copies, generator)

    def read_features(records: Tensor | np.ndarray) -> np.ndarray:
        batch = torch.as_tensor(records, dtype=torch.float32)
        if reads == "waveform":
            return batch.double().numpy()
        with torch.no_grad():  # in chunks: the copies of a long record take gigabytes at once
            parts = [features(chunk).double().numpy() for chunk in batch.split(2048)]
        return np.concatenate(parts)

    seed = PROBE_OPTIONS["seed"]
    classifier = make_pipeline(
        StandardScaler(),
        PCA(PROBE_OPTIONS["components"], whiten=True, random_state=seed),
        MLPClassifier(
            hidden_layer_sizes=PROBE_OPTIONS["hidden"],
            max_iter=PROBE_OPTIONS["epochs"],
            random_state=seed,
        ),
    ).fit(read_features(responses), labels.numpy())

    def read(records: np.ndarray) -> np.ndarray:
        return np.asarray(classifier.predict(read_features(records)))

    return read


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--models", type=Path, default=ROOT / "outputs" / "structures", help="the suite's models"
    )
    parser.add_argument(
        "--cache-dir", type=Path, default=ROOT / "outputs" / "cache", help="response cache"
    )
    parser.add_argument("--structures", nargs="+", choices=SUITE, default=list(SUITE))
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    require_suite_models(parser, args.models, args.structures)
    torch.set_num_threads(1)
    start = time.perf_counter()
    with threadpool_limits(1):
        structures = {
            name: structure_rows(name, args.models / name, args.cache_dir)
            for name in args.structures
        }
    result = {
        "structures": structures,
        "snrs": list(SNRS),
        "sets": list(SETS),
        "draws": DRAWS,
        "common": COMMON,
        "variants": VARIANTS,
        "probes": {"rows": PROBES, **PROBE_OPTIONS},
        "versions": report.versions(),
        "wall_seconds": time.perf_counter() - start,
    }
    print(first_stage_markdown(result))
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    return result


if __name__ == "__main__":
    main()
