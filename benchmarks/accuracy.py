"""Accuracy, calibration and cost of torchreal against its peers, on the very same noisy records.

    python benchmarks/accuracy.py [--quick] [--json PATH] [--plot PATH] [--methods ...]
        [--refine-draws N] [--refine-cases N] [--rounds-cases N] [--cases N] [--draws N]
        [--model DIR] [--cache-dir DIR]

The paper's problem (the ``paper`` configuration: 16 classes, 512 training simulations) and its test
patterns (``uniform``, ``centre``: 64 each), the model ``--model`` (default ``outputs/paper``,
``torchreal train``; another job's output brings its own classes and test sets, from
its ``config.yaml``). Every noisy record is drawn once, from one root
``SeedSequence(2026)`` with an independent stream per (protocol, setting, draw)
(``benchmarks/_peers/records.py``), and every method classifies those same arrays: Table 1's
white noise (std = the training set's rms over the SNR) and Table 2's proportional noise.

Rows: ``torchreal-faithful`` (``model_faithful.pt``), ``torchreal-noise-aware`` (the model
directory's programs, probabilities as :func:`torchreal.realize` computes them),
``torchreal-refine`` (:func:`torchreal.inference.refinement`), ``torchreal-rounds``
(:func:`torchreal.inference.refine_rounds`, when importable), four peers on the 256 log-power
features trained on the same 512 simulations with 10 noisy copies each at settings drawn from
both tables (``lda-nearest-centroid``, ``knn``, ``mlp``, ``sbi-npe``), and ``bayes-estimate``
(:func:`torchreal.evaluation.linearized_bayes_accuracy`: Table 1 only, from its own draws).

The refinements simulate per record (refine about 2 s, rounds about 24 s on 2 cores): they see
the first ``--refine-draws`` draws of the first ``--refine-cases`` (``--rounds-cases``) cases,
and ``matched`` in the JSON holds every row's accuracy on exactly those records. Calibration
(ECE, 10 equal-width confidence bins) and the smallest 90 % class sets are pooled over every
record of both protocols and every setting a method saw (per protocol:
``calibration_per_protocol``). ``--quick``: 16 cases, 3 draws, four settings, refine on 8
cases, rounds on 1, sbi trained for at most 30 epochs.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import inspect
import json
import math
import sys
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._peers.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers import classical, report
from benchmarks._peers.metrics import expected_calibration_error, reliability_bins, smallest_sets
from benchmarks._peers.paper import add_model_arguments, model_data, model_or_exit, write_json
from benchmarks._peers.records import (
    PROTOCOLS,
    ROOT_SEED,
    SETTINGS,
    NoisyRecords,
    Setting,
    draw_records,
    training_copies,
)
from torchreal._io import array_digest, load_npz, save_npz
from torchreal.evaluation import linearized_bayes_accuracy
from torchreal.features import log_power_features
from torchreal.inference import realize, refine
from torchreal.inference.refinement import envelope_window
from torchreal.lightning import ResponseDataModule
from torchreal.model import TrainedModel

ROOT = Path(__file__).resolve().parents[1]
PEERS = ("lda-nearest-centroid", "knn", "mlp", "sbi-npe")
METHODS = (
    "torchreal-faithful",
    "torchreal-noise-aware",
    "torchreal-refine",
    "torchreal-rounds",
    *PEERS,
    "bayes-estimate",
)
QUICK_SETTINGS = ("inf", "15", "7.5", "10%/1e-04")
TRAINING_COPIES = 10
SET_LEVEL = 0.9
_CHUNK = 1024
_JOB_FIT = "the training job's trainer.fit, both variants (results.json fit_seconds)"

Prediction = tuple[NDArray[np.int64], NDArray[np.float64] | None, dict[str, NDArray]]


@dataclass
class Method:
    """A row: ``predict(records (N, T) float32, setting) -> (classes, probabilities, extras)``.

    ``probabilities`` is (N, C) or None; ``extras`` maps names to (N, ...) arrays. A slow row
    sees the first ``cases`` cases and ``draws`` draws only (None: all).
    """

    name: str
    predict: Callable[[NDArray[np.float32], Setting], Prediction]
    fit_seconds: float | None
    note: str = ""
    cases: int | None = None
    draws: int | None = None
    band: str = ""
    fit_note: str = ""


@dataclass
class Outcome:
    """What one method did on the records it saw, per protocol and setting."""

    correct: dict[str, dict[str, NDArray[np.bool_]]] = field(default_factory=dict)
    probabilities: dict[str, list[NDArray]] = field(default_factory=dict)
    labels: dict[str, list[NDArray]] = field(default_factory=dict)
    extras: dict[str, list[NDArray]] = field(default_factory=dict)
    seconds: float = 0.0

    def accuracy(
        self, protocol: str, cases: int | None = None, draws: int | None = None
    ) -> dict[str, float]:
        """``{setting: accuracy}`` over the first ``draws`` draws of the first ``cases`` cases."""
        return {
            key: float(grid[:draws, :cases].mean()) for key, grid in self.correct[protocol].items()
        }

    def records(self, protocol: str) -> int:
        return sum(grid.size for grid in self.correct[protocol].values())


@dataclass(frozen=True)
class Problem:
    """The model directory, its classes, training simulations and test sets."""

    directory: Path
    data: ResponseDataModule
    model: TrainedModel
    reference_rms: float
    tests: dict[str, tuple[NDArray, NDArray, NDArray]]  # protocol: (patterns, labels, clean)


def load_problem(directory: Path, cache_dir: Path, cases: int | None) -> Problem:
    """The model directory and the data module it was trained on (cached classes, test sets).

    A missing model directory, or one whose classes are not its data's, ends the run with
    ``error: ...`` and exit status 2.
    """
    model = model_or_exit(directory)
    data = model_data(model, directory, cache_dir)
    reference_rms = float(data.datasets["train"].clean.pow(2).mean().sqrt())
    tests = {}
    for protocol in PROTOCOLS:
        dataset = data.datasets[protocol]
        tests[protocol] = (
            np.asarray(dataset.patterns)[:cases],
            dataset.labels.numpy()[:cases],
            dataset.clean.double().numpy()[:cases],
        )
    return Problem(Path(directory), data, model, reference_rms, tests)


# -- torchreal --------------------------------------------------------------------------------


def faithful_method(directory: Path, fit_seconds: float | None) -> Method | str:
    """``model_faithful.pt`` of the model directory, or the reason it is left out."""
    path = directory / "model_faithful.pt"
    if not path.is_file():
        return f"{directory} holds no model_faithful.pt (not a training job's output)"
    script = torch.jit.load(str(path))

    def predict(records, setting):
        with torch.no_grad():
            return script(torch.from_numpy(records)).numpy(), None, {}

    return Method(
        "torchreal-faithful", predict, fit_seconds, "TorchScript; classes only", fit_note=_JOB_FIT
    )


ROUNDING_MARGIN = 10.0  # the batched scores may differ from one record's by this many ulp-moves


def noise_aware_method(model: TrainedModel, fit_seconds: float | None, probe: NDArray) -> Method:
    """The model directory's programs, batched; checked against :func:`realize` on ``probe``.

    A batch's float32 matmuls round differently from one record's (scores of about 400 differ
    by about 2e-4), so the check allows float32 rounding of the scores, not bit equality, and
    that rounding over the calibration's temperature in the probabilities (a softmax moves by
    at most half its logits' largest change; a small temperature magnifies the rounding).
    A model whose exemplars are knot values (``model.regression``; the manifest's
    ``embedding``) reads them through a polynomial that standardises each Fisher direction,
    which carries the projection's float32 rounding into the knot values at about 1e-4 of their
    range (5e-5 measured on the suite's station): its scores are allowed that much times the
    exemplars' reach, the unit box's diagonal. A small model's polynomial can magnify the
    rounding more (8 samples per region, ``benchmarks/structures.py --quick``): the scores'
    change when the probe moves by one float32 ulp, times :data:`ROUNDING_MARGIN`, is allowed
    where it is larger.
    """
    temperature = model.calibration.temperature
    embedding = model.manifest.get("embedding", {})
    knot_rounding = 0.0
    if embedding.get("space") == "knot_values":
        knot_rounding = 1e-4 * math.sqrt(int(embedding["dimensions"]))

    def scored(records):
        x = torch.from_numpy(records)
        with torch.no_grad():
            winners = model.program(x)
            scores = model.scores_program(x)[0].double()
        classes = torch.where(winners >= 0, winners, scores.argmax(1)).numpy()
        return classes, torch.softmax(scores / temperature, dim=1).numpy(), scores.numpy()

    classes, probabilities, scores = scored(probe)
    # The program's own sensitivity to rounding: its scores with the probe one ulp off.
    ulp = np.spacing(np.abs(probe).astype(np.float32))
    signs = np.random.default_rng(0).choice(np.array([-1.0, 1.0], np.float32), size=probe.shape)
    moved = scored(np.ascontiguousarray(probe + signs * ulp, dtype=np.float32))[2]
    sensitivity = ROUNDING_MARGIN * np.abs(moved - scores).max(axis=1)
    for n, record in enumerate(probe):
        single = realize(record, model)
        rounding = max(1e-5 * float(np.abs(single.scores).max()), knot_rounding, sensitivity[n])
        if single.class_index != classes[n] or not (
            np.allclose(single.scores, scores[n], rtol=0, atol=rounding)
            and np.allclose(
                single.probabilities, probabilities[n], rtol=0, atol=1e-3 + rounding / temperature
            )
        ):
            raise AssertionError(f"the batched noise-aware path disagrees with realize() ({n})")

    def predict(records, setting):
        return scored(records)[:2] + ({},)

    return Method(
        "torchreal-noise-aware", predict, fit_seconds, "realize's probabilities", fit_note=_JOB_FIT
    )


def refinement_method(
    name: str, fit: Callable, model: TrainedModel, structure: Any, cases: int, draws: int
) -> Method:
    """One record at a time: ``fit(record float64 (T,), model, noise=..., structure=...)``.

    Probabilities when the result has ``class_probabilities``; the band is ``band(0.9)`` or,
    for a result with a box instead, its ``lower`` and ``upper``.
    """
    accepted = inspect.signature(fit).parameters

    def predict(records, setting):
        options = {"noise": setting.noise_model, "structure": structure}
        options = {k: v for k, v in options.items() if k in accepted}
        results = [fit(record.astype(np.float64), model, **options) for record in records]
        probabilities = [getattr(r, "class_probabilities", None) for r in results]
        extras: dict[str, list] = {}
        for result in results:
            for key, value in _refinement_extras(result).items():
                extras.setdefault(key, []).append(value)
        return (
            np.array([r.class_index for r in results]),
            None if probabilities[0] is None else np.stack(probabilities),
            {key: np.array(values) for key, values in extras.items()},
        )

    if name == "torchreal-rounds":
        note, band = "its class is the first stage's (margin 0)", "the final box"
    else:
        note = "the noise-aware class, then least squares with the simulator in the loop"
        band = f"the {100 * SET_LEVEL:.0f}% posterior band"
    fit_note = "no fit of its own: the noise-aware model's, then simulations per record"
    return Method(name, predict, None, note, cases=cases, draws=draws, band=band, fit_note=fit_note)


def _refinement_extras(result: Any) -> dict[str, NDArray]:
    extras = {}
    if hasattr(result, "band"):
        lower, upper = result.band(SET_LEVEL)
    else:
        lower, upper = result.lower, result.upper
    extras["band_lower"], extras["band_upper"] = np.asarray(lower), np.asarray(upper)
    estimate = getattr(result, "values", None)
    extras["estimate"] = np.asarray(result.estimate if estimate is None else estimate)
    if hasattr(result, "converged"):
        extras["converged"] = np.asarray(bool(result.converged))
    extras["simulations"] = np.asarray(float(result.simulations))
    extras["seconds"] = np.asarray(float(result.seconds))
    return extras


def rounds_method(model: TrainedModel, structure: Any, cases: int, draws: int) -> Method | str:
    """The paper's iterative refinement, or the reason it is left out."""
    try:
        from torchreal.inference import refine_rounds
    except ImportError as error:
        return f"torchreal.inference.refine_rounds is not importable ({error})"
    return refinement_method("torchreal-rounds", refine_rounds, model, structure, cases, draws)


# -- peers ------------------------------------------------------------------------------------


def window_samples(model: TrainedModel) -> int:
    """Table 2's moving-rms window: the model's recorded feature window, in samples.

    A directory from before the manifest kept the features' options: its structure's default
    window, as :func:`~torchreal.inference.envelope_window` takes it for refine.
    """
    if "window" not in model.feature_options:
        return envelope_window(model, model.build_structure(nthread=1))
    return round(float(model.feature_options["window"]) / model.dt)


def is_station(model: TrainedModel) -> bool:
    """The model is the station's: Table 2's floors as the paper gives them (else scaled)."""
    return model.structure.kind == "station"


def features(records: NDArray, model: TrainedModel) -> NDArray[np.float64]:
    """The 256 log-power features of (N, T) records, (N, 256) float64, with ``model``'s options."""
    return log_power_features(
        np.asarray(records, dtype=np.float64), dt=model.dt, **model.feature_options
    )


def peer_training_set(problem: Problem) -> tuple[NDArray, NDArray, NDArray, float]:
    """Features, labels and patterns of the peers' noisy copies, and the seconds they took."""
    start = time.perf_counter()
    dichotomy = problem.data.dichotomy
    assert dichotomy is not None  # set up by load_problem
    records, labels, patterns = training_copies(
        dichotomy.responses,
        dichotomy.labels,
        dichotomy.samples,
        copies=TRAINING_COPIES,
        reference_rms=problem.reference_rms,
        window_samples=window_samples(problem.model),
        station=is_station(problem.model),
    )
    return features(records, problem.model), labels, patterns, time.perf_counter() - start


def make_peer(name: str, problem: Problem, sbi_epochs: int | None) -> tuple[Any, str]:
    """An unfitted peer and its note; ImportError when sbi is missing."""
    c = problem.model.num_classes
    if name == "lda-nearest-centroid":
        return classical.LdaNearestCentroid(c), "softmax of -d^2 / 2 s^2 in the LDA space"
    if name == "knn":
        return classical.NearestNeighbours(c), "k = 25 on standardised features, vote fractions"
    if name == "mlp":
        return classical.Perceptron(c), "scikit-learn MLPClassifier (128, 64), early stopping"
    from benchmarks._peers.npe import PosteriorClasses  # sbi is optional (the bench extra)

    return PosteriorClasses(problem.model.partition, max_epochs=sbi_epochs), "MAF, logit space"


def peer_method(name: str, peer: Any, train: tuple, note: str, model: TrainedModel) -> Method:
    """Fit ``peer`` on the training features (timed) and wrap it as a row."""
    x, labels, patterns, _ = train
    start = time.perf_counter()
    peer.fit(x, patterns if name == "sbi-npe" else labels)
    fit_seconds = time.perf_counter() - start
    if name == "sbi-npe":
        note = f"{note}; {peer.epochs} epochs"

    def predict(records, setting):
        p = peer.predict_proba(features(records, model))
        return p.argmax(axis=1), p, {}

    return Method(name, predict, fit_seconds, note)


# -- running ----------------------------------------------------------------------------------


def sources_digest(*roots: Path) -> str:
    """SHA-256 of every ``.py`` file under ``roots``, by its path below its root's parent and
    its bytes."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(f"{path.relative_to(root.parent).as_posix()}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def code_roots() -> tuple[Path, Path]:
    """The code behind a slow row's predictions: the imported ``torchreal`` and ``benchmarks/``."""
    import torchreal

    return Path(torchreal.__file__).resolve().parent, Path(__file__).resolve().parent


@functools.cache
def code_digest() -> str:
    """:func:`sources_digest` of :func:`code_roots`, in the resume key: predictions an older
    version made are not read back as this one's."""
    return sources_digest(*code_roots())


def _cached_predict(
    method: Method,
    protocol: str,
    setting: Setting,
    records: NDArray,
    cache: Path | None,
    model_dir: Path | None,
) -> tuple[list[Prediction], float]:
    """A slow row's predictions for one setting and the seconds they took, kept in ``cache``
    so that a rerun resumes.

    The file is named by the method, the protocol, the setting, the records' bytes, the
    model directory's manifest (a retrained model misses) and the code (:func:`code_digest`:
    a changed refine misses), and holds a SHA-256 of everything in it: a file that does not
    match, or cannot be read, is computed again.
    """

    def compute() -> tuple[list[Prediction], float]:
        start = time.perf_counter()
        parts = [
            method.predict(records[lo : lo + _CHUNK], setting)
            for lo in range(0, records.shape[0], _CHUNK)
        ]
        return parts, time.perf_counter() - start

    if cache is None or model_dir is None or method.cases is None:
        return compute()
    key = array_digest(
        {
            "name": np.array(method.name),
            "protocol": np.array(protocol),
            "setting": np.array(setting.key),
            "records": records,
            "model": np.frombuffer((model_dir / "manifest.json").read_bytes(), dtype=np.uint8),
            "code": np.array(code_digest()),
        }
    )
    path = cache / f"{method.name}-{key[:32]}.npz"
    if path.exists():
        try:
            arrays = load_npz(path)
            digest = str(arrays.pop("digest"))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            print(f"  {path.name} unreadable ({error}); computing again")
        else:
            if digest == array_digest(arrays):
                seconds = float(arrays.pop("seconds"))
                probabilities = arrays.pop("probabilities", None)
                classes = arrays.pop("classes")
                extras = {name[2:]: value for name, value in arrays.items()}
                return [(classes, probabilities, extras)], seconds
            print(f"  {path.name} does not match its checksum; computing again")
    parts, seconds = compute()
    arrays = {
        "classes": np.concatenate([part[0] for part in parts]),
        "seconds": np.array(seconds),
    }
    if parts[0][1] is not None:
        arrays["probabilities"] = np.concatenate([part[1] for part in parts])
    for name in parts[0][2]:
        arrays[f"x_{name}"] = np.concatenate([part[2][name] for part in parts])
    save_npz(path, **arrays, digest=np.array(array_digest(arrays)))
    return parts, seconds


def run_method(
    method: Method,
    tests: dict[str, NoisyRecords],
    cache: Path | None = None,
    model_dir: Path | None = None,
) -> Outcome:
    """Classify the records of every protocol and setting the method sees.

    A slow row (one with ``cases``) keeps each setting's predictions in ``cache``, keyed by
    the manifest of the model directory ``model_dir`` (none kept without one).
    """
    outcome = Outcome()
    start_all = time.perf_counter()
    for protocol, test in tests.items():
        outcome.correct[protocol], outcome.labels[protocol] = {}, []
        patterns, labels = test.patterns[: method.cases], test.labels[: method.cases]
        for setting in test.settings:
            stack = test.records[setting.key][: method.draws, : method.cases]
            draws = stack.shape[0]
            records = stack.reshape(-1, stack.shape[-1])
            truth = np.tile(labels, draws)
            parts, seconds = _cached_predict(method, protocol, setting, records, cache, model_dir)
            outcome.seconds += seconds
            classes = np.concatenate([part[0] for part in parts])
            outcome.correct[protocol][setting.key] = (classes == truth).reshape(draws, -1)
            outcome.labels[protocol].append(truth)
            if parts[0][1] is not None:
                probabilities = np.concatenate([part[1] for part in parts])
                outcome.probabilities.setdefault(protocol, []).append(probabilities)
            extras = {
                "patterns": [np.tile(patterns, (draws, 1))],
                "setting": [np.full(records.shape[0], setting.key)],
            }
            for part in parts:
                for key, value in part[2].items():
                    extras.setdefault(key, []).append(value)
            for key, values in extras.items():
                outcome.extras.setdefault(key, []).append(np.concatenate(values))
            if method.cases is not None:  # a slow row: show progress
                print(
                    f"  {method.name} {protocol} {setting.key}: {records.shape[0]} records, "
                    f"{seconds:.0f} s, {time.perf_counter() - start_all:.0f} s so far"
                )
    return outcome


def bayes_estimate(
    problem: Problem, settings: tuple[Setting, ...], draws: int, structure: Any
) -> dict[str, Any]:
    """Table 1's linearised Bayes accuracy per protocol (Table 2 has no such estimate)."""
    table1 = [s for s in settings if s.snr is not None]
    stds = [0.0 if s.clean else problem.reference_rms / s.snr for s in table1]
    start = time.perf_counter()
    rows = {}
    for protocol, (patterns, _, _) in problem.tests.items():
        estimate = linearized_bayes_accuracy(
            structure.simulate, problem.model.partition, patterns, stds, draws=draws, seed=0
        )
        rows[protocol] = {s.key: a for s, a in zip(table1, estimate, strict=True)}
    return {"accuracy": rows, "seconds": time.perf_counter() - start}


def calibration_summary(outcome: Outcome) -> dict[str, Any] | None:
    """ECE, reliability bins and the smallest 90 % sets of a method with probabilities."""
    if not outcome.probabilities:
        return None
    protocols = list(outcome.probabilities)
    p = {k: np.concatenate(outcome.probabilities[k]) for k in protocols}
    y = {k: np.concatenate(outcome.labels[k]) for k in protocols}
    pooled_p, pooled_y = np.concatenate(list(p.values())), np.concatenate(list(y.values()))
    size, hit = smallest_sets(pooled_p, pooled_y, SET_LEVEL)
    bins = reliability_bins(pooled_p, pooled_y)
    return {
        "ece": expected_calibration_error(pooled_p, pooled_y),
        "per_protocol": {k: expected_calibration_error(p[k], y[k]) for k in protocols},
        "sets": {"level": SET_LEVEL, "size": float(size.mean()), "hit_rate": float(hit.mean())},
        "reliability": {
            k: [None if math.isnan(v) else (int(v) if k == "count" else float(v)) for v in bins[k]]
            for k in bins
        },
    }


def band_hits(extras: dict[str, NDArray]) -> NDArray[np.bool_]:
    """``(N, K)``: whether each record's band held each true knot value (refine's extras)."""
    truth = extras["patterns"]
    return (extras["band_lower"] <= truth) & (truth <= extras["band_upper"])


def refinement_summary(outcome: Outcome, width: NDArray) -> dict[str, Any] | None:
    """Simulations and seconds per record, band coverage and the estimate's error.

    Coverage: the share of true knot values inside the band, over all records, per knot and
    per setting (a clean record's band is as narrow as the fit's misfit).
    """
    if "band_lower" not in outcome.extras:
        return None
    extras = {k: np.concatenate(v) for k, v in outcome.extras.items()}
    truth = extras["patterns"]
    inside = band_hits(extras)
    keys = dict.fromkeys(extras["setting"].tolist())
    return {
        "knot_coverage": float(inside.mean()),
        "knot_coverage_per_knot": inside.mean(axis=0).tolist(),
        "knot_coverage_per_setting": {
            k: float(inside[extras["setting"] == k].mean()) for k in keys
        },
        "all_knots_coverage": float(inside.all(axis=1).mean()),
        "band_width": float(np.mean((extras["band_upper"] - extras["band_lower"]) / width)),
        "estimate_error": float(np.mean(np.abs(extras["estimate"] - truth) / width)),
        "mean_simulations": float(extras["simulations"].mean()),
        "mean_seconds": float(extras["seconds"].mean()),
    }


def summarise(
    outcomes: dict[str, Outcome],
    methods: dict[str, Method],
    bayes: dict[str, Any] | None,
    run: dict[str, Any],
    width: NDArray,
) -> dict[str, Any]:
    """The JSON document: the brief's keys first, the rest under extra keys."""
    result: dict[str, Any] = {p: {} for p in PROTOCOLS}
    for key in ("calibration", "seconds", "sets", "records", "draws", "notes", "matched"):
        result[key] = {}
    for key in ("calibration_per_protocol", "reliability", "refinement"):
        result[key] = {}
    for name, outcome in outcomes.items():
        method = methods[name]
        records = {p: outcome.records(p) for p in PROTOCOLS}
        for protocol in PROTOCOLS:
            result[protocol][name] = outcome.accuracy(protocol)
        total = sum(records.values())
        result["seconds"][name] = {
            "fit": method.fit_seconds,
            "per_response": outcome.seconds / total,
        }
        if method.fit_note:
            result["seconds"][name]["fit_note"] = method.fit_note
        result["records"][name] = {**records, "total": total}
        result["draws"][name] = max(g.shape[0] for g in outcome.correct[PROTOCOLS[0]].values())
        result["notes"][name] = method.note
        calibration = calibration_summary(outcome)
        if calibration is not None:
            result["calibration"][name] = calibration["ece"]
            result["calibration_per_protocol"][name] = calibration["per_protocol"]
            result["sets"][name] = calibration["sets"]
            result["reliability"][name] = calibration["reliability"]
        refinement = refinement_summary(outcome, width)
        if refinement is not None:
            result["refinement"][name] = {"band": method.band, **refinement}
    for slow in (m for m in methods.values() if m.cases is not None):
        result["matched"][slow.name] = {
            "cases": slow.cases,
            "draws": slow.draws,
            **{
                p: {n: o.accuracy(p, slow.cases, slow.draws) for n, o in outcomes.items()}
                for p in PROTOCOLS
            },
        }
    if bayes is not None:
        for protocol in PROTOCOLS:
            result[protocol]["bayes-estimate"] = bayes["accuracy"][protocol]
        result["seconds"]["bayes-estimate"] = {
            "fit": None,
            "per_response": None,
            "total": bayes["seconds"],
        }
        result["notes"]["bayes-estimate"] = "its own draws, not these records; Table 1 only"
        result["draws"]["bayes-estimate"] = run["noise_draws"]
    result.update(run)
    return result


# -- main -------------------------------------------------------------------------------------


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few minutes: see the docstring")
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--plot", type=Path, help="accuracy figure (and *_reliability beside it)")
    parser.add_argument(
        "--methods",
        nargs="+",
        choices=METHODS,
        default=list(METHODS),
        metavar="NAME",
        help=f"rows to run (default all): {', '.join(METHODS)}",
    )
    parser.add_argument("--cases", type=int, help="cases per protocol (default 64, quick 16)")
    parser.add_argument("--draws", type=int, help="noise draws per case (default 10, quick 3)")
    parser.add_argument("--refine-draws", type=int, default=1, help="draws the refinements see")
    parser.add_argument("--refine-cases", type=int, help="cases refine sees (default all, quick 8)")
    parser.add_argument("--rounds-cases", type=int, help="cases rounds sees (default 8, quick 1)")
    parser.add_argument(
        "--resume",
        type=Path,
        default=ROOT / "outputs" / "cache" / "accuracy",
        help="where the refinements' predictions are kept, so that a rerun resumes",
    )
    parser.add_argument("--no-resume", action="store_true", help="compute everything again")
    parser.add_argument("--sbi-epochs", type=int, help="most sbi epochs (default until it stops)")
    add_model_arguments(parser)
    args = parser.parse_args(argv)
    defaults = {  # (quick, full)
        "cases": (16, 64),
        "draws": (3, 10),
        "refine_cases": (8, None),  # None: every case
        "rounds_cases": (1, 8),
        "sbi_epochs": (30, None),  # None: until sbi's early stopping
    }
    for name, (quick, full) in defaults.items():
        if getattr(args, name) is None:
            setattr(args, name, quick if args.quick else full)
    for name in ("cases", "draws", "refine_draws", "refine_cases", "rounds_cases", "sbi_epochs"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, received {value}")
    args.refine_cases = min(args.refine_cases or args.cases, args.cases)
    args.rounds_cases = min(args.rounds_cases, args.cases)
    return args


def build_methods(
    names: list[str],
    problem: Problem,
    args: argparse.Namespace,
    structure: Any,
    train: tuple | None,
) -> dict[str, Method]:
    """Every requested row that can run here; a row that cannot is printed with its reason."""
    results = problem.directory / "results.json"  # the training job's, beside the model
    job_seconds = json.loads(results.read_text()).get("fit_seconds") if results.is_file() else None
    probe = problem.tests["uniform"][2][:2].astype(np.float32)
    methods: dict[str, Method] = {}
    for name in names:
        built: Method | str
        if name == "torchreal-faithful":
            built = faithful_method(problem.directory, job_seconds)
        elif name == "torchreal-noise-aware":
            built = noise_aware_method(problem.model, job_seconds, probe)
        elif name == "torchreal-refine":
            built = refinement_method(
                name, refine, problem.model, structure, args.refine_cases, args.refine_draws
            )
        elif name == "torchreal-rounds":
            built = rounds_method(problem.model, structure, args.rounds_cases, args.refine_draws)
        else:
            try:
                peer, note = make_peer(name, problem, args.sbi_epochs)
            except ImportError as error:
                built = f"{error} (pip install -e '.[bench]')"
            else:
                built = peer_method(name, peer, train, note, problem.model)
                print(f"fit {name}: {built.fit_seconds:.1f} s ({built.note})")
        if isinstance(built, str):
            print(f"left out {name}: {built}")
        else:
            methods[name] = built
    return methods


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    torch.set_num_threads(1)  # tiny ops; MuJoCo runs its own threads
    start = time.perf_counter()
    with threadpool_limits(1):  # BLAS threads thrash on 2 shared cores
        problem = load_problem(args.model, args.cache_dir, args.cases)
        structure = problem.model.build_structure(nthread=2)
        settings = tuple(s for s in SETTINGS if not args.quick or s.key in QUICK_SETTINGS)
        tests = {
            protocol: draw_records(
                protocol,
                *problem.tests[protocol],
                settings,
                draws=args.draws,
                reference_rms=problem.reference_rms,
                window_samples=window_samples(problem.model),
                station=is_station(problem.model),
            )
            for protocol in PROTOCOLS
        }
        names = [m for m in args.methods if m != "bayes-estimate"]
        train = peer_training_set(problem) if set(names) & set(PEERS) else None
        if train is not None:
            print(f"peers' training set: {train[0].shape[0]} noisy copies, {train[3]:.1f} s")
        methods = build_methods(names, problem, args, structure, train)
        outcomes = {}
        for name, method in methods.items():
            cache = None if args.no_resume else args.resume
            outcomes[name] = run_method(method, tests, cache, problem.directory)
            print(f"ran {name}: {sum(outcomes[name].records(p) for p in PROTOCOLS)} records")
        bayes = None
        if "bayes-estimate" in args.methods:
            bayes = bayes_estimate(problem, settings, args.draws, structure)
    space = problem.model.partition.space
    run = {
        "num_classes": problem.model.num_classes,
        "num_test": args.cases,
        "settings": [s.key for s in settings],
        "noise_draws": args.draws,
        "refine_draws": args.refine_draws,
        "quick": args.quick,
        "seed": ROOT_SEED,
        "reference_rms": problem.reference_rms,
        "training_copies": TRAINING_COPIES,
        "peer_training_set_seconds": None if train is None else train[3],
        "versions": report.versions(),
        "wall_seconds": time.perf_counter() - start,
    }
    result = summarise(outcomes, methods, bayes, run, space.upper - space.lower)
    print(report.format_tables(result))
    if args.json:
        write_json(args.json, result)
    if args.plot:
        for path in report.plot(result, args.plot):
            print(f"wrote {path}")
    return result


if __name__ == "__main__":
    main()
