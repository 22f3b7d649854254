r"""Measured response records: read a CSV or NPY file, check its sampling, resample it to ``dt``.

A record is one vibration response, the values alone (one column; sampled every ``dt`` unless
``source_dt`` says otherwise) or times and values (two columns, seconds and the response's
unit). Times must be finite, strictly increasing and uniformly spaced; a record sampled at
another rate is resampled to ``dt`` with an anti-aliasing polyphase filter
(:func:`resample_response`). The first sample is taken as the start of the recording (time 0 of
the simulated experiment), whatever its time stamp.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["load_response", "read_record", "resample_response", "sampling_interval"]

# A step longer than this many median steps is a gap (missing samples) in the record.
_GAP_FACTOR = 1.5
# Steps may deviate from the median step by this fraction (rounding of printed time stamps).
_JITTER = 0.01
# The sampling-rate ratio is approximated by a fraction with a denominator at most this, and
# must match it to this relative tolerance.
_MAX_DENOMINATOR = 1000
_RATIO_RTOL = 1e-6
_SUFFIXES = (".csv", ".npy")


def _parse_csv(path: Path) -> tuple[NDArray[np.float64], list[int]]:
    """Rows ``(N, 1 or 2)`` of a CSV file and the line number (1-based) of each row.

    Blank lines and lines starting with ``#`` are skipped; the first remaining line may be a
    header (it is skipped when it does not parse as numbers). Fields are separated by commas,
    or by whitespace when a line holds no comma.
    """
    rows: list[list[float]] = []
    lines: list[int] = []
    first = True
    with path.open(encoding="utf-8-sig") as file:
        for number, raw in enumerate(file, start=1):
            text = raw.strip()
            if not text or text.startswith("#"):
                continue
            fields = [f.strip() for f in text.split(",")] if "," in text else text.split()
            try:
                values = [float(f) for f in fields]
            except ValueError:
                if first:  # a header
                    first = False
                    continue
                raise ValueError(
                    f"{path}: line {number} is not numeric (expected 'value' or 'time,value'), "
                    f"received {text!r}"
                ) from None
            if len(values) not in (1, 2):
                raise ValueError(
                    f"{path}: line {number} has {len(values)} columns; expected 1 (value) or "
                    f"2 (time, value), received {text!r}"
                )
            if rows and len(values) != len(rows[0]):
                raise ValueError(
                    f"{path}: line {number} has {len(values)} columns, the lines before it "
                    f"{len(rows[0])}"
                )
            rows.append(values)
            lines.append(number)
            first = False
    if not rows:
        raise ValueError(f"{path}: no numeric rows")
    return np.asarray(rows, dtype=np.float64), lines


def _load_npy(path: Path) -> NDArray[np.float64]:
    try:
        array = np.load(path, allow_pickle=False)
    except ValueError as error:  # an object array needs pickle, refused
        raise ValueError(f"{path}: not a plain numeric .npy array ({error})") from None
    if not isinstance(array, np.ndarray) or array.dtype.kind not in "iuf":
        raise ValueError(
            f"{path}: expected a real numeric array, received dtype "
            f"{getattr(array, 'dtype', type(array))}"
        )
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[1] not in (1, 2) or array.shape[0] == 0:
        raise ValueError(
            f"{path}: expected shape (N,) values or (N, 2) time and value, "
            f"received shape {array.shape}"
        )
    return array.astype(np.float64)


def _read_table(path: str | os.PathLike[str]) -> tuple[NDArray[np.float64], list[str]]:
    """The record's rows ``(N, 1 or 2)``, all finite, and where each row is in the file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise ValueError(
            f"response file must end in {' or '.join(_SUFFIXES)}, received {str(path)!r}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"no response file at {str(path)!r}")
    if suffix == ".csv":
        table, lines = _parse_csv(path)
        where = [f"line {n}" for n in lines]
    else:
        table = _load_npy(path)
        where = [f"row {i}" for i in range(table.shape[0])]
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{path}: {where[i]} holds a non-finite value {table[i].tolist()} "
            f"({bad.size} such rows in all)"
        )
    return table, where


def read_record(
    path: str | os.PathLike[str],
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64]]:
    """Read a record's time stamps and values, checking every value is finite.

    Args:
        path: a ``.csv`` file (one column of values, or two columns time and value; an optional
            header line; ``#`` comments) or a ``.npy`` file (``(N,)`` values or ``(N, 2)`` time
            and value; loaded without pickle).

    Returns:
        ``(times, values)``: ``times`` ``(N,)`` in seconds, or ``None`` for a one-column record,
        and ``values`` ``(N,)`` float64.

    Raises:
        FileNotFoundError: if there is no file at ``path``.
        ValueError: on an unknown extension, a malformed file, or a non-finite value (the
            message names the line of a CSV file, the row index of an NPY array).
    """
    table, _ = _read_table(path)
    if table.shape[1] == 1:
        return None, table[:, 0]
    return table[:, 0], table[:, 1]


def sampling_interval(times: ArrayLike, *, where: list[str] | None = None) -> float:
    """The uniform sampling interval (s) of time stamps ``(N,)``, checked.

    The interval is the mean step ``(t[-1] - t[0]) / (N - 1)``. Every step must be positive,
    none longer than 1.5 median steps (a gap: missing samples), and every step within 1 % of
    the median (rounded time stamps pass; irregular sampling does not).

    Raises:
        ValueError: naming the first offending row (``where[i]`` for the step ending at row i).
    """
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"times must be (N,) with N >= 2, received shape {t.shape}")
    names = where or [f"row {i}" for i in range(t.size)]
    step = np.diff(t)
    median = float(np.median(step))
    checks = (
        (step <= 0, "times must be strictly increasing"),
        (step > _GAP_FACTOR * median, f"gap in the record (a step over {_GAP_FACTOR}x the median)"),
        (np.abs(step - median) > _JITTER * median, "times are not uniformly spaced"),
    )
    for failed, message in checks:
        if failed.any():
            i = int(np.flatnonzero(failed)[0]) + 1
            raise ValueError(
                f"{message}: at {names[i]}, time {t[i]:.9g} s follows {t[i - 1]:.9g} s "
                f"(step {step[i - 1]:.6g} s; median step {median:.6g} s)"
            )
    return float((t[-1] - t[0]) / (t.size - 1))


def resample_response(values: ArrayLike, source_dt: float, dt: float) -> NDArray[np.float64]:
    r"""Resample a uniformly sampled response from interval ``source_dt`` to ``dt``.

    The rate ratio :math:`\Delta t_{src} / \Delta t = p / q` is approximated by a fraction with
    :math:`q \le 1000` (it must match to a relative 1e-6). The record is upsampled by p,
    low-pass filtered and downsampled by q in one polyphase pass
    (``scipy.signal.resample_poly``). The filter is a linear-phase Kaiser-window FIR
    (:math:`\beta = 8`, :math:`40 \max(p, q) + 1` taps) with its cutoff at 0.9 of the lower of the
    two Nyquist frequencies: content below it passes to about 1e-4 (a 1.47 Hz mode at 0.005 s ->
    0.01 s: 2e-5 of its amplitude), content above the new Nyquist frequency, which would alias,
    is suppressed to about 1e-5. The record's ends are padded by linear extrapolation; the first
    and last ~20 output samples carry filter transients of up to about 1 % of the amplitude.

    Args:
        values: ``(N,)`` samples every ``source_dt`` seconds.
        source_dt: the record's sampling interval, s.
        dt: the wanted interval, s.

    Returns:
        ``(ceil(N p / q),)`` float64 samples every ``dt`` seconds, the first at the record's first
        sample time; ``values`` itself (as float64) when the intervals agree to 1e-6.

    Raises:
        ValueError: on non-positive intervals or a ratio no fraction with q <= 1000 matches.

    Example:
        >>> t = 0.005 * np.arange(400)
        >>> resample_response(np.sin(2 * np.pi * t), 0.005, 0.01).shape
        (200,)
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be (N,), received shape {x.shape}")
    for name, value in (("source_dt", source_dt), ("dt", dt)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds, received {value!r}")
    ratio = source_dt / dt
    if abs(ratio - 1.0) <= _RATIO_RTOL:
        return x
    fraction = Fraction(ratio).limit_denominator(_MAX_DENOMINATOR)
    if abs(float(fraction) / ratio - 1.0) > _RATIO_RTOL:
        raise ValueError(
            f"cannot resample from {source_dt!r} s to {dt!r} s: the ratio {ratio!r} is not a "
            f"fraction with a denominator of at most {_MAX_DENOMINATOR}"
        )
    from scipy.signal import firwin, resample_poly

    up, down = fraction.numerator, fraction.denominator
    widest = max(up, down)
    taps = firwin(40 * widest + 1, 0.9 / widest, window=("kaiser", 8.0))
    return np.asarray(resample_poly(x, up, down, window=taps, padtype="line"), dtype=np.float64)


def load_response(
    path: str | os.PathLike[str],
    *,
    dt: float = 0.01,
    num_samples: int = 5000,
    source_dt: float | None = None,
) -> NDArray[np.float64]:
    """Read a measured response and return it as the classifier's input, sampled every ``dt``.

    Reads the file with :func:`read_record`; with time stamps, checks them and takes their
    interval (:func:`sampling_interval`); resamples another interval to ``dt``
    (:func:`resample_response`); then checks the length. Resampling may yield one sample more
    than ``num_samples`` from a record that covers exactly ``num_samples * dt`` (the last output
    sample lands at the record's end); that sample is dropped.

    Args:
        path: a ``.csv`` or ``.npy`` record (see :func:`read_record`).
        dt: the classifier's sampling interval, s.
        num_samples: the classifier's record length, samples.
        source_dt: the sampling interval of a one-column record, s; default ``dt``. Ignored
            (must agree, if given) when the record has time stamps.

    Returns:
        ``(num_samples,)`` float64 response, in the file's unit (rad/s^2 for the station).

    Raises:
        FileNotFoundError: if there is no file at ``path``.
        ValueError: on a bad file (see :func:`read_record`), bad time stamps (see
            :func:`sampling_interval`), or a record of the wrong duration: the message gives the
            expected and the received number of samples and duration.

    Example:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "response.csv"
        >>> t = 0.005 * np.arange(1000)
        >>> np.savetxt(path, np.c_[t, np.sin(2 * np.pi * t)], delimiter=",", header="t,a")
        >>> load_response(path, num_samples=500).shape
        (500,)
    """
    if int(num_samples) != num_samples or num_samples < 1:
        raise ValueError(f"num_samples must be a positive integer, received {num_samples!r}")
    table, where = _read_table(path)
    values = table[:, -1]
    if table.shape[1] == 1:
        interval = dt if source_dt is None else float(source_dt)
    else:
        try:
            interval = sampling_interval(table[:, 0], where=where)
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
        if source_dt is not None and abs(source_dt / interval - 1.0) > _JITTER:
            raise ValueError(
                f"source_dt={source_dt!r} s disagrees with the record's time stamps, which are "
                f"{interval:.6g} s apart"
            )
    resampled = resample_response(values, interval, dt)
    if resampled is not values and resampled.size == num_samples + 1:
        resampled = resampled[:num_samples]
    if resampled.size != num_samples:
        raise ValueError(
            f"{path}: expected a record of {num_samples} samples at {dt:g} s "
            f"({num_samples * dt:g} s), received {values.size} samples at {interval:.6g} s "
            f"({values.size * interval:g} s), which make {resampled.size} samples at {dt:g} s"
        )
    return resampled
