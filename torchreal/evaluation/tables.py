"""Performance evaluation as in the paper's section II.D: accuracy under the noise of Tables 1-2.

Beside it, :func:`~torchreal.evaluation.linearized_bayes_accuracy`: an estimate of the best any
classifier could do on the raw responses under the same noise, so a shortfall can be told apart
from the data's own ambiguity.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from torchreal.data.noise import (
    GaussianNoise,
    NoiseTransform,
    ProportionalNoise,
    seeded_generator,
)
from torchreal.evaluation.bayes import linearized_bayes_accuracy

__all__ = [
    "FIXED_SNRS",
    "PAPER_STDS",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PROPORTIONAL_FLOORS",
    "PROPORTIONAL_LEVELS",
    "STATION_REFERENCE_RMS",
    "TEST_SETS",
    "accuracy",
    "bayes_estimate",
    "evaluate",
    "format_tables",
    "linearized_bayes_accuracy",
    "noise_tables",
    "paper_tables",
    "print_tables",
    "proportional_floors",
]

Classify = Callable[[Tensor], Tensor]
Seed = int | np.random.SeedSequence
"""An integer or a :class:`numpy.random.SeedSequence`: the root of a table's noise streams."""

FIXED_SNRS: tuple[float, ...] = (math.inf, 30.0, 15.0, 10.0, 7.5)
PROPORTIONAL_LEVELS: tuple[float, ...] = (0.05, 0.10, 0.15, 0.20)
PROPORTIONAL_FLOORS: tuple[float, ...] = (5e-5, 1e-4)
"""Table 2's minimum noise levels (MNL), rad/s^2: the station's, in its response unit.

Another structure's floors are these at the same ratio to its own training rms
(:func:`proportional_floors`)."""
STATION_REFERENCE_RMS = 1.0746e-3
"""The station's training rms in the ``paper`` configuration, rad/s^2 (``reference_rms`` of
``results/paper.json``): the scale :data:`PROPORTIONAL_FLOORS` are relative to."""
PAPER_TABLE1 = {math.inf: 100.0, 30.0: 100.0, 15.0: 92.19, 10.0: 79.69, 7.5: 62.75}
"""Table 1: percent correct against the overall SNR (64 test cases)."""
PAPER_STDS: dict[float, float] = {5e-5: 30.0, 1e-4: 15.0, 1.5e-4: 10.0, 2e-4: 7.5}
"""Table 1's standard deviations, in rad/s^2, and the SNR the paper gives beside each."""
PAPER_TABLE2 = {
    5e-5: {0.05: 100.0, 0.10: 95.31, 0.15: 89.06, 0.20: 85.94},
    1e-4: {0.05: 90.62, 0.10: 90.62, 0.15: 87.50, 0.20: 79.69},
}
"""Table 2: percent correct against the noise level, for each minimum noise level (floor)."""
TEST_SETS = ("uniform", "centre", "smooth", "training")
"""The training job's test sets, in the order its tables show them."""


def proportional_floors(
    reference_rms: float, *, station: bool, floors: Sequence[float] = PROPORTIONAL_FLOORS
) -> tuple[float, ...]:
    r"""Table 2's minimum noise levels for a structure whose training rms is ``reference_rms``.

    The paper's floors are absolute, in the station's response unit (rad/s^2), so the station
    keeps them as given. Another structure's response has its own unit and scale: each floor
    keeps its ratio to the station's training rms (:data:`STATION_REFERENCE_RMS`),

    .. math::

        f' = f \, \frac{\text{rms}}{\text{rms}_{station}},

    so the noise floor sits as far below that structure's signal as the paper's below the
    station's.

    Args:
        reference_rms: the structure's training rms (Table 1's SNR scale), in its unit.
        station: the structure is the station: ``floors`` as given.
        floors: the station's floors, rad/s^2; default :data:`PROPORTIONAL_FLOORS`.

    Returns:
        The floors, in the structure's response unit.

    Raises:
        ValueError: ``reference_rms`` not positive and finite (for another structure).

    Example:
        >>> proportional_floors(1.0746e-3, station=True)
        (5e-05, 0.0001)
        >>> tuple(round(f, 6) for f in proportional_floors(0.75, station=False))
        (0.034897, 0.069793)
    """
    if station:
        return tuple(float(f) for f in floors)
    if not (math.isfinite(reference_rms) and reference_rms > 0):
        raise ValueError(f"reference_rms must be positive and finite, received {reference_rms!r}")
    return tuple(float(f) * reference_rms / STATION_REFERENCE_RMS for f in floors)


def accuracy(
    classify: Classify,
    responses: Tensor,
    labels: Tensor,
    noise: NoiseTransform | None = None,
    *,
    repeats: int = 10,
    seed: Seed = 0,
) -> float:
    """Fraction of ``responses`` (N, T) classified as ``labels`` (N,), over noise draws.

    Each repeat draws its noise from a stream of its own, spawned from ``seed``; without noise
    one pass.
    """
    passes = repeats if noise is not None else 1
    correct = 0
    for draw in _sequence(seed).spawn(passes):
        x = responses if noise is None else noise(responses, seeded_generator(draw))
        correct += int((classify(x) == labels).sum())
    return correct / (passes * labels.numel())


def _sequence(seed: Seed) -> np.random.SeedSequence:
    """A fresh copy of ``seed``'s sequence, so that spawning leaves the caller's untouched.

    One sequence handed to several tables then gives each of them the same streams.
    """
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(
            seed.entropy, spawn_key=seed.spawn_key, pool_size=seed.pool_size
        )
    return np.random.SeedSequence(seed)


def noise_tables(
    classify: Classify,
    responses: Tensor,
    labels: Tensor,
    *,
    reference_rms: float,
    snrs: Sequence[float] = FIXED_SNRS,
    levels: Sequence[float] = PROPORTIONAL_LEVELS,
    floors: Sequence[float] = PROPORTIONAL_FLOORS,
    stds: Sequence[float] = tuple(PAPER_STDS),
    repeats: int = 10,
    seed: Seed = 0,
    window_samples: int | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Tables 1 and 2 for one test set.

    Table 1's noise has a fixed standard deviation, ``reference_rms / snr`` (the paper's overall
    SNR: ``reference_rms`` is the rms of the training set's clean responses). Table 2's follows
    each signal's envelope (:class:`ProportionalNoise`) down to the floor: ``floors`` default
    to the station's; for another structure pass :func:`proportional_floors`. ``stds`` gives Table
    1 once more at absolute standard deviations (default the paper's column, which is how the
    paper set its noise; its SNRs assume its own signal's rms). Every setting draws from a
    stream of its own spawned from ``seed``, in the order of the tables. ``window_samples``
    is the proportional noise's moving-rms window, the classifier's feature window in samples
    (``LogPowerDecay.window_samples``), needed with ``levels``.

    Raises:
        ValueError: ``levels`` without ``window_samples``.

    Returns:
        ``{"fixed_noise": [{"snr": "inf" or x, "std": s, "accuracy": a}, ...],
        "proportional_noise": [{"level": l, "floor": f, "accuracy": a}, ...],
        "absolute_noise": [{"std": s, "snr": rms / s, "accuracy": a}, ...]}``.
    """
    if levels and floors and window_samples is None:
        raise ValueError(
            f"noise_tables: the proportional levels {list(levels)} need window_samples, the "
            "features' window in samples (LogPowerDecay.window_samples)"
        )
    count = len(snrs) + len(levels) * len(floors) + len(stds)
    streams = iter(_sequence(seed).spawn(count))
    fixed = []
    for snr in snrs:
        std = 0.0 if math.isinf(snr) else reference_rms / snr
        noise = None if std == 0.0 else GaussianNoise(std=std)
        fixed.append(
            {
                "snr": "inf" if math.isinf(snr) else snr,
                "std": std,
                "accuracy": accuracy(
                    classify, responses, labels, noise, repeats=repeats, seed=next(streams)
                ),
            }
        )
    proportional = [
        {
            "level": level,
            "floor": floor,
            "accuracy": accuracy(
                classify,
                responses,
                labels,
                ProportionalNoise(level, floor, window_samples),
                repeats=repeats,
                seed=next(streams),
            ),
        }
        for floor in floors
        for level in levels
    ]
    absolute = [
        {
            "std": std,
            "snr": reference_rms / std,
            "accuracy": accuracy(
                classify,
                responses,
                labels,
                GaussianNoise(std=std),
                repeats=repeats,
                seed=next(streams),
            ),
        }
        for std in stds
    ]
    return {"fixed_noise": fixed, "proportional_noise": proportional, "absolute_noise": absolute}


def format_tables(results: dict[str, Any], title: str, *, paper: bool = True) -> str:
    """The two tables of one test set as text, beside the paper's numbers when ``paper``.

    The paper's columns are the station's: ``paper=False`` for another structure.
    """
    table1: dict[float, float] = PAPER_TABLE1 if paper else {}
    table2: dict[float, dict[float, float]] = PAPER_TABLE2 if paper else {}
    column = f" {'paper':>8}" if paper else ""
    lines = [title, f"  Table 1, fixed standard deviation   {'ours':>8}{column}"]
    for row in results["fixed_noise"]:
        snr = math.inf if row["snr"] == "inf" else float(row["snr"])
        paper_value = table1.get(snr)
        lines.append(
            f"    SNR {row['snr']!s:>5} (std {row['std']:.2e})     {100 * row['accuracy']:8.2f} "
            f"{'' if paper_value is None else f'{paper_value:8.2f}'}"
        )
    if results.get("absolute_noise"):
        heading = "Table 1 at the paper's std  " if paper else "Table 1 at absolute std     "
        lines.append(f"  {heading}        {'ours':>8}{column}")
        for row in results["absolute_noise"]:
            paper_value = table1.get(PAPER_STDS.get(row["std"], math.nan))
            lines.append(
                f"    std {row['std']:.2e} (SNR {row['snr']:5.1f})   {100 * row['accuracy']:8.2f} "
                f"{'' if paper_value is None else f'{paper_value:8.2f}'}"
            )
    lines.append(f"  Table 2, proportional noise         {'ours':>8}{column}")
    for row in results["proportional_noise"]:
        paper_value = table2.get(row["floor"], {}).get(row["level"])
        lines.append(
            f"    {100 * row['level']:4.0f}% of signal, MNL {row['floor']:.0e}  "
            f"{100 * row['accuracy']:8.2f} "
            f"{'' if paper_value is None else f'{paper_value:8.2f}'}"
        )
    return "\n".join(lines)


def evaluate(
    classifiers: Mapping[str, Classify],
    test_sets: Mapping[str, tuple[Tensor, Tensor]],
    *,
    reference_rms: float,
    repeats: int = 10,
    seed: Seed = 1,
    window_samples: int | None = None,
    stds: Sequence[float] = tuple(PAPER_STDS),
    floors: Sequence[float] = PROPORTIONAL_FLOORS,
) -> dict[str, dict[str, dict[str, list[dict[str, Any]]]]]:
    """Tables 1 and 2 (:func:`noise_tables`) of every classifier on every test set.

    Args:
        classifiers: ``{variant: classify}``, each mapping responses (N, T) to classes (N,).
        test_sets: ``{name: (clean responses (N, T), labels (N,))}``.
        reference_rms: the training set's overall rms (Table 1's SNR scale).
        repeats: noise draws per case.
        seed: root of the noise draws: each test set, setting and draw has a stream of its
            own spawned from it, and every classifier sees the same draws.
        window_samples: the proportional noise's window, the features' in samples (needed).
        stds: Table 1's absolute standard deviations; default the paper's (the station's
            response unit, rad/s^2), none for another structure.
        floors: Table 2's minimum noise levels; default the paper's (the station's),
            :func:`proportional_floors` for another structure.

    Returns:
        ``{variant: {test set: {"fixed_noise": [...], "proportional_noise": [...]}}}``.
    """
    streams = dict(zip(test_sets, _sequence(seed).spawn(len(test_sets)), strict=True))
    with torch.no_grad():
        return {
            variant: {
                name: noise_tables(
                    classify,
                    x,
                    y,
                    reference_rms=reference_rms,
                    repeats=repeats,
                    seed=streams[name],  # the same streams for every variant
                    window_samples=window_samples,
                    stds=stds,
                    floors=floors,
                )
                for name, (x, y) in test_sets.items()
            }
            for variant, classify in classifiers.items()
        }


def bayes_estimate(results: Mapping[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """The Bayes estimate's rows of a ``results.json`` (``bayes_limit`` before torchreal 0.3)."""
    rows = results.get("bayes_estimate", results.get("bayes_limit"))
    if rows is None:
        raise KeyError("results hold no 'bayes_estimate'")
    return dict(rows)


def paper_tables() -> dict[str, list[dict[str, Any]]]:
    """The paper's Tables 1 and 2 as the rows ``results.json`` keeps, accuracies as fractions."""
    return {
        "table1": [
            {"snr": "inf" if math.isinf(k) else k, "accuracy": v / 100}
            for k, v in PAPER_TABLE1.items()
        ],
        "table2": [
            {"level": level, "floor": floor, "accuracy": value / 100}
            for floor, row in PAPER_TABLE2.items()
            for level, value in row.items()
        ],
    }


def print_tables(results: dict[str, Any]) -> str:
    """The tables of every test set and variant, with the Bayes estimate.

    The paper's numbers stand beside them for the station only: ``results["structure"]`` is
    ``"station"`` (results written before torchreal 0.3 name none: they are the station's).
    """
    paper = results.get("structure", "station") == "station"
    blocks = [
        f"{results['num_classes']} classes, {results['num_test']} cases per test set, "
        f"noise drawn {results['repeats']} times"
    ]
    variants = [results["variant"]] + [
        v for v in ("noise_aware", "faithful") if v != results["variant"] and v in results
    ]
    for variant in variants:
        for name in TEST_SETS:
            if name in results[variant]:
                title = f"{variant}, {name} test set"
                blocks.append(format_tables(results[variant][name], title, paper=paper))
    for name, rows in bayes_estimate(results).items():
        line = ", ".join(f"SNR {r['snr']}: {100 * r['accuracy']:.1f}" for r in rows)
        blocks.append(f"Bayes estimate (linearised response), {name}: {line}")
    return "\n\n".join(blocks)
