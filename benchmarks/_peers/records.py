"""The noisy records every method classifies, and the peers' noisy training copies.

Every record comes from one root ``numpy.random.SeedSequence(2026)``: child ``p`` of the root
is protocol ``p`` (0 uniform, 1 centre; child 2 is the peers' training copies; 3 the smooth
curves, a test set of another form than the model's, :data:`OTHER_FORMS`), its child ``s``
the setting of index ``s`` in :data:`SETTINGS`, and that one's child ``d`` the ``d``-th draw.
No two (protocol, setting, draw) share a stream, and a draw does not depend on how many cases,
settings or draws a run takes: a quick run's records are the first ones of the full run's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from torchreal.data import ProportionalNoise
from torchreal.evaluation import proportional_floors

__all__ = [
    "PROTOCOLS",
    "OTHER_FORMS",
    "ROOT_SEED",
    "SETTINGS",
    "MORE_SNRS",
    "Setting",
    "NoisyRecords",
    "noisy",
    "stream",
    "draw_records",
    "training_copies",
]

ROOT_SEED = 2026
PROTOCOLS = ("uniform", "centre")
_TRAINING_CHILD = len(PROTOCOLS)
OTHER_FORMS = ("smooth",)
"""Test sets of curves of another form than the model's (the job's ``smooth`` set): their
streams follow the training copies', so that adding one leaves every other draw as it was."""
_CHILDREN = {
    **{protocol: p for p, protocol in enumerate(PROTOCOLS)},
    **{form: _TRAINING_CHILD + 1 + f for f, form in enumerate(OTHER_FORMS)},
}  # each test set's child of the root


@dataclass(frozen=True)
class Setting:
    """One column of Tables 1-2.

    Attributes:
        key: the JSON key: ``"inf"``, ``"30"``, ... (Table 1) or ``"5%/5e-05"`` (Table 2, named
            by the station's floor).
        snr: Table 1's SNR (white noise of std ``reference_rms / snr``), or None.
        level: Table 2's noise level, a fraction of the local rms, or None.
        floor: Table 2's minimum noise level (MNL) on the station, rad/s^2, or None; another
            structure draws it at the same ratio to its own rms
            (:func:`torchreal.evaluation.proportional_floors`).
    """

    key: str
    snr: float | None = None
    level: float | None = None
    floor: float | None = None

    @property
    def noise_model(self) -> str:
        """``"white"`` (Table 1) or ``"proportional"`` (Table 2), as :func:`refine` names it."""
        return "white" if self.snr is not None else "proportional"

    @property
    def clean(self) -> bool:
        """No noise: one draw says everything."""
        return self.snr is not None and math.isinf(self.snr)


def _table1(snr: float) -> Setting:
    return Setting("inf" if math.isinf(snr) else f"{snr:g}", snr=snr)


def _table2(level: float, floor: float) -> Setting:
    return Setting(f"{round(100 * level)}%/{floor:.0e}", level=level, floor=floor)


SETTINGS: tuple[Setting, ...] = tuple(
    _table1(s) for s in (math.inf, 30.0, 15.0, 10.0, 7.5)
) + tuple(_table2(level, floor) for floor in (5e-5, 1e-4) for level in (0.05, 0.10, 0.15, 0.20))
"""Table 1's SNRs, then Table 2's levels for each floor; the index of a setting is its stream."""

MORE_SNRS: tuple[Setting, ...] = tuple(_table1(s) for s in (100.0, 300.0))
"""Cleaner records than the paper's tables (``benchmarks/structures.py``): their streams come
after :data:`SETTINGS`', so that every setting of the tables keeps its stream."""

_STREAMS = SETTINGS + MORE_SNRS


def noisy(
    clean: NDArray[np.float64],
    setting: Setting,
    reference_rms: float,
    rng: np.random.Generator,
    *,
    window_samples: int,
    station: bool = True,
) -> NDArray[np.float64]:
    """``clean`` (N, T) plus one draw of the setting's noise, (N, T) float64.

    Table 1: white noise of std ``reference_rms / snr``. Table 2: std
    ``max(level * local rms, floor)`` (:class:`torchreal.data.ProportionalNoise`'s envelope),
    the local rms over ``window_samples``, the model's feature window in samples; the floor
    is the setting's on the station (``station``), else as far below ``reference_rms``.
    """
    if setting.clean:
        return clean.copy()
    if setting.snr is not None:
        std: NDArray[np.float64] | float = reference_rms / setting.snr
    else:
        assert setting.level is not None and setting.floor is not None
        (floor,) = proportional_floors(reference_rms, station=station, floors=(setting.floor,))
        proportional = ProportionalNoise(setting.level, floor, window_samples)
        envelope = proportional.std(torch.from_numpy(clean))
        std = envelope.numpy()
    return clean + std * rng.standard_normal(clean.shape)


def stream(*key: int) -> np.random.Generator:
    """The generator of ``key``: ``(protocol, setting, draw)`` indices, or ``(2,)`` for training.

    ``SeedSequence(ROOT_SEED, spawn_key=key)`` is the root's ``spawn`` child by child, so
    distinct keys give independent streams.
    """
    return np.random.default_rng(np.random.SeedSequence(ROOT_SEED, spawn_key=key))


@dataclass(frozen=True)
class NoisyRecords:
    """The records of one protocol.

    Attributes:
        patterns: (n, K) the test patterns, N m at the knots.
        labels: (n,) their classes.
        records: ``{setting key: (draws, n, T) float32}``, one draw for a clean setting.
        settings: the settings, in table order.
    """

    patterns: NDArray[np.float64]
    labels: NDArray[np.int64]
    records: dict[str, NDArray[np.float32]]
    settings: tuple[Setting, ...]


def draw_records(
    protocol: str,
    patterns: NDArray[np.float64],
    labels: NDArray[np.int64],
    clean: NDArray[np.float64],
    settings: tuple[Setting, ...],
    *,
    draws: int,
    reference_rms: float,
    window_samples: int,
    station: bool = True,
) -> NoisyRecords:
    """Draw every noisy record of one protocol once, each from its own stream.

    Args:
        protocol: one of :data:`PROTOCOLS` or :data:`OTHER_FORMS` (its index picks the root's
            child).
        patterns: (n, K) test patterns.
        labels: (n,) their classes.
        clean: (n, T) their clean responses.
        settings: the settings to draw, taken from :data:`SETTINGS` and :data:`MORE_SNRS`.
        draws: noise draws per case and noisy setting.
        reference_rms: Table 1's scale, the rms of the clean training responses.
        window_samples: Table 2's moving-rms window, the model's feature window in samples.
        station: the records are the station's: Table 2's floors as the settings give them
            (another structure's are scaled to its ``reference_rms``).
    """
    if protocol not in _CHILDREN:
        known = tuple(_CHILDREN)
        raise ValueError(f"protocol must be one of {known}, received {protocol!r}")
    unknown = [s.key for s in settings if s not in _STREAMS]
    if unknown:
        raise ValueError(f"settings must be taken from SETTINGS or MORE_SNRS, received {unknown}")
    p = _CHILDREN[protocol]
    clean = np.asarray(clean, dtype=np.float64)
    records = {}
    for setting in settings:
        s = _STREAMS.index(setting)
        count = 1 if setting.clean else draws
        records[setting.key] = np.stack(
            [
                noisy(
                    clean,
                    setting,
                    reference_rms,
                    stream(p, s, d),
                    window_samples=window_samples,
                    station=station,
                )
                for d in range(count)
            ]
        ).astype(np.float32)
    return NoisyRecords(np.asarray(patterns), np.asarray(labels), records, tuple(settings))


def training_copies(
    responses: NDArray[np.float64],
    labels: NDArray[np.int64],
    patterns: NDArray[np.float64],
    *,
    copies: int,
    reference_rms: float,
    window_samples: int,
    settings: tuple[Setting, ...] = SETTINGS,
    station: bool = True,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float64]]:
    """``copies`` noisy copies of each training response, each at a setting drawn uniformly.

    ``window_samples``: Table 2's moving-rms window, the model's feature window in samples;
    ``station``: Table 2's floors as given (else scaled to ``reference_rms``, as in
    :func:`draw_records`).

    Returns:
        ``(records (N * copies, T) float32, labels (N * copies,), patterns (N * copies, K))``,
        copy-major (the first N rows are every response's first copy).
    """
    rng = stream(_TRAINING_CHILD)
    responses = np.asarray(responses, dtype=np.float64)
    records = np.empty((copies,) + responses.shape, dtype=np.float32)
    for c in range(copies):
        choice = rng.integers(len(settings), size=responses.shape[0])
        for k, setting in enumerate(settings):
            rows = np.flatnonzero(choice == k)
            if rows.size:
                records[c, rows] = noisy(
                    responses[rows],
                    setting,
                    reference_rms,
                    rng,
                    window_samples=window_samples,
                    station=station,
                )
    count = copies * responses.shape[0]
    return (
        records.reshape(count, -1),
        np.tile(np.asarray(labels), copies),
        np.tile(np.asarray(patterns), (copies, 1)),
    )
