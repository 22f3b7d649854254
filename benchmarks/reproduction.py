"""Why the paper's way (fit on clean responses) collapses under noise here: one change at a time.

Every row is the ``faithful`` variant of the paper job (the ``paper`` configuration: 16 classes, 512
clean training simulations, Fisher shrinkage 1e-3, 4 exemplars per class, 20 epochs of batch
LVQ, rate 0.05 falling linearly to 0) with one thing changed, fit on the clean responses and
scored on the same noisy records of the 64 uniform test patterns (Table 1: white noise of std
rms / SNR, rms = the training set's; Table 2: proportional noise; 10 draws per case, one
``SeedSequence`` root). The ``noise-aware`` row is the shipped recipe for comparison. Then two
measurements of the features themselves: how much of the 256-point log-power curve lies where
the clean response's windowed power is under the noise's, and how far the noise moves the
projected features compared with the class separation.

    python benchmarks/reproduction.py [--json PATH] [--rows NAME ...]
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import paper_data, write_json
from torchreal.data import GaussianNoise
from torchreal.evaluation import noise_tables
from torchreal.features import LogPowerDecay
from torchreal.nn import fit_classifier, init_exemplars
from torchreal.training import LVQSchedule, noisy_copies, training_noise

ROOT = Path(__file__).resolve().parents[1]
WINDOW = 136  # samples in the paper's 1.36 s power window at dt = 0.01 s
WINDOW_SECONDS = 1.36  # the paper's station: two periods of its 1.47 Hz mode
SNRS = (math.inf, 30.0, 15.0, 10.0, 7.5)


def train_lvq(
    classifier,
    responses,
    labels,
    *,
    epochs=20,
    lr=0.05,
    attract_epochs=2,
    mode="vectorized",
    seed=0,
):
    """The job's LVQ schedule outside Lightning (:class:`torchreal.training.LVQSchedule`):
    shuffled batches of 64, linear decay to 0, the first two epochs attracting (the ``paper``
    configuration); the responses are embedded once, as the faithful variant's are clean."""
    schedule = LVQSchedule(lr=lr, attract_epochs=attract_epochs, epochs=epochs, mode=mode)
    optimizer, scheduler = schedule.optimizer(classifier)
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        embedded = classifier.embed(responses)
    for _ in range(epochs):
        order = torch.randperm(labels.numel(), generator=generator)
        for lo in range(0, labels.numel(), 64):
            batch = order[lo : lo + 64]
            optimizer.step(features=embedded[batch], targets=labels[batch])
        optimizer.end_epoch()
        scheduler.step()
    return classifier


def faithful(
    responses, labels, num_classes, *, shrinkage=1e-3, floor=None, lvq=True, mode="vectorized"
):
    features = LogPowerDecay(window=WINDOW_SECONDS, floor=floor)
    classifier = fit_classifier(
        responses,
        labels,
        exemplars_per_class=4,
        shrinkage=shrinkage,
        num_classes=num_classes,
        features=features,
        generator=torch.Generator().manual_seed(1),
    )
    if lvq:
        train_lvq(classifier, responses, labels, mode=mode)
    return classifier.eval()


def noise_aware(responses, labels, num_classes, reference_rms):
    """The shipped recipe's fit (shrinkage 0.1, 4 copies at each Table 1 SNR), fixed copies."""
    noise = training_noise(reference_rms)
    x, y = noisy_copies(responses, labels, noise, 4, torch.Generator().manual_seed(0))
    classifier = fit_classifier(
        x,
        y,
        exemplars_per_class=4,
        shrinkage=0.1,
        num_classes=num_classes,
        features=LogPowerDecay(window=WINDOW_SECONDS),
        generator=torch.Generator().manual_seed(1),
    )
    return train_lvq(classifier, x, y).eval()


def split_fit(
    responses, labels, num_classes, reference_rms, *, projection_snrs, lvq_snrs, shrinkage=None
):
    """The projection fit on copies at ``projection_snrs`` (None: clean), the exemplars
    initialised and LVQ-trained on copies at ``lvq_snrs`` (None: clean): which stage the clean
    fit hurts."""

    def data(snrs, seed):
        if snrs is None:
            return responses, labels
        noise = training_noise(reference_rms, snrs)
        return noisy_copies(responses, labels, noise, 4, torch.Generator().manual_seed(seed))

    x, y = data(projection_snrs, 0)
    classifier = fit_classifier(
        x,
        y,
        exemplars_per_class=4,
        shrinkage=shrinkage or (1e-3 if projection_snrs is None else 0.1),
        num_classes=num_classes,
        features=LogPowerDecay(window=WINDOW_SECONDS),
        generator=torch.Generator().manual_seed(1),
    )
    x, y = data(lvq_snrs, 2)
    with torch.no_grad():
        exemplars, _ = init_exemplars(
            classifier.embed(x),
            y,
            4,
            num_classes=num_classes,
            generator=torch.Generator().manual_seed(1),
        )
        classifier.similarity.exemplars.copy_(exemplars)
    return train_lvq(classifier, x, y).eval()


def floor_of(reference_rms, snr):
    """The windowed power of white noise at ``snr``: W sigma^2."""
    return WINDOW * (reference_rms / snr) ** 2


def rows(responses, labels, num_classes, reference_rms, samples):
    """Row name -> (what changed, a function fitting that classifier)."""
    half = torch.cat(
        [torch.arange(r * samples, r * samples + samples // 2) for r in range(num_classes)]
    )
    return {
        "job": ("the job's faithful variant", lambda: faithful(responses, labels, num_classes)),
        "no-lvq": (
            "class means as exemplars, no LVQ",
            lambda: faithful(responses, labels, num_classes, lvq=False),
        ),
        "sequential-lvq": (
            "the paper's online LVQ rule (one sample at a time)",
            lambda: faithful(responses, labels, num_classes, mode="sequential"),
        ),
        "shrinkage-0.1": (
            "Fisher shrinkage 0.1",
            lambda: faithful(responses, labels, num_classes, shrinkage=0.1),
        ),
        "shrinkage-0.5": (
            "Fisher shrinkage 0.5",
            lambda: faithful(responses, labels, num_classes, shrinkage=0.5),
        ),
        "half-samples": (
            "16 training samples per class instead of 32",
            lambda: faithful(responses[half], labels[half], num_classes),
        ),
        "floor-snr30": (
            "log floor at the windowed power of SNR-30 noise",
            lambda: faithful(responses, labels, num_classes, floor=floor_of(reference_rms, 30.0)),
        ),
        "floor-snr7.5": (
            "log floor at the windowed power of SNR-7.5 noise",
            lambda: faithful(responses, labels, num_classes, floor=floor_of(reference_rms, 7.5)),
        ),
        "floor-snr7.5-shrinkage-0.1": (
            "both: the SNR-7.5 floor and shrinkage 0.1",
            lambda: faithful(
                responses, labels, num_classes, shrinkage=0.1, floor=floor_of(reference_rms, 7.5)
            ),
        ),
        "rounded-1e-5": (
            "training responses rounded to 1e-5 rad/s^2 (about 3 significant digits)",
            lambda: faithful(torch.round(responses / 1e-5) * 1e-5, labels, num_classes),
        ),
        "rounded-1e-6": (
            "training responses rounded to 1e-6 rad/s^2",
            lambda: faithful(torch.round(responses / 1e-6) * 1e-6, labels, num_classes),
        ),
        "jitter-snr300": (
            "fit on 4 copies with white noise at SNR 300 (a tenth of the std of Table 1's SNR 30)",
            lambda: split_fit(
                responses,
                labels,
                num_classes,
                reference_rms,
                projection_snrs=(300.0,),
                lvq_snrs=(300.0,),
                shrinkage=1e-3,
            ),
        ),
        "projection-noisy": (
            "projection fit on noisy copies (every Table 1 SNR), exemplars and LVQ on clean",
            lambda: split_fit(
                responses, labels, num_classes, reference_rms, projection_snrs=SNRS, lvq_snrs=None
            ),
        ),
        "exemplars-noisy": (
            "projection fit on clean responses, exemplars and LVQ on noisy copies",
            lambda: split_fit(
                responses, labels, num_classes, reference_rms, projection_snrs=None, lvq_snrs=SNRS
            ),
        ),
        "noise-aware": (
            "the shipped recipe: fit on noisy copies (reference)",
            lambda: noise_aware(responses, labels, num_classes, reference_rms),
        ),
    }


def feature_diagnostics(responses, labels, reference_rms):
    """Sub-noise share of the log-power curve and the noise's shift of the projected features."""
    features = LogPowerDecay(window=WINDOW_SECONDS)
    generator = torch.Generator().manual_seed(5)
    classifier = faithful(responses, labels, int(labels.max()) + 1, lvq=False)
    with torch.no_grad():
        clean = features(responses)
        clean_power = torch.exp(clean)  # the smoothed windowed power at the 256 points
        projected = classifier.embed(responses)
        means = torch.stack([projected[labels == c].mean(0) for c in range(int(labels.max()) + 1)])
        separation = torch.cdist(means, means)
        nearest = separation.masked_fill(torch.eye(means.shape[0], dtype=torch.bool), math.inf)
        result = {"median_nearest_class_distance": float(nearest.min(1).values.median())}
        centred = projected - means[labels]
        within = centred.pow(2).mean(0)  # clean within-class variance per Fisher component
        scatter = (
            clean - torch.stack([clean[labels == c].mean(0) for c in range(means.shape[0])])[labels]
        )
        spectrum = torch.linalg.eigvalsh((scatter.T @ scatter / labels.numel()).double())
        result["within_scatter_eigenvalues_over_largest"] = {
            f"1e-{k}": int((spectrum > spectrum.max() * 10.0**-k).sum()) for k in (3, 6, 9)
        }
        for snr in (30.0, 7.5):
            below = (clean_power < floor_of(reference_rms, snr)).double().mean()
            noisy = GaussianNoise(std=reference_rms / snr)(responses, generator)
            moved = classifier.embed(noisy) - projected
            shift = moved.norm(dim=1)
            ratio = moved.pow(2).mean(0) / within  # noise over clean within-class, per component
            result[f"{snr:g}"] = {
                "share_of_curve_under_noise": float(below),
                "median_projected_shift": float(shift.median()),
                "mean_projected_shift": float(shift.mean()),
                "bias": float(moved.mean(0).norm() / shift.mean()),
                "noise_over_within_variance_per_component": ratio.tolist(),
            }
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache-dir", default=str(ROOT / "outputs" / "cache"))
    parser.add_argument("--rows", nargs="+", help="only these rows")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    start = time.perf_counter()
    data = paper_data(args.cache_dir)
    train, uniform = data.datasets["train"], data.datasets["uniform"]
    responses, labels = train.clean.float(), train.labels
    num_classes = data.partition.num_classes
    reference_rms = float(train.clean.pow(2).mean().sqrt())
    order = torch.argsort(labels, stable=True)  # regions' samples contiguous, for half-samples
    responses, labels = responses[order], labels[order]
    samples = int(torch.bincount(labels).min())
    table = rows(responses, labels, num_classes, reference_rms, samples)
    names = args.rows or list(table)
    results = {
        "num_classes": num_classes,
        "num_test": int(uniform.labels.numel()),
        "reference_rms": reference_rms,
        "rows": {},
    }
    root = np.random.SeedSequence(2029)  # the same records for every row
    for name in names:
        note, fit = table[name]
        began = time.perf_counter()
        classifier = fit()
        with torch.no_grad():
            tables = noise_tables(
                classifier,
                uniform.clean.float(),
                uniform.labels,
                reference_rms=reference_rms,
                snrs=SNRS,
                repeats=10,
                seed=root,
                window_samples=WINDOW,
            )
        results["rows"][name] = {"note": note, **tables, "seconds": time.perf_counter() - began}
        cells = " ".join(f"{100 * r['accuracy']:5.1f}" for r in tables["fixed_noise"])
        print(f"{name:28s} {cells}   ({note})")
    results["features"] = feature_diagnostics(responses, labels, reference_rms)
    print(json.dumps(results["features"], indent=1))
    results["wall_seconds"] = time.perf_counter() - start
    if args.json:
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
