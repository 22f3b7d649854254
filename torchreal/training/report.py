"""What the training job leaves in its output directory: the model, the tables, the figures.

The output directory is a model directory (:mod:`torchreal.model`: the programs, the
classes, the calibration, the structure, the manifest) with the job's own outputs beside it:
``results.json`` (the tables of :mod:`torchreal.evaluation`), the figures
(:mod:`torchreal.evaluation.figures`) and the checkpoint the job writes itself.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchreal._io import atomic_write
from torchreal.data import GaussianNoise, SimulatedResponses
from torchreal.evaluation import (
    PAPER_STDS,
    evaluate,
    linearized_bayes_accuracy,
    paper_tables,
    proportional_floors,
)
from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.evaluation.figures import write_figures
from torchreal.nn import RealizationClassifier
from torchreal.patterns import Dichotomy
from torchreal.sim import Structure, StructureDescription
from torchreal.training.calibration import ship_classifier

__all__ = ["write_report"]


def _write_json(path: Path, data: Any) -> None:
    text = json.dumps(data, indent=2)
    atomic_write(path, lambda file: file.write(text.encode()))


def write_report(
    output_dir: str | Path,
    *,
    classifiers: Mapping[str, RealizationClassifier],
    recommended: str,
    reference_rms: float,
    datasets: Mapping[str, SimulatedResponses],
    dichotomy: Dichotomy,
    structure: Structure,
    description: StructureDescription,
    world_size: int = 1,
    fit_seconds: float | None = None,
    repeats: int = 10,
    training_noise: Mapping[str, Any] | None = None,
    plots: bool = True,
) -> dict[str, Any]:
    """Evaluate every variant, write the model directory, ``results.json`` and the figures.

    Args:
        output_dir: the directory (created).
        classifiers: ``{variant: fitted classifier}``; ``recommended`` is shipped as
            ``model.pt2``/``model.pt``, the others as ``model_<variant>.pt``.
        recommended: the variant shipped.
        reference_rms: the training set's overall rms (Table 1's SNR scale).
        datasets: ``train``, ``uniform``, ``centre`` and ``smooth`` datasets.
        dichotomy: the pattern classes and their training samples.
        structure: the simulated structure.
        description: its description (kept in the model directory).
        world_size: ranks that trained.
        fit_seconds: wall time of the job so far.
        repeats: noise draws per test case.
        training_noise: what the noise-aware variant was trained on (``snrs``, ``levels``,
            ``floor``), kept in ``results.json`` beside the tables it explains.
        plots: write the figures.

    Returns:
        The results written to ``results.json``.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    train = datasets["train"]
    test_sets = {
        name: (datasets[name].clean, datasets[name].labels)
        for name in ("uniform", "centre", "smooth")
    }
    test_sets["training"] = (train.clean, train.labels)
    order = [recommended] + [v for v in classifiers if v != recommended]
    station = description.kind == "station"
    tables = evaluate(
        {v: classifiers[v].cpu().eval() for v in order},
        test_sets,
        reference_rms=reference_rms,
        repeats=repeats,
        # The proportional noise follows the features' window, recorded in the manifest.
        window_samples=int(classifiers[recommended].features.window_samples),
        # The paper's absolute stds are in the station's unit; another structure has none.
        stds=tuple(PAPER_STDS) if station else (),
        # Table 2's floors: the station's own, another structure's at the same ratio to its rms.
        floors=proportional_floors(reference_rms, station=station),
    )
    rows = tables[recommended]["uniform"]["fixed_noise"]
    bayes = {}
    # Streams of their own, one per test set, apart from the classifiers' draws (root 1).
    bayes_seeds = np.random.SeedSequence(2).spawn(2)
    for name, seed in zip(("uniform", "centre"), bayes_seeds, strict=True):
        limits = linearized_bayes_accuracy(
            structure.simulate,
            dichotomy.partition,
            datasets[name].patterns,
            [r["std"] for r in rows],
            seed=seed,
        )
        bayes[name] = [{"snr": r["snr"], "accuracy": a} for r, a in zip(rows, limits, strict=True)]
    main = tables[recommended]["uniform"]
    results: dict[str, Any] = {
        "structure": description.kind,
        "num_classes": dichotomy.num_classes,
        "num_test": int(test_sets["uniform"][1].numel()),
        "world_size": int(world_size),
        "variant": recommended,
        "fixed_noise": main["fixed_noise"],
        "proportional_noise": main["proportional_noise"],
        "absolute_noise": main["absolute_noise"],
        "training_noise": dict(training_noise or {}),
        "reference_rms": reference_rms,
        "repeats": repeats,
        "test_sets": tables[recommended],
        **tables,
        "bayes_estimate": bayes,
        **({"paper": paper_tables()} if station else {}),
        "partition": {
            "simulations": dichotomy.info.get("simulations"),
            "seconds": dichotomy.seconds,
        },
        "fit_seconds": fit_seconds,  # designing the classes, simulating, training
    }
    shipped = classifiers[recommended].cpu().eval()
    # Calibrated on the clean training responses and copies at SNR 15 and 7.5.
    generator = torch.Generator().manual_seed(3)
    noisy = [GaussianNoise(std=reference_rms / snr)(train.clean, generator) for snr in (15.0, 7.5)]
    ship_classifier(
        out,
        shipped,
        partition=dichotomy.partition,
        structure=structure,
        description=description,
        responses=torch.cat([train.clean, *noisy]),
        labels=train.labels.repeat(3),
        clean=train.clean,
        probe=test_sets["uniform"][0],
        others={v: classifiers[v] for v in order[1:]},
        # What the noise-aware copies held (the nuisances' ranges too), beside the model.
        info={"variant": recommended, "training_noise": dict(training_noise or {})},
        # The training patterns' responses, from which the emulated decision is built.
        emulator=EmulatedLikelihood.compress(
            dichotomy.partition, np.asarray(train.patterns), train.clean.double().cpu().numpy()
        ),
    )
    _write_json(out / "results.json", results)
    if plots:
        write_figures(
            out,
            structure=structure,
            classes=dichotomy,
            classifier=shipped,
            uniform=test_sets["uniform"],
            results=results,
        )
    return results
