"""Records from imperfect tests: a structure slightly off, sensor errors, late trigger, pink noise.

For the station and the appendage a small model directory is trained (8 classes of 16
patterns, one exemplar each, as ``benchmarks/hilbert.py`` builds one), and the same
``--records`` patterns, drawn uniformly from the space, are simulated under each condition:

- ``well-specified``: the model's own structure, white noise at SNR 30 (and 15);
- ``stiffness +e %`` / ``inertia +e %``: every joint's stiffness, or every geom's mass and
  density (so every body's mass and inertia), scaled by ``1 + e`` for e = 1, 2, 5;
- ``gain +10 %``: the sensor reads 1.1 times the response;
- ``offset``: a constant of 10 % of the response's rms added, realized as it comes and with
  ``detrend="offset"``;
- ``trigger +d s``: the record starts d = 0.05 or 0.1 s after the release;
- ``pink noise``: noise of power density ``1 / f`` at SNR 30 and 15 instead of white.

Each condition is scored for the first stage (the class of the true pattern), for the
emulated Bayes decision of the model directory's ``emulator.npz`` (``realize(...,
emulated=True)``: no simulation per record, white noise assumed) and for refine, without and
with the record's nuisances (its class, how often its misfit test fires, its
median misfit ratio, how often it ran out of its simulation budget: a fit that did not
converge is no misfit verdict). The model's config names every joint with a spring as its
model-error group (``model_error: {stiffness: [...]}``), so ``nuisance=True`` fits the gain,
offset, time shift and that group's stiffness scale with the knot values
(:mod:`torchreal.inference.nuisance`); ``refine_frequency`` is the same fit with the
frequency scale in the stiffness scale's place, the default of a config that names no group.
The misfit test's operating curve follows: the share of well-specified records (SNR 100, 30
and 15) flagged (false alarms) and of records of another structure flagged (stiffness x 1.25
and masses x 0.8: its modes 25 % higher) against the threshold, and both at the threshold
the model calibrated for a 1 % false alarm. ``aims`` judges the issue's: refine with the
nuisances keeps at least 95 % of its well-specified accuracy (SNR 30) with the stiffness 2 %
off and with the gain 10 % off, and the misfit test detects at least 95 % of the other
structure's records.

The aims need a finer resolution than one record in eight: they are judged on their own
``--aim-records`` patterns (32 by default, drawn apart from the table's) under the three
conditions they name (``aim_conditions`` in the JSON); ``--extend`` adds those rows to an
earlier run's JSON instead of running the table again.

    python benchmarks/robustness.py [--records 8] [--aim-records 32]
        [--json results/robustness.json] [--plot results/robustness.png]
    python benchmarks/robustness.py --extend results/robustness.json --json ...

About 22 minutes on one core with the defaults (22 measured, 17 of them the station's);
``--records 2 --aim-records 2`` for a quick look.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._models.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._models import write_small_model
from torchreal._io import atomic_write
from torchreal.inference import realize, refine
from torchreal.inference.nuisance import NUISANCES
from torchreal.model import load_model
from torchreal.sim import StructureDescription

STRUCTURES = {
    "station": {"station": {"duration": 8.0}},
    "appendage": {"appendage": {"duration": 10.0}},
}
THRESHOLDS = np.round(np.arange(0.9, 3.01, 0.05), 2)
# The conditions the aims are judged on, scored again on their own --aim-records patterns.
AIM_CONDITIONS = ("well-specified, SNR 30", "stiffness +2 %", "gain +10 %")
# Another structure: stiffer and lighter, its modes sqrt(1.25 / 0.8) = 1.25 times higher.
OTHER = {"stiffness": 1.25, "inertia": 0.8}


def _model(directory: Path, description: StructureDescription) -> None:
    """A small model directory: 8 classes of 16 patterns, one exemplar each; its config names
    every joint with a spring as its model-error group."""
    springs = description.build(nthread=1).springs
    options = {**description.options, "model_error": {"stiffness": list(springs)}}
    grouped = dataclasses.replace(description, options=options)
    write_small_model(directory, grouped, regions=8, samples=16)


def _pink(size: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-variance noise of power density 1 / f (the mean removed)."""
    spectrum = np.fft.rfft(rng.standard_normal(size))
    f = np.fft.rfftfreq(size)
    spectrum[1:] /= np.sqrt(f[1:])
    spectrum[0] = 0.0
    noise = np.fft.irfft(spectrum, n=size)
    return np.asarray(noise / noise.std())


Record = Callable[[np.ndarray, np.random.Generator], tuple[np.ndarray, dict[str, Any]]]


def _conditions(description: StructureDescription, dt: float) -> dict[str, tuple[Any, Record]]:
    """``{name: (the description simulated, record from a clean response and a generator)}``."""

    def white(snr: float) -> Record:
        return lambda c, rng: (c + c.std() / snr * rng.standard_normal(c.size), {})

    def late(seconds: float) -> Record:
        shift = round(seconds / dt)
        return lambda c, rng: (white(30.0)(c, rng)[0][shift:], {})

    def offset(detrend: str) -> Record:
        return lambda c, rng: (white(30.0)(c, rng)[0] + 0.1 * c.std(), {"detrend": detrend})

    conditions: dict[str, tuple[Any, Record]] = {
        "well-specified, SNR 30": (description, white(30.0)),
        "well-specified, SNR 15": (description, white(15.0)),
    }
    for e in (1, 2, 5):
        conditions[f"stiffness +{e} %"] = (
            description.perturbed(stiffness=1 + e / 100),
            white(30.0),
        )
    for e in (1, 2, 5):
        conditions[f"inertia +{e} %"] = (description.perturbed(inertia=1 + e / 100), white(30.0))
    conditions["gain +10 %"] = (description, lambda c, rng: (1.1 * white(30.0)(c, rng)[0], {}))
    conditions["offset 10 % rms"] = (description, offset("none"))
    conditions["offset 10 % rms, removed"] = (description, offset("offset"))
    for seconds in (0.05, 0.1):
        conditions[f"trigger +{seconds} s"] = (("late", seconds), late(seconds))
    for snr in (30.0, 15.0):
        conditions[f"pink noise, SNR {snr:g}"] = (
            description,
            functools.partial(
                lambda c, rng, snr: (c + c.std() / snr * _pink(c.size, rng), {}), snr=snr
            ),
        )
    return conditions


def _longer(description: StructureDescription, seconds: float) -> StructureDescription:
    options = dict(description.options)
    options["duration"] = float(options["duration"]) + seconds
    return dataclasses.replace(description, options=options)


def _refined(fits: list[Any], truth: list[int]) -> dict[str, Any]:
    """Refine's scores over records: its class, misfit flags and ratio, convergence."""
    if not fits:
        return {"accuracy": 0.0, "misfit_rate": None, "median_misfit_ratio": None}
    return {
        "accuracy": float(np.mean([f.class_index == c for f, c in zip(fits, truth, strict=True)])),
        "misfit_rate": float(np.mean([f.misfit for f in fits])),
        "median_misfit_ratio": float(np.median([f.misfit_ratio for f in fits])),
        "not_converged": float(np.mean([not f.converged for f in fits])),
    }


def _score(model: Any, patterns: np.ndarray, responses: np.ndarray, record: Record, seed: int):
    rng = np.random.default_rng(seed)
    truth = model.partition.classify(patterns)
    first, emulated, fits, nuisance, frequency, kept, refused = [], [], [], [], [], [], 0
    for pattern_class, clean in zip(truth, responses, strict=True):
        values, options = record(clean, rng)
        try:
            answer = realize(values, model, emulated=True, **options)
        except ValueError:
            refused += 1
            first.append(False)
            emulated.append(False)
            continue
        first.append(answer.class_index == pattern_class)
        emulated.append(answer.emulated_class == pattern_class)
        kept.append(int(pattern_class))
        fits.append(refine(values, model, **options))
        nuisance.append(refine(values, model, nuisance=True, **options))
        frequency.append(refine(values, model, nuisance=list(NUISANCES), **options))
    plain, fitted = _refined(fits, kept), _refined(nuisance, kept)
    scaled = _refined(frequency, kept)
    share = len(kept) / len(truth)  # a refused record counts as wrong
    return {
        "first_stage": float(np.mean(first)),
        "emulated": float(np.mean(emulated)),
        "refine": plain["accuracy"] * share,
        "refine_nuisance": fitted["accuracy"] * share,
        "misfit_rate": plain["misfit_rate"],
        "misfit_rate_nuisance": fitted["misfit_rate"],
        "median_misfit_ratio": plain["median_misfit_ratio"],
        "median_misfit_ratio_nuisance": fitted["median_misfit_ratio"],
        "not_converged": plain.get("not_converged"),
        "not_converged_nuisance": fitted.get("not_converged"),
        "refine_frequency": scaled["accuracy"] * share,
        "misfit_rate_frequency": scaled["misfit_rate"],
        "not_converged_frequency": scaled.get("not_converged"),
        "refused": refused,
    }


def _ratios(
    model: Any, responses: np.ndarray, snrs: tuple[float, ...], seed: int, nuisance: bool
) -> list[float]:
    rng = np.random.default_rng(seed)
    ratios = []
    for snr in snrs:
        for clean in responses:
            record = clean + clean.std() / snr * rng.standard_normal(clean.size)
            ratios.append(refine(record, model, nuisance=nuisance).misfit_ratio)
    return ratios


def _curve(well: list[float], wrong: list[float], threshold: float) -> dict[str, Any]:
    return {
        "false_alarm_at_calibrated": float(np.mean(np.asarray(well) > threshold)),
        "detection_at_calibrated": float(np.mean(np.asarray(wrong) > threshold)),
        "well_specified_ratios": well,
        "other_structure_ratios": wrong,
        "curve": {
            "threshold": THRESHOLDS.tolist(),
            "false_alarm": [float(np.mean(np.asarray(well) > t)) for t in THRESHOLDS],
            "detection": [float(np.mean(np.asarray(wrong) > t)) for t in THRESHOLDS],
        },
    }


def judge(rows: dict[str, Any], misfit: dict[str, Any]) -> dict[str, Any]:
    """The issue's aims on one structure's numbers.

    Refine with the nuisances keeps at least 95 % of its well-specified accuracy (SNR 30) with
    the stiffness 2 % off and with the gain 10 % off; the misfit test (with the nuisances)
    detects at least 95 % of the other structure's records at its calibrated threshold.
    """
    well = rows["well-specified, SNR 30"]["refine_nuisance"]
    kept = {
        condition: rows[condition]["refine_nuisance"] / well if well else None
        for condition in ("stiffness +2 %", "gain +10 %")
    }
    detected = misfit["refine_nuisance"]["detection_at_calibrated"]
    return {
        "refine_nuisance_kept": kept,
        "keeps_95_percent": all(k is not None and k >= 0.95 for k in kept.values()),
        "detects_95_percent_at_1_percent": detected >= 0.95,
    }


def _rows(
    name: str,
    model: Any,
    description: StructureDescription,
    patterns: np.ndarray,
    names: tuple[str, ...] | None = None,
) -> tuple[dict[str, Any], dict[Any, np.ndarray]]:
    """Each condition's scores on ``patterns`` (only ``names``, if given), and the responses."""
    structure = description.build(nthread=1)
    rows = {}
    simulated: dict[Any, np.ndarray] = {}
    for n, (condition, (source, record)) in enumerate(
        _conditions(description, structure.dt).items()
    ):
        if names is not None and condition not in names:
            continue
        key = source if isinstance(source, tuple) else source.mjcf
        if key not in simulated:
            built = (
                _longer(description, source[1]) if isinstance(source, tuple) else source
            ).build(nthread=1)
            simulated[key] = np.atleast_2d(built.simulate(patterns))
        rows[condition] = _score(model, patterns, simulated[key], record, seed=n)
        print(f"{name:>10}  {condition:<26}  {json.dumps(rows[condition])}", flush=True)
    return rows, simulated


def _setup(name: str, workdir: Path) -> tuple[StructureDescription, Any]:
    """The structure's description and its small model (deterministic: the same each run)."""
    description = StructureDescription.from_config(STRUCTURES[name])
    directory = workdir / name
    _model(directory, description)
    return description, load_model(directory)


def aim_rows(name: str, aim_records: int, workdir: Path) -> dict[str, Any]:
    """The aims' conditions scored on ``aim_records`` patterns of their own."""
    description, model = _setup(name, workdir)
    space = description.build(nthread=1).parameter_space
    patterns = space.sample(aim_records, np.random.default_rng(2027))
    rows, _ = _rows(f"{name} aims", model, description, patterns, AIM_CONDITIONS)
    return rows


def run_structure(name: str, records: int, workdir: Path, aim_records: int = 32) -> dict[str, Any]:
    began = time.perf_counter()
    description, model = _setup(name, workdir)
    structure = description.build(nthread=1)
    patterns = structure.parameter_space.sample(records, np.random.default_rng(2026))
    rows, simulated = _rows(name, model, description, patterns)
    clean = simulated[description.mjcf]
    other = np.atleast_2d(description.perturbed(**OTHER).build(nthread=1).simulate(patterns))
    snrs = (100.0, 30.0, 15.0)
    threshold = model.calibration.misfit_threshold
    misfit = {
        "calibrated_threshold": threshold,
        "snrs": list(snrs),
        "other_structure": OTHER,
    }
    for label, nuisance in (("refine", False), ("refine_nuisance", True)):
        well = _ratios(model, clean, snrs, seed=100, nuisance=nuisance)
        wrong = _ratios(model, other, snrs, seed=200, nuisance=nuisance)
        misfit[label] = _curve(well, wrong, threshold)
        print(
            f"{name:>10}  misfit test ({label}): false alarms "
            f"{100 * misfit[label]['false_alarm_at_calibrated']:.1f} %, other structure "
            f"detected {100 * misfit[label]['detection_at_calibrated']:.1f} %",
            flush=True,
        )
    aimed = aim_rows(name, aim_records, workdir)
    return {
        "num_classes": model.num_classes,
        "records": records,
        "conditions": rows,
        "misfit": misfit,
        "aim_records": aim_records,
        "aim_conditions": aimed,
        "aims": judge(aimed, misfit),
        "seconds": time.perf_counter() - began,
    }


def plot_results(output: dict[str, Any], path: Path) -> Path:
    """Refine's accuracy per condition, and the misfit test's operating curves; a PNG."""
    from torchreal._plotting import save_figure, subplots

    structures = output["structures"]
    fig, axes = subplots(len(structures), 2, figsize=(12, 3.6 * len(structures)), squeeze=False)
    for (bars, curves), (name, result) in zip(axes, structures.items(), strict=True):
        conditions = list(result["conditions"])
        y = np.arange(len(conditions))
        series = [
            ("first_stage", "first stage"),
            ("emulated", "emulated decision"),
            ("refine", "refine"),
            ("refine_nuisance", "refine + nuisances (stiffness group)"),
            ("refine_frequency", "refine + nuisances (frequency scale)"),
        ]
        series = [(k, label) for k, label in series if k in result["conditions"][conditions[0]]]
        height = 0.8 / len(series)
        for n, (key, label) in enumerate(series):
            values = [100 * result["conditions"][c][key] for c in conditions]
            offset = (n - (len(series) - 1) / 2) * height
            bars.barh(y + offset, values, height=height, label=label)
        bars.set_yticks(y, conditions, fontsize=7)
        bars.invert_yaxis()
        bars.set(xlabel="percent correct", xlim=(0, 100), title=f"{name}: the class")
        bars.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
        misfit = result["misfit"]
        for key, style in (("refine", "--"), ("refine_nuisance", "-")):
            curve = misfit[key]["curve"]
            curves.plot(
                curve["threshold"],
                100 * np.asarray(curve["false_alarm"]),
                style,
                color="C3",
                label=f"false alarms ({key})",
            )
            curves.plot(
                curve["threshold"],
                100 * np.asarray(curve["detection"]),
                style,
                color="C0",
                label=f"other structure detected ({key})",
            )
        curves.axvline(misfit["calibrated_threshold"], color="0.4", lw=0.8)
        curves.set(
            xlabel="misfit threshold",
            ylabel="percent of records flagged",
            title=f"{name}: the misfit test (grey: its 1 % threshold)",
        )
        curves.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=8, help="patterns per condition")
    parser.add_argument(
        "--aim-records", type=int, default=32, help="patterns per condition the aims judge"
    )
    parser.add_argument(
        "--extend", type=Path, help="add the aims' rows to an earlier run's JSON (with --json)"
    )
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument(
        "--structures", nargs="+", default=list(STRUCTURES), choices=list(STRUCTURES)
    )
    parser.add_argument("--plot", type=Path, help="draw the results as a PNG here")
    parser.add_argument(
        "--from-json", type=Path, help="draw the results of an earlier run (with --plot)"
    )
    args = parser.parse_args(argv)
    if args.from_json is not None:
        if args.plot is None:
            parser.error("--from-json draws a figure: give --plot")
        plot_results(json.loads(args.from_json.read_text()), args.plot)
        return 0
    if args.records < 1 or args.aim_records < 1:
        parser.error("--records and --aim-records must be at least 1")
    torch.set_num_threads(1)
    began = time.perf_counter()
    if args.extend is not None:
        if args.json is None:
            parser.error("--extend writes the extended results: give --json")
        output = json.loads(args.extend.read_text())
        with tempfile.TemporaryDirectory() as workdir:
            for name in args.structures:
                entry = output["structures"][name]
                started = time.perf_counter()
                entry["aim_records"] = args.aim_records
                entry["aim_conditions"] = aim_rows(name, args.aim_records, Path(workdir))
                entry["aims"] = judge(entry["aim_conditions"], entry["misfit"])
                entry["seconds"] += time.perf_counter() - started
        output["wall_seconds"] += time.perf_counter() - began
    else:
        with tempfile.TemporaryDirectory() as workdir:
            results = {
                name: run_structure(name, args.records, Path(workdir), args.aim_records)
                for name in args.structures
            }
        output = {
            "structures": results,
            "versions": {"torch": torch.__version__, "mujoco": mujoco.__version__},
            "wall_seconds": time.perf_counter() - began,
        }
    if args.json is not None:
        text = json.dumps(output, indent=2) + "\n"
        atomic_write(args.json, lambda file: file.write(text.encode()))
    if args.plot is not None:
        plot_results(output, args.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
