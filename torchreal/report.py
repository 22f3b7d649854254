"""What the training job leaves in its output directory: models, tables, calibration, figures."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from torchreal._io import atomic_write
from torchreal._plotting import pyplot, save_figure
from torchreal.data import GaussianNoise, ProportionalNoise
from torchreal.evaluation import (
    PAPER_TABLE1,
    PAPER_TABLE2,
    format_tables,
    linearized_bayes_accuracy,
    noise_tables,
)
from torchreal.nn import RealizationClassifier

if TYPE_CHECKING:
    from torchreal.lightning.datamodule import ResponseDataModule
    from torchreal.lightning.module import RealizationModule

__all__ = ["export_classifier", "write_report"]

TEST_SETS = ("uniform", "centre", "smooth", "training")


def _write_json(path: Path, data: Any) -> None:
    text = json.dumps(data, indent=2)
    atomic_write(path, lambda file: file.write(text.encode()))


def export_classifier(
    classifier: RealizationClassifier, path: Path, *, program: bool, num_samples: int = 5000
) -> Path:
    """Save ``classifier`` as TorchScript (``.pt``) or, with ``program``, torch.export (``.pt2``).

    The exported program takes (B, num_samples) responses, any batch size B.
    """
    classifier = classifier.cpu().eval()
    if program:
        batch = torch.export.Dim("batch", min=1, max=65536)
        example = torch.zeros(2, num_samples)
        exported = torch.export.export(classifier, (example,), dynamic_shapes=({0: batch},))
        atomic_write(path, lambda file: torch.export.save(exported, file))
    else:
        scripted = torch.jit.script(classifier)
        atomic_write(path, lambda file: torch.jit.save(scripted, file))
    return path


def calibrate(
    classifier: RealizationClassifier, responses: torch.Tensor, labels: torch.Tensor
) -> dict[str, float]:
    """Reject threshold and posterior temperature of ``classifier`` from labelled responses.

    ``reject_distance``: 1.5 x the 99.9th percentile of the distance from a response's projected
    features to the nearest exemplar. ``temperature``: the mean squared distance per projected
    dimension to the nearest exemplar of the response's own class (the within-class variance
    that makes ``softmax(scores / temperature)`` a Gaussian posterior; see torchreal.realize).
    """
    with torch.no_grad():
        embedded = classifier.embed(responses).double()
        exemplars = classifier.similarity.exemplars.double()
        squared = torch.cdist(embedded, exemplars) ** 2
        own = classifier.similarity.exemplar_labels[None, :] == labels[:, None]
        nearest_own = squared.masked_fill(~own, torch.inf).min(dim=-1).values
        return {
            "reject_distance": 1.5
            * float(torch.quantile(squared.min(dim=-1).values.sqrt(), 0.999)),
            "temperature": float(nearest_own.mean()) / embedded.shape[-1],
        }


def write_report(
    module: RealizationModule,
    data: ResponseDataModule,
    output_dir: str | Path,
    *,
    world_size: int = 1,
    fit_seconds: float | None = None,
    repeats: int = 10,
    plots: bool = True,
) -> dict[str, Any]:
    """Evaluate both variants, export the models and write the output directory.

    Writes ``model.pt`` (TorchScript of the recommended variant), ``model_faithful.pt`` or
    ``model_noise_aware.pt`` (the other), ``model.pt2`` (torch.export of the recommended one),
    ``partition.json`` (+ ``.npz``), ``calibration.json``, ``results.json`` and, with ``plots``,
    the figures. Returns the results.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    assert data.partition is not None and data.station is not None  # set up by fit
    recommended = module.settings.recommended
    other = "faithful" if recommended == "noise_aware" else "noise_aware"
    rms = module.reference_rms
    train = data.datasets["train"]
    sets = {
        "uniform": (data.datasets["uniform"].clean, data.datasets["uniform"].labels),
        "centre": (data.datasets["centre"].clean, data.datasets["centre"].labels),
        "smooth": (data.datasets["smooth"].clean, data.datasets["smooth"].labels),
        "training": (train.clean, train.labels),
    }
    variants: dict[str, Any] = {}
    for variant in (recommended, other):
        classifier = module.classifier(variant).cpu().eval()
        with torch.no_grad():
            variants[variant] = {
                name: noise_tables(classifier, x, y, reference_rms=rms, repeats=repeats, seed=1)
                for name, (x, y) in sets.items()
            }
    rows = variants[recommended]["uniform"]["fixed_noise"]
    bayes = {}
    for name in ("uniform", "centre"):
        dataset = data.datasets[name]
        limits = linearized_bayes_accuracy(
            data.station.simulate,
            data.partition,
            dataset.patterns,
            [r["std"] for r in rows],
            seed=1,
        )
        bayes[name] = [{"snr": r["snr"], "accuracy": a} for r, a in zip(rows, limits, strict=True)]
    main = variants[recommended]["uniform"]
    results: dict[str, Any] = {
        "num_classes": data.partition.num_classes,
        "num_test": int(sets["uniform"][1].numel()),
        "world_size": int(world_size),
        "variant": recommended,
        "fixed_noise": main["fixed_noise"],
        "proportional_noise": main["proportional_noise"],
        "reference_rms": rms,
        "repeats": repeats,
        "test_sets": variants[recommended],
        recommended: variants[recommended],
        other: variants[other],
        "bayes_limit": bayes,
        "paper": {
            "table1": [
                {"snr": "inf" if math.isinf(k) else k, "accuracy": v / 100}
                for k, v in PAPER_TABLE1.items()
            ],
            "table2": [
                {"level": level, "floor": floor, "accuracy": value / 100}
                for floor, row in PAPER_TABLE2.items()
                for level, value in row.items()
            ],
        },
        "partition": {
            "simulations": data.partition.info.get("simulations"),
            "seconds": data.partition.info.get("seconds"),
        },
        "fit_seconds": fit_seconds,  # designing the classes, simulating, training
    }
    # Models and what realizing a response needs.
    export_classifier(module.classifier(recommended), out / "model.pt", program=False)
    export_classifier(module.classifier(other), out / f"model_{other}.pt", program=False)
    export_classifier(
        module.classifier(recommended),
        out / "model.pt2",
        program=True,
        num_samples=data.station.num_samples,
    )
    data.partition.save(out / "partition.json")
    # Calibrated on the clean training responses and copies at SNR 15 and 7.5.
    generator = torch.Generator().manual_seed(3)
    noisy = [GaussianNoise(std=rms / snr)(train.clean, generator) for snr in (15.0, 7.5)]
    calibration = calibrate(
        module.classifier(recommended), torch.cat([train.clean, *noisy]), train.labels.repeat(3)
    )
    _write_json(
        out / "calibration.json",
        {
            "dt": data.station.dt,
            "num_samples": data.station.num_samples,
            "num_classes": data.partition.num_classes,
            "variant": recommended,
            **calibration,
        },
    )
    _write_json(out / "results.json", results)
    if plots:
        write_figures(module, data, out, results)
    return results


def print_tables(results: dict[str, Any]) -> str:
    """The tables of every test set and variant, with the paper's numbers and the Bayes limit."""
    blocks = [
        f"{results['num_classes']} classes, {results['num_test']} cases per test set, "
        f"noise drawn {results['repeats']} times"
    ]
    for variant in (
        results["variant"],
        "faithful" if results["variant"] != "faithful" else "noise_aware",
    ):
        for name in TEST_SETS:
            blocks.append(format_tables(results[variant][name], f"{variant}, {name} test set"))
    for name, rows in results["bayes_limit"].items():
        line = ", ".join(f"SNR {r['snr']}: {100 * r['accuracy']:.1f}" for r in rows)
        blocks.append(f"Bayes limit (linearised response), {name}: {line}")
    return "\n\n".join(blocks)


def write_figures(
    module: RealizationModule, data: ResponseDataModule, out: Path, results: dict[str, Any]
) -> None:
    """The paper's figures for this run (5, 6, 8, 9, 10), the confusion matrix, accuracy vs SNR."""
    plt = pyplot()

    from torchreal.features import log_power_decay
    from torchreal.patterns.plots import plot_class_bands

    assert data.station is not None and data.partition is not None
    station, rms = data.station, module.reference_rms
    clean = data.datasets["uniform"].clean[0]
    generator = torch.Generator().manual_seed(0)
    noisy = {
        "SNR 15 (Fig. 9)": GaussianNoise(std=rms / 15)(clean, generator),
        "10 %, MNL 1e-4 (Fig. 10)": ProportionalNoise(0.10, 1e-4)(clean, generator),
        "20 %, MNL 1e-4 (Fig. 10)": ProportionalNoise(0.20, 1e-4)(clean, generator),
    }
    fig, axes = plt.subplots(len(noisy) + 1, 1, figsize=(10, 8), sharex=True, sharey=True)
    axes[0].plot(station.time, clean, lw=0.5)
    axes[0].set_title("clean response (Fig. 5)")
    for ax, (name, x) in zip(axes[1:], noisy.items(), strict=True):
        ax.plot(station.time, x, lw=0.5)
        ax.set_title(name)
    axes[-1].set_xlabel("time after servo shut-off (s)")
    for ax in axes:
        ax.set_ylabel("rad/s$^2$")
    fig.tight_layout()
    save_figure(fig, out / "response.png")

    features = log_power_decay(torch.stack([clean, *noisy.values()]).double())
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, row in zip(["clean", *noisy], features, strict=True):
        ax.plot(row, label=name)
    ax.set(
        xlabel="sample (of 256)",
        ylabel="s(t) = moving average of log q(t)",
        title="log-power decay (Fig. 6)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "log_power_decay.png")

    plot_class_bands(data.partition, out / "classes.png")

    variant = results["variant"]
    classifier = module.classifier(variant).cpu().eval()
    x, y = data.datasets["uniform"].clean, data.datasets["uniform"].labels
    with torch.no_grad():
        predicted = classifier(GaussianNoise(std=rms / 15)(x, torch.Generator().manual_seed(1)))
    classes = data.partition.num_classes
    matrix = np.zeros((classes, classes), dtype=int)
    np.add.at(matrix, (y.numpy(), predicted.numpy()), 1)
    fig, ax = plt.subplots(figsize=(6, 5))
    image = ax.imshow(matrix, cmap="Blues")
    fig.colorbar(image, ax=ax)
    ax.set(
        xlabel="predicted class",
        ylabel="true class",
        title=f"confusion, uniform test set, SNR 15, {variant}",
    )
    fig.tight_layout()
    save_figure(fig, out / "confusion.png")

    fig, ax = plt.subplots(figsize=(7, 4.5))
    finite = [row for row in PAPER_TABLE1 if not math.isinf(row)]
    ax.plot(finite, [PAPER_TABLE1[s] for s in finite], "ks--", label="paper, Table 1")
    for key in (variant, "faithful" if variant != "faithful" else "noise_aware"):
        for name, style in (("uniform", "o-"), ("centre", "^-")):
            rows = [r for r in results[key][name]["fixed_noise"] if r["snr"] != "inf"]
            ax.plot(
                [r["snr"] for r in rows],
                [100 * r["accuracy"] for r in rows],
                style,
                label=f"{key}, {name}",
            )
    for name in ("uniform", "centre"):
        rows = [r for r in results["bayes_limit"][name] if r["snr"] != "inf"]
        ax.plot(
            [r["snr"] for r in rows],
            [100 * r["accuracy"] for r in rows],
            ":",
            label=f"Bayes limit, {name}",
        )
    ax.set(
        xlabel="SNR (rms signal / rms noise)",
        ylabel="percent correct",
        title="accuracy against SNR",
        ylim=(0, 102),
    )
    ax.invert_xaxis()
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "accuracy_vs_snr.png")
