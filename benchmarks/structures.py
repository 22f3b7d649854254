"""The first stage, refine, the Bayes estimate and sbi's NPE on a suite of structures.

    python benchmarks/structures.py [--quick] [--json PATH] [--structures NAME ...]
        [--draws N] [--refine-records N] [--output-dir DIR] [--cache-dir DIR]
        [--set KEY=VALUE ...] [--plot PNG] [--replot JSON --plot PNG]

Every structure of :data:`SUITE` is trained by the training job (:func:`torchreal.train`) from
its small config ``benchmarks/structures/NAME.yaml`` (192 samples per region, at most 8 classes,
128 test cases, 8 LVQ epochs, the projection fit on the cells of the cuts, ``model.fisher_cells``,
and the knot values read off its ten leading directions, ``model.regression``),
into ``--output-dir``/NAME; a model directory that is complete
and was trained from the same config and options is used again, so a killed run resumes. Then,
on the uniform test patterns and the very same noisy records (``benchmarks/_peers/records.py``:
one ``SeedSequence``, a stream per setting and draw) at SNR inf, 100, 30, 15 and 7.5:

- ``first-stage``: the model directory's noise-aware classifier, as :func:`torchreal.realize`
  computes it, on every case and draw;
- ``refine``: :func:`torchreal.inference.refine` on the first ``--refine-records`` cases, first
  draw (the simulations per record are the cost), with the share of true knot values inside its
  90 % band, per knot, pooled over the settings;
- ``bayes-estimate``: :func:`torchreal.evaluation.linearized_bayes_accuracy` on the same test
  patterns (its own noise draws), and the Bayes decision on exactly refine's records, which
  refine is judged against;
- ``sbi-npe``: sbi's neural posterior estimation on the log-power features
  (``benchmarks/_peers/npe.py``), when sbi is importable; otherwise the row is absent and the
  JSON's ``notes`` say why.

Every row but the Bayes estimate also reads the job's smooth test curves (``smooth``: curves of
another form than the model's, each labelled by the class of its values at the knots) under the
same settings, each record from its own stream (the uniform records are as they were), into the
JSON's ``smooth``. The Bayes estimate is of records of the model's own form, so it has no
smooth row.

The JSON also holds each structure's aims (the first stage within 3 points of the Bayes
estimate, never more than 2 points worse on a cleaner record than on a noisier one, refine
within 1 point of the Bayes estimate, the band's coverage 85-95 % at every knot), met or not,
and under ``sampling`` each of those differences with its standard error, the test cases the
sampling units (:func:`paired_difference`), and a verdict: met, missed by less than
:data:`SAMPLING_Z` standard errors (within sampling error), or missed; under ``pooled`` the
same differences averaged over the structures run (:func:`pooled_sampling`), so that a gap of
one sign on every structure, within each one's error, is judged on them all.
``--set KEY=VALUE`` passes a job option to every training (``--set
model.train_snrs=[.inf,300,100,30,15,10,7.5]``; give another ``--output-dir``). ``--quick``: 8
samples per region, at most 4 classes, 16 test cases, 3 epochs, 2 draws, refine on 2 records.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._peers.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers import report
from benchmarks._peers.paper import write_json
from benchmarks._peers.records import MORE_SNRS, ROOT_SEED, SETTINGS, draw_records
from benchmarks.accuracy import (
    SET_LEVEL,
    Method,
    Outcome,
    Prediction,
    Problem,
    band_hits,
    is_station,
    load_problem,
    make_peer,
    noise_aware_method,
    peer_method,
    peer_training_set,
    refinement_method,
    refinement_summary,
    run_method,
    window_samples,
)
from torchreal import train
from torchreal._plotting import save_figure, subplots
from torchreal.evaluation.bayes import linearized_bayes_correct
from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.inference import refine
from torchreal.model import ModelDirectoryError, load_model

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "benchmarks" / "structures"
SUITE = {
    "station": "the paper's space station: gimbal damper, four accelerometers, no gravity",
    "appendage": "a boom and panel: four hinges, rigid panel on a flexible boom, root damper",
    "slider": "a mass on a spring: one slide joint, rigid, no gravity",
    "pendulum": "a pendulum: one hinge, rigid, its swing governed by gravity",
    "beam": "a flexible beam of four hinged links: one unknown shared by two joints",
}
"""The suite: ``benchmarks/structures/NAME.yaml`` for each name, and what sets it apart."""

SNRS = ("inf", "100", "30", "15", "7.5")
ROWS = ("first-stage", "emulated", "refine", "bayes-estimate", "sbi-npe")
QUICK = {
    "data.samples_per_region": 8,
    "data.max_regions": 4,
    "data.num_test": 16,
    "trainer.max_epochs": 3,
}
FIRST_STAGE_GAP = 0.03  # the aims, as fractions
CLEANER_WORSE = 0.02
REFINE_GAP = 0.01
COVERAGE = (0.85, 0.95)
SAMPLING_Z = 1.96  # an aim missed by less than this many standard errors: within sampling error
GAP_BOUNDS = {
    "first_stage_minus_bayes": -FIRST_STAGE_GAP,
    "refine_minus_bayes": -REFINE_GAP,
    "first_stage_minus_sbi": 0.0,
    "emulated_minus_bayes": -FIRST_STAGE_GAP,
    "emulated_minus_sbi": 0.0,
}
"""The least each of :func:`sampling`'s differences may be, as a fraction: its aim."""
_STAMP = "suite.json"  # beside a model the suite trained: the config and options it came from


def suite_settings() -> tuple[Any, ...]:
    """The suite's settings (:data:`SNRS`), in order: white noise at each SNR."""
    by_key = {s.key: s for s in SETTINGS + MORE_SNRS}
    return tuple(by_key[key] for key in SNRS)


# -- training ---------------------------------------------------------------------------------


def _stamp(config: Path, overrides: dict[str, Any]) -> dict[str, Any]:
    text = config.read_bytes() + b"".join(
        (CONFIGS / name).read_bytes() for name in sorted(_mjcf_files(config))
    )
    # The config by its place in the checkout: a copy of the checkout elsewhere resumes.
    name = config.relative_to(ROOT) if config.is_relative_to(ROOT) else config
    return {"config": str(name), "sha256": hashlib.sha256(text).hexdigest(), **overrides}


def _mjcf_files(config: Path) -> list[str]:
    structure = (yaml.safe_load(config.read_text()) or {}).get("data", {}).get("structure", {})
    return [structure["mjcf"]] if "mjcf" in structure else []


def _complete(directory: Path, stamp: dict[str, Any]) -> bool:
    """Whether ``directory`` is a whole model directory trained from ``stamp``'s config."""
    path = directory / _STAMP
    if not path.is_file() or not (directory / "config.yaml").is_file():
        return False
    if json.loads(path.read_text()) != stamp or not (directory / "results.json").is_file():
        return False
    try:
        load_model(directory)
    except (FileNotFoundError, ModelDirectoryError, ValueError):
        return False
    return True


def trained(name: str, args: argparse.Namespace) -> tuple[Path, float | None]:
    """The model directory of structure ``name``, trained unless complete, and the seconds."""
    config = CONFIGS / f"{name}.yaml"
    directory = args.output_dir / name
    overrides = {"data.cache_dir": str(args.cache_dir), **(QUICK if args.quick else {})}
    overrides.update(args.set)
    stamp = _stamp(config, overrides)
    if _complete(directory, stamp):
        print(f"[{name}] model directory {directory} is complete: not trained again")
        return directory, None
    print(f"[{name}] training {config.relative_to(ROOT)} into {directory}")
    start = time.perf_counter()
    train(config, output_dir=directory, overrides=overrides)
    (directory / _STAMP).write_text(json.dumps(stamp, indent=1) + "\n")
    return directory, time.perf_counter() - start


def require_suite_models(parser: argparse.ArgumentParser, models: Path, names: list[str]) -> None:
    """End with ``error: ...`` and exit status 2 unless ``models`` holds each suite model.

    For the benchmarks that read the models this script trains (``--output-dir``).
    """
    missing = [n for n in names if not (models / n / "manifest.json").is_file()]
    if missing:
        parser.exit(
            2,
            f"error: no suite model of {', '.join(missing)} under {models}; train them "
            f"with python benchmarks/structures.py --output-dir {models}\n",
        )


# -- evaluating -------------------------------------------------------------------------------


def aims(
    rows: dict[str, dict[str, float]],
    coverage: list[float],
    paired: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Each aim of the issue, with the numbers it is judged on.

    Args:
        rows: ``{row: {snr: accuracy}}`` with ``first-stage``, ``bayes-estimate`` and
            ``refine``.
        coverage: the band's coverage per knot.
        paired: ``{snr: accuracy}`` of the Bayes decision on exactly refine's records, which
            refine is judged against (a record on a class's face is a coin for both; the
            estimate over every case has its own noise draws); None: ``rows``' estimate.
    """
    first, bayes, fit = rows["first-stage"], rows["bayes-estimate"], rows["refine"]
    against = bayes if paired is None else paired
    below, worse = _reader_aims(first, bayes)
    refined = {s: fit[s] - against[s] for s in SNRS}
    judged = {
        "first_stage_minus_bayes": below,
        "first_stage_within_3_of_bayes": all(v >= -FIRST_STAGE_GAP - 1e-9 for v in below.values()),
        "cleaner_worse_by_at_most": max(worse, 0.0),
        "never_2_worse_on_cleaner": worse <= CLEANER_WORSE + 1e-9,
        "refine_minus_bayes": refined,
        "refine_within_1_of_bayes": all(v >= -REFINE_GAP - 1e-9 for v in refined.values()),
        "coverage_85_95_at_every_knot": all(COVERAGE[0] <= c <= COVERAGE[1] for c in coverage),
    }
    if "emulated" in rows:  # the first stage's aims, for the emulated decision
        below, worse = _reader_aims(rows["emulated"], bayes)
        judged |= {
            "emulated_minus_bayes": below,
            "emulated_within_3_of_bayes": all(v >= -FIRST_STAGE_GAP - 1e-9 for v in below.values()),
            "emulated_cleaner_worse_by_at_most": max(worse, 0.0),
            "emulated_never_2_worse_on_cleaner": worse <= CLEANER_WORSE + 1e-9,
        }
    return judged


def _reader_aims(
    reader: dict[str, float], bayes: dict[str, float]
) -> tuple[dict[str, float], float]:
    """A reader's difference from the Bayes estimate per SNR, and the most it loses on a
    cleaner record than on a noisier one."""
    below = {s: reader[s] - bayes[s] for s in SNRS}
    worse = max(
        reader[SNRS[j]] - reader[SNRS[i]] for i in range(len(SNRS)) for j in range(i + 1, len(SNRS))
    )
    return below, worse


def paired_difference(first: NDArray, second: NDArray) -> dict[str, float]:
    """The mean of ``first - second`` and its standard error, the test cases the sampling units.

    Both are ``(cases, ...)``: a row per test case, its records (noise draws, settings) after
    it; the two may hold other records of the same cases (the Bayes estimate draws its own
    noise). A case's records share its pattern, so they are not independent: the error is that
    of the mean over cases of each case's mean difference (a cluster, or paired, standard
    error), zero where every case differs alike.
    """
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(second, dtype=np.float64)
    if a.shape[0] != b.shape[0] or a.shape[0] < 2:
        raise ValueError(
            f"first and second need the same cases, two or more: {a.shape[0]} and {b.shape[0]}"
        )
    per_case = a.reshape(a.shape[0], -1).mean(axis=1) - b.reshape(b.shape[0], -1).mean(axis=1)
    return {
        "difference": float(per_case.mean()),
        "se": float(per_case.std(ddof=1) / np.sqrt(per_case.size)),
    }


def verdict(value: float, se: float, low: float, high: float = np.inf) -> str:
    """``"met"``, ``"within sampling error"`` or ``"missed"``: ``value`` against ``[low, high]``.

    Within sampling error: outside the range, but by less than :data:`SAMPLING_Z` standard
    errors ``se``, so these records cannot tell it from an aim met.
    """
    reach = SAMPLING_Z * se
    if low - 1e-9 <= value <= high + 1e-9:
        return "met"
    if value + reach >= low - 1e-9 and value - reach <= high + 1e-9:
        return "within sampling error"
    return "missed"


def sampling(
    per_case: dict[str, dict[str, NDArray]],
    refine_correct: dict[str, NDArray],
    bayes_on_refine: dict[str, NDArray],
    inside: NDArray,
) -> dict[str, Any]:
    """The aims' differences with their standard errors, and a verdict for each (the JSON's).

    Args:
        per_case: ``{row: {snr: (cases, records) correct}}`` for ``first-stage``,
            ``bayes-estimate`` and, where they ran, ``emulated`` and ``sbi-npe``, on the same
            test cases.
        refine_correct: ``{snr: (cases,)}`` refine's records, right or not.
        bayes_on_refine: ``{snr: (cases,)}`` the Bayes decision on exactly those records.
        inside: ``(cases, settings, K)`` whether each of refine's bands holds the true value.
    """
    first = per_case["first-stage"]
    gaps: dict[str, dict[str, dict[str, float]]] = {
        "first_stage_minus_bayes": {
            s: paired_difference(first[s], per_case["bayes-estimate"][s]) for s in SNRS
        },
        "refine_minus_bayes": {
            s: paired_difference(refine_correct[s], bayes_on_refine[s]) for s in SNRS
        },
    }
    if "sbi-npe" in per_case:
        gaps["first_stage_minus_sbi"] = {
            s: paired_difference(first[s], per_case["sbi-npe"][s]) for s in SNRS
        }
    if "emulated" in per_case:
        emulated = per_case["emulated"]
        gaps["emulated_minus_bayes"] = {
            s: paired_difference(emulated[s], per_case["bayes-estimate"][s]) for s in SNRS
        }
        if "sbi-npe" in per_case:
            gaps["emulated_minus_sbi"] = {
                s: paired_difference(emulated[s], per_case["sbi-npe"][s]) for s in SNRS
            }
    # Each pair of settings, cleaner minus noisier (the same cases, other noise).
    cleaner = {
        f"{SNRS[i]} - {SNRS[j]}": paired_difference(first[SNRS[i]], first[SNRS[j]])
        for i in range(len(SNRS))
        for j in range(i + 1, len(SNRS))
    }
    coverage = []
    for k in range(inside.shape[2]):
        # A share is its difference from none: the same cluster error over the cases.
        share = paired_difference(inside[:, :, k], np.zeros(inside.shape[:2]))
        coverage.append({"share": share["difference"], "se": share["se"]})
    verdicts: dict[str, Any] = _gap_verdicts(gaps)
    verdicts["cleaner_minus_noisier"] = {
        k: verdict(e["difference"], e["se"], -CLEANER_WORSE) for k, e in cleaner.items()
    }
    verdicts["coverage_per_knot"] = [verdict(c["share"], c["se"], *COVERAGE) for c in coverage]
    return {
        "z": SAMPLING_Z,
        "cases": int(next(iter(first.values())).shape[0]),
        "refine_cases": int(inside.shape[0]),
        **gaps,
        "cleaner_minus_noisier": cleaner,
        "coverage_per_knot": coverage,
        "verdicts": verdicts,
    }


def pooled_sampling(structures: dict[str, Any]) -> dict[str, Any]:
    """Each aim's difference averaged over the structures, with its standard error and verdict.

    The structures' records are drawn independently, so the mean of ``n`` differences has the
    standard error ``sqrt(sum se^2) / n``. An aim a structure cannot tell from met may still be
    missed by the suite as a whole: a gap of the same sign on every structure.

    Args:
        structures: ``{name: entry}`` of this run, each with its ``sampling``.
    """
    sampled = [entry["sampling"] for entry in structures.values()]
    gaps: dict[str, Any] = {}
    for name in GAP_BOUNDS:
        if not all(name in s for s in sampled):
            continue
        gaps[name] = {}
        for snr in SNRS:
            differences = [s[name][snr]["difference"] for s in sampled]
            errors = [s[name][snr]["se"] for s in sampled]
            gaps[name][snr] = {
                "difference": float(np.mean(differences)),
                "se": float(np.sqrt(np.sum(np.square(errors))) / len(sampled)),
            }
    return {
        "z": SAMPLING_Z,
        "structures": list(structures),
        **gaps,
        "verdicts": _gap_verdicts(gaps),
    }


def _gap_verdicts(gaps: dict[str, dict[str, dict[str, float]]]) -> dict[str, dict[str, str]]:
    """:func:`verdict` of every difference in ``gaps`` against its aim in :data:`GAP_BOUNDS`."""
    return {
        name: {s: verdict(e["difference"], e["se"], GAP_BOUNDS[name]) for s, e in by_snr.items()}
        for name, by_snr in gaps.items()
    }


def _band_hits(extras: dict[str, NDArray], patterns: NDArray, cases: int) -> NDArray:
    """``(cases, settings, K)``: whether refine's band held each true knot value, by test case.

    ``extras``: refine's, concatenated over the settings.
    """
    truth = extras["patterns"]
    hits = band_hits(extras)
    grid = np.zeros((cases, len(SNRS), truth.shape[1]), dtype=bool)
    for n, key in enumerate(SNRS):
        rows = np.flatnonzero(extras["setting"] == key)
        if rows.size != cases or not np.array_equal(truth[rows], patterns[:cases]):
            raise ValueError(f"refine's records at SNR {key} are not the first {cases} cases")
        grid[:, n] = hits[rows]
    return grid


def evaluate(name: str, directory: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Every row of one structure on its records (see the module docstring)."""
    start = time.perf_counter()
    problem = load_problem(directory, args.cache_dir, None)  # every test case
    model = problem.model
    structure = model.build_structure(nthread=1)
    settings = suite_settings()
    patterns, labels, clean = problem.tests["uniform"]
    tests = {
        "uniform": draw_records(
            "uniform",
            patterns,
            labels,
            clean,
            settings,
            draws=args.draws,
            reference_rms=problem.reference_rms,
            window_samples=window_samples(model),
            station=is_station(model),
        )
    }
    smooth = problem.data.datasets["smooth"]
    other = draw_records(
        "smooth",
        np.asarray(smooth.patterns),
        smooth.labels.numpy(),
        smooth.clean.double().numpy(),
        settings,
        draws=args.draws,
        reference_rms=problem.reference_rms,
        window_samples=window_samples(model),
        station=is_station(model),
    )
    probe = clean[:2].astype(np.float32)
    methods = {
        "first-stage": noise_aware_method(model, None, probe),
        "emulated": emulated_method(problem, args.draws),
        "refine": refinement_method(
            "torchreal-refine", refine, model, structure, args.refine_records, 1
        ),
    }
    notes = {}
    if importlib.util.find_spec("sbi") is None:
        notes["sbi-npe"] = "sbi not installed"
    else:
        peer, note = make_peer("sbi-npe", problem, args.sbi_epochs)
        methods["sbi-npe"] = peer_method("sbi-npe", peer, peer_training_set(problem), note, model)
    outcomes: dict[str, Outcome] = {}
    smooth_outcomes: dict[str, Outcome] = {}  # apart: the curves have other knots than the model
    for row, method in methods.items():
        print(f"[{name}] {row}")
        outcomes[row] = run_method(method, tests, args.resume / name, directory)
        smooth_outcomes[row] = run_method(method, {"smooth": other}, args.resume / name, directory)
    accuracy = {row: o.accuracy("uniform") for row, o in outcomes.items()}
    print(f"[{name}] bayes-estimate")
    stds = [0.0 if s.clean else problem.reference_rms / s.snr for s in settings]
    # linearized_bayes_accuracy's figures, kept per case for their standard errors.
    bayes = linearized_bayes_correct(
        structure.simulate, model.partition, patterns, stds, draws=args.draws, seed=0
    )
    accuracy["bayes-estimate"] = {s: float(c.mean()) for s, c in zip(SNRS, bayes, strict=True)}
    # The Bayes decision on exactly the records refine saw (first draw, first cases).
    seen = args.refine_records
    paired = linearized_bayes_correct(
        structure.simulate,
        model.partition,
        patterns[:seen],
        stds,
        records=[tests["uniform"].records[s][:1, :seen].transpose(1, 0, 2) for s in SNRS],
        responses=clean[:seen],
        seed=0,
    )
    bayes_on_refine = {s: float(paired[i].mean()) for i, s in enumerate(SNRS)}
    per_case = {  # (cases, draws) each
        row: {s: o.correct["uniform"][s].T for s in SNRS}
        for row, o in outcomes.items()
        if row != "refine"
    }
    per_case["bayes-estimate"] = dict(zip(SNRS, bayes, strict=True))
    extras = {k: np.concatenate(v) for k, v in outcomes["refine"].extras.items()}
    errors = sampling(
        per_case,
        {s: outcomes["refine"].correct["uniform"][s][0, :seen] for s in SNRS},
        {s: paired[i][:, 0] for i, s in enumerate(SNRS)},
        _band_hits(extras, patterns, seen),
    )
    space = model.partition.space
    band = refinement_summary(outcomes["refine"], space.upper - space.lower)
    assert band is not None  # refine's results carry a band
    band["converged"] = float(extras["converged"].mean()) if "converged" in extras else None
    band["records_per_knot"] = int(extras["patterns"].shape[0])
    return {
        "description": SUITE[name],
        "config": str((CONFIGS / f"{name}.yaml").relative_to(ROOT)),
        "num_classes": model.num_classes,
        "knots": [float(k) for k in model.partition.space.knots],
        "records": {
            row: int(sum(g.size for g in o.correct["uniform"].values()))
            for row, o in outcomes.items()
        },
        "accuracy": accuracy,
        "first_stage_on_refine_records": outcomes["first-stage"].accuracy(
            "uniform", args.refine_records, 1
        ),
        "bayes_on_refine_records": bayes_on_refine,
        "refine": band,
        "aims": aims(accuracy, band["knot_coverage_per_knot"], bayes_on_refine),
        "smooth": {
            "accuracy": {row: o.accuracy("smooth") for row, o in smooth_outcomes.items()},
            "records": {row: o.records("smooth") for row, o in smooth_outcomes.items()},
        },
        "sampling": errors,
        "notes": notes,
        "seconds": time.perf_counter() - start,
    }


def emulated_method(problem: Problem, draws: int) -> Method:
    """:class:`~torchreal.evaluation.emulated.EmulatedLikelihood` fit on the model's training
    simulations (the dichotomy's patterns and their clean responses), the noise std read off
    each record; a slow row, so that a rerun resumes."""
    train = problem.data.datasets["train"]
    start = time.perf_counter()
    emulated = EmulatedLikelihood.fit(
        problem.model.partition, np.asarray(train.patterns), train.clean.double().numpy()
    )
    seconds = time.perf_counter() - start

    def predict(records: NDArray, setting: Any) -> Prediction:
        log_masses = emulated.log_masses(records.astype(np.float64))
        return log_masses.argmax(axis=1), np.exp(log_masses), {}

    return Method(
        "torchreal-emulated",
        predict,
        seconds,
        "the Bayes decision with the response emulated from the training simulations",
        cases=len(problem.tests["uniform"][1]),
        draws=draws,
        fit_note="a thin-plate spline of the training responses' principal components",
    )


# -- main -------------------------------------------------------------------------------------


def _assignment(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` as ``(KEY, VALUE)``; the job parses VALUE as its command line would."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set takes KEY=VALUE, received {text!r}")
    return key, value


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller run: see the docstring")
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--plot", type=Path, help="draw percent correct against the SNR here")
    parser.add_argument(
        "--replot",
        type=Path,
        metavar="JSON",
        help="only draw --plot from an earlier run's JSON (nothing is trained or evaluated)",
    )
    parser.add_argument(
        "--structures",
        nargs="+",
        choices=list(SUITE),
        default=list(SUITE),
        metavar="NAME",
        help=f"structures to run (default all): {', '.join(SUITE)}",
    )
    parser.add_argument("--draws", type=int, help="noise draws per case (default 3, quick 2)")
    parser.add_argument(
        "--refine-records", type=int, help="cases refine sees per SNR (default 32, quick 2)"
    )
    parser.add_argument("--sbi-epochs", type=int, default=30, help="most sbi epochs")
    parser.add_argument(
        "--output-dir", type=Path, help="model directories (default outputs/structures[-quick])"
    )
    parser.add_argument(
        "--cache-dir", type=Path, default=ROOT / "outputs" / "cache", help="response cache"
    )
    parser.add_argument(
        "--resume",
        type=Path,
        help="refine's predictions, kept so that a rerun resumes (default OUTPUT_DIR/refine)",
    )
    parser.add_argument(
        "--set",
        type=_assignment,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a training job option for every structure (model.train_snrs=[.inf,300,100,30])",
    )
    args = parser.parse_args(argv)
    for name, (quick, full) in {"draws": (2, 3), "refine_records": (2, 32)}.items():
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    for name in ("draws", "refine_records", "sbi_epochs"):
        if getattr(args, name) < 1:
            flag = name.replace("_", "-")
            parser.error(f"--{flag} must be at least 1, received {getattr(args, name)}")
    if args.output_dir is None:
        args.output_dir = ROOT / "outputs" / ("structures-quick" if args.quick else "structures")
    if args.replot is not None and args.plot is None:
        parser.error("--replot draws --plot: give --plot PATH")
    args.resume = args.resume or args.output_dir / "refine"
    args.set = dict(args.set)
    return args


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    if args.replot is not None:
        result = json.loads(args.replot.read_text())
        print(f"wrote {plot_structures(result, args.plot)}")
        return result
    torch.set_num_threads(1)
    start = time.perf_counter()
    structures = {}
    with threadpool_limits(1):
        for name in args.structures:
            directory, fit_seconds = trained(name, args)
            structures[name] = evaluate(name, directory, args)
            structures[name]["train_seconds"] = fit_seconds
            print(structures_table({"structures": {name: structures[name]}}))
    result = {
        "structures": structures,
        "snrs": list(SNRS),
        "rows": list(ROWS),
        "band_level": SET_LEVEL,
        "draws": args.draws,
        "refine_records": args.refine_records,
        "refine_draws": 1,
        "pooled": pooled_sampling(structures),
        "training_options": args.set,
        "quick": args.quick,
        "seed": ROOT_SEED,
        "versions": report.versions(),
        "wall_seconds": time.perf_counter() - start,
    }
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.plot:
        print(f"wrote {plot_structures(result, args.plot)}")
    return result


def plot_structures(result: dict[str, Any], path: Path) -> Path:
    """Percent correct against the SNR, a panel per structure, a line per row.

    Refine's line is dotted: it saw the first ``refine_records`` cases only (first draw).
    """
    names = list(result["structures"])
    figure, axes = subplots(1, len(names), figsize=(3.2 * len(names), 3.6), squeeze=False)
    snrs = result["snrs"]
    for ax, name in zip(axes[0], names, strict=True):
        rows = result["structures"][name]["accuracy"]
        for n, row in enumerate(result["rows"]):
            if row not in rows:
                continue
            style = {"bayes-estimate": "--", "refine": ":"}.get(row, "-")
            values = [100 * rows[row][s] for s in snrs]
            label = f"refine ({result['refine_records']} cases)" if row == "refine" else row
            ax.plot(range(len(snrs)), values, style, marker="o", color=f"C{n}", label=label)
        ax.set_xticks(range(len(snrs)), [f"{s}" for s in snrs])
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("SNR")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("percent correct")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    figure.legend(handles, labels, fontsize=8, loc="lower center", ncol=len(labels))
    figure.tight_layout(rect=(0, 0.08, 1, 1))
    return save_figure(figure, path)


def structures_table(result: dict[str, Any]) -> str:
    """A plain-text table of each structure's rows, percent correct (the console's)."""
    lines = [f"{'structure, row':28}" + "".join(f"{'SNR ' + s:>10}" for s in SNRS)]
    for name, entry in result["structures"].items():
        for row in ROWS:
            values = entry["accuracy"].get(row)
            if values is None:
                lines.append(f"{name + ', ' + row:28}  ({entry['notes'].get(row, 'not run')})")
                continue
            cells = "".join(f"{100 * values[s]:>10.1f}" for s in SNRS)
            lines.append(f"{name + ', ' + row:28}{cells}")
        coverage = ", ".join(f"{100 * c:.0f}" for c in entry["refine"]["knot_coverage_per_knot"])
        lines.append(f"{name + ', band coverage':28}  per knot {coverage} %")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
