r"""Measured response records: read a CSV or NPY file, check its sampling, resample it to ``dt``.

A record is one vibration response, the values alone (one column; sampled every ``dt`` unless
``source_dt`` says otherwise) or times and values (two columns, seconds and the response's
unit). Times must be finite, strictly increasing and uniformly spaced; a record sampled at
another rate is resampled to ``dt`` with an anti-aliasing polyphase filter
(:func:`resample_response`). The first sample is taken as the start of the recording (time 0 of
the simulated experiment), whatever its time stamp.

A record's length is checked before it costs anything. :func:`load_response` knows the length it
wants, ``num_samples`` every ``dt``, so it stops reading a CSV file at the first row past what
that duration allows (for time stamps, at the interval of the first rows) and refuses an NPY
array from its header; it counts the samples resampling would make before resampling.

Every read has a bounded cost, set by the model's record length N (samples every ``dt``) and
checked before the step it bounds allocates anything:

- rows: at most ``1000 (N + 1)``, the most that resample to N (resampling shrinks at most
  1000-fold), fewer at the rate the record states or its first 16 time stamps show;
- file size: a CSV file of at most 128 bytes a row and 64 KiB beside (header, comments), from
  its size before it is opened and from the characters read while it is read;
- rate: the ratio of the record's interval to ``dt`` is a fraction p/q with p, q <= 1000, so
  the resampling filter holds at most 40 001 taps (a ratio such as 1499.9995, whose nearest
  fraction with q <= 1000 has p near 1.5 million, once asked for 60 million taps and 3.2 GB);
  a ratio beyond that is refused naming the file and both intervals;
- length: a resampled record spans the filter's reach, at least ``40 max(1, q/p) + 1`` samples
  (41 when upsampling), or is refused giving both lengths.

The worst case for the paper's model (N = 5000 at 0.01 s) is a record 1000-fold finer, 5 000 000
rows at 1e-5 s. Measured on 2 shared cores with ``/usr/bin/time -v python -c "from
torchreal.inference import load_response; load_response('worst.csv', num_samples=5000)"``,
``worst.csv`` a header and rows ``f"{1e-5 * i:.5f},{v:.9e}"`` (126 MB): 29 s, peak RSS 511 MB;
the same as an ``(N, 2)`` float64 ``.npy`` (80 MB): 2.3 s, 472 MB; importing the package alone
(torch) takes 315 MB of that.
"""

from __future__ import annotations

import math
import os
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import partial
from pathlib import Path
from typing import Any, Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.inference._record_lines import (
    COMMA_HINT,
    LineError,
    check_text,
    is_integer_pair,
    read_fields,
)

__all__ = ["load_response", "read_record", "resample_response", "sampling_interval"]

# A step longer than this many median steps is a gap (missing samples) in the record.
_GAP_FACTOR = 1.5
# Steps may deviate from the median step by this fraction (rounding of printed time stamps).
_JITTER = 0.01
# The sampling-rate ratio is approximated by a fraction p / q with p and q at most this, and must
# match it to this relative tolerance. Resampling therefore shrinks a record at most this many
# times, which caps the rows of any record that can come out at a given length, and its filter
# holds at most 40 * _MAX_TERMS + 1 taps (320 KiB), whatever the record's rate.
_MAX_TERMS = 1000
_RATIO_RTOL = 1e-6
# The resampling filter reaches this many samples of the coarser of the two rates each way: a
# resampled record must span twice that, or every sample it gives is an end transient.
_FILTER_REACH = 20
# The largest response magnitude accepted. The features square the response and sum the squares
# over their window (two periods of the dominant mode: 136 samples on the station, 305 on the
# appendage) in float32, the exported model's dtype, whose largest value is 3.4e38: at 1e18 a
# square is 1e36 and 340 of them still fit (float64, to 1.8e308, has room for far more). A
# larger value is a unit or scale mistake, not a measurement.
_MAX_MAGNITUDE = 1e18
# The interval of a time-stamped record is first estimated from this many rows (the median
# step), before the rest is read.
_HEAD_ROWS = 16
# Reading goes this fraction, and this many rows, past the rows the expected duration allows:
# enough for the estimated interval (its steps may vary by 1 % each way, 2 % between two
# estimates) and for a near miss to be read whole and reported with its exact length.
_READ_SLACK = 0.05
_READ_EXTRA_ROWS = 2
# A record's line is a time and a value; a line longer than this is not one.
_MAX_LINE_CHARS = 10_000
# A CSV record of at most R rows takes at most this many bytes a row (two numbers at full
# precision with signs and exponents take 52) and this many for its header and comments: a
# larger file is refused from its size, and reading stops once it has read that much.
_MAX_ROW_BYTES = 128
_MAX_HEAD_BYTES = 2**16
_SUFFIXES = (".csv", ".npy")


class _RowNames(Sequence[str]):
    """Where each row of a record is: ``line n`` of a CSV file, ``row i`` of an NPY array."""

    def __init__(self, size: int, lines: NDArray[np.int64] | None = None, hint: str = "") -> None:
        self._size = size
        self._lines = lines
        self.hint = hint  # said after an error about the rows as a whole: what they may be

    def __len__(self) -> int:
        return self._size

    @overload
    def __getitem__(self, index: int) -> str: ...

    @overload
    def __getitem__(self, index: slice) -> Sequence[str]: ...

    def __getitem__(self, index: int | slice) -> str | Sequence[str]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._size))]
        i = range(self._size)[index]
        return f"row {i}" if self._lines is None else f"line {self._lines[i]}"


@dataclass(frozen=True)
class _Limit:
    """The most rows a record may hold, and how to say so when it holds more."""

    rows: int
    expected: str  # the message's start: what the caller expected
    unit: str = "rows"  # what a row is, in the message: "rows", "samples at 0.01 s"
    interval: float | None = None  # seconds per row, to state the duration received
    note: str = ""  # said after the count received

    @property
    def bytes(self) -> int:
        """The most bytes (or characters) a CSV file of at most ``rows`` rows takes."""
        return self.rows * _MAX_ROW_BYTES + _MAX_HEAD_BYTES

    def size_error(self, path: Path, received: int, *, exact: bool, where: str) -> ValueError:
        """The error for a CSV file of ``received`` bytes (``exact``, or at least), over bytes."""
        least = "" if exact else "at least "
        return ValueError(
            f"{path}: {self.expected}, received a file of {least}{received} bytes, more than a "
            f"CSV file of {self.rows} rows takes ({_MAX_ROW_BYTES} bytes a row, "
            f"{_MAX_HEAD_BYTES} for a header and comments); {where}"
        )

    def error(self, path: Path, received: int, *, exact: bool, where: str) -> ValueError:
        """The error for ``received`` rows (``exact``, or at least that many) found at ``where``."""
        least = "" if exact else "at least "
        duration = "" if self.interval is None else f" ({least}{received * self.interval:g} s)"
        return ValueError(
            f"{path}: {self.expected}, received {least}{received} {self.unit}{duration}"
            f"{self.note}; {where}"
        )


class _Expected(NamedTuple):
    """The record :func:`load_response` wants: ``num_samples`` every ``dt`` seconds."""

    num_samples: int
    dt: float
    interval: float  # of a one-column record, s

    def _text(self) -> str:
        n, dt = self.num_samples, self.dt
        return f"expected a record of {n} samples at {dt:g} s ({n * dt:g} s)"

    def cap(self) -> _Limit:
        """More rows than this resample to ``num_samples + 1`` at no interval at all."""
        return _Limit(
            _MAX_TERMS * (self.num_samples + 1),
            self._text(),
            note=(
                f", more than any record that resamples to {self.num_samples} samples holds "
                f"(resampling shrinks a record at most {_MAX_TERMS}-fold)"
            ),
        )

    def limit(self, path: Path, head: NDArray[np.float64], where: _RowNames) -> _Limit:
        """The rows a record may hold, judged from its first rows ``head`` ``(K, 1 or 2)``."""
        cap = self.cap()
        if head.shape[1] == 1:
            interval, how, note = self.interval, f"{self.interval:.6g} s", ""
        else:
            _check_values(path, head, where)  # refused whatever follows: say so now
            with np.errstate(over="ignore"):  # stamps near float64's ends: refused below
                steps = np.diff(head[:, 0])
            interval = float(np.median(steps)) if steps.size else math.nan
            if not (math.isfinite(interval) and interval > 0):
                # Stamps refused whatever follows: say why now, as a full read would.
                _stamped_interval(path, head[:, 0], where)
                return cap
            how = f"about {interval:.6g} s"
            note = f", at the median step of its first {head.shape[0]} time stamps"
        # ceil(N * interval / dt) <= num_samples + 1 samples come out of N rows.
        allowed = min((self.num_samples + 1) * self.dt / interval, cap.rows)
        rows = math.ceil(allowed * (1 + _READ_SLACK)) + _READ_EXTRA_ROWS
        if rows >= cap.rows:
            return cap
        return _Limit(rows, self._text(), f"samples at {how}", interval, note)


# The rows a record may hold, judged from its first rows ``(K, 1 or 2)`` and where they are.
_SoftLimit = Callable[[NDArray[np.float64], _RowNames], _Limit]


def _check_values(path: Path, table: NDArray[np.float64], where: Sequence[str]) -> None:
    """Refuse a non-finite entry, or a value (last column) beyond ``_MAX_MAGNITUDE``."""
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{path}: {where[i]} holds a non-finite value {table[i].tolist()} "
            f"({bad.size} such rows in all)"
        )
    huge = np.flatnonzero(np.abs(table[:, -1]) > _MAX_MAGNITUDE)
    if huge.size:
        i = int(huge[0])
        raise ValueError(
            f"{path}: {where[i]} holds the value {table[i, -1]:.6g}, beyond the largest "
            f"magnitude accepted, {_MAX_MAGNITUDE:g}, whose squares the features can sum in "
            f"float32 ({huge.size} such rows in all); check the record's unit and scale"
        )


def _parse_csv(
    path: Path,
    hard: _Limit | None,
    soft: _SoftLimit | None,
    widths: tuple[int, ...] = (1, 2),
) -> tuple[NDArray[np.float64], _RowNames]:
    """Rows ``(N, 1 or 2)`` of a CSV file and where each is (its line, 1-based).

    The file must be UTF-8 text (see :mod:`torchreal.inference._record_lines`). Blank lines and
    lines starting with ``#`` are skipped; the first remaining line may be a header (it is
    skipped when it does not parse as numbers and holds a character no number does). Fields are
    separated by commas, or by whitespace when a line holds no comma. Reading stops at the
    first row past ``hard``, or past ``soft(first rows)`` once ``_HEAD_ROWS`` rows are read, and
    once it has read more characters than that many rows take. A row holds one of ``widths``
    fields (1 or 2: a value, or a time and a value).
    """
    values = array("d")  # 8 bytes a value, where a list of lists takes about 100
    lines = array("q")
    columns = 0
    first = True
    integer_pairs = True  # every row so far two whole numbers 'a,b': decimal commas, maybe
    limit = hard
    consumed = 0  # characters read, header, comments and blank lines included
    with path.open(encoding="utf-8-sig", errors="surrogateescape") as file:
        read = iter(partial(file.readline, _MAX_LINE_CHARS + 1), "")
        for number, raw in enumerate(read, start=1):
            consumed += len(raw)
            if limit is not None and consumed > limit.bytes:
                stop = f"reading stopped at line {number}"
                raise limit.size_error(path, consumed, exact=False, where=stop)
            try:
                check_text(number, raw)
                if len(raw.rstrip("\n")) > _MAX_LINE_CHARS:
                    raise LineError(
                        f"line {number} is longer than {_MAX_LINE_CHARS} characters; "
                        f"expected 'value' or 'time,value'"
                    )
                text = raw.strip()
                if not text or text.startswith("#"):
                    continue
                row = read_fields(number, text, first=first)
                if row is None:  # the header
                    first = False
                    continue
                if len(row) not in widths:
                    raise LineError(
                        f"line {number} has {len(row)} columns; expected {_widths_text(widths)}, "
                        f"received {text!r}"
                    )
                if lines and len(row) != columns:
                    raise LineError(
                        f"line {number} has {len(row)} columns, the lines before it {columns}"
                    )
            except LineError as error:
                raise ValueError(f"{path}: {error}") from None
            integer_pairs = integer_pairs and len(row) == 2 and is_integer_pair(text.split(","))
            first = False
            columns = len(row)
            values.extend(row)
            lines.append(number)
            if soft is not None and len(lines) == _HEAD_ROWS:
                head = np.array(values, dtype=np.float64).reshape(-1, columns)
                rows = _RowNames(len(lines), np.array(lines, dtype=np.int64))
                try:
                    limit = soft(head, rows)
                except ValueError as error:
                    raise ValueError(f"{error}{COMMA_HINT * integer_pairs}") from None
            if limit is not None and len(lines) > limit.rows:
                raise limit.error(
                    path, len(lines), exact=False, where=f"reading stopped at line {number}"
                )
    if not lines:
        raise ValueError(f"{path}: no numeric rows")
    # Views of the arrays' buffers, not copies: a record of 5 million rows takes 120 MB less.
    table = np.frombuffer(values, dtype=np.float64).reshape(-1, columns)
    hint = COMMA_HINT if integer_pairs else ""
    return table, _RowNames(table.shape[0], np.frombuffer(lines, dtype=np.int64), hint)


def _widths_text(widths: tuple[int, ...]) -> str:
    """What rows of ``widths`` fields hold, in words."""
    if widths == (1, 2):
        return "1 (value) or 2 (time, value)"
    return " or ".join(str(w) for w in widths) + " (values, or a time and values)"


def _npy_shape(path: Path, widths: tuple[int, ...] = (1, 2)) -> tuple[int, int]:
    """The rows and columns of a numeric ``.npy`` array, from its header alone."""
    with path.open("rb") as file:
        try:
            version = np.lib.format.read_magic(file)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(file)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(file)
            else:  # 3.0 is for structured arrays with unicode field names
                raise ValueError(f"format version {version[0]}.{version[1]}")
        except Exception as error:  # noqa: BLE001 - the header parser raises ast's and tokenize's
            raise ValueError(f"{path}: not a plain numeric .npy array ({error})") from None
    if dtype.kind not in "iuf":
        raise ValueError(
            f"{path}: not a plain numeric .npy array: expected a real numeric dtype, "
            f"received dtype {dtype}"
        )
    if len(shape) == 1:
        shape = (*shape, 1)
    if len(shape) != 2 or shape[1] not in widths or shape[0] == 0:
        shape_text = f"({shape[0]},)" if len(shape) == 2 and shape[1] == 1 else str(shape)
        expected = (
            "(N,) values or (N, 2) time and value"
            if widths == (1, 2)
            else " or ".join(f"(N, {w})" for w in widths) + " (values, or a time and values)"
        )
        raise ValueError(f"{path}: expected shape {expected}, received shape {shape_text}")
    return shape[0], shape[1]


def _load_npy(
    path: Path, hard: _Limit | None, soft: _SoftLimit | None, widths: tuple[int, ...] = (1, 2)
) -> NDArray[np.float64]:
    """The rows ``(N, 1 or 2)`` of an NPY array, loaded without pickle.

    An array longer than ``hard`` is refused from its header, one longer than ``soft(first
    rows)`` from its header and its first rows, memory-mapped: neither is read.
    """
    rows, columns = _npy_shape(path, widths)
    where = f"from the .npy header, shape ({rows}, {columns}), before reading the data"
    if hard is not None and rows > hard.rows:
        raise hard.error(path, rows, exact=True, where=where)
    if soft is not None and rows > _HEAD_ROWS:
        head = _np_load(path, mmap_mode="r")[:_HEAD_ROWS]
        limit = soft(np.array(head, dtype=np.float64).reshape(-1, columns), _RowNames(len(head)))
        if rows > limit.rows:
            raise limit.error(path, rows, exact=True, where=where)
    return np.asarray(_np_load(path), dtype=np.float64).reshape(rows, columns)


def _np_load(path: Path, mmap_mode: Literal["r"] | None = None) -> NDArray[Any]:
    try:
        return np.load(path, mmap_mode=mmap_mode, allow_pickle=False)
    except ValueError as error:  # a truncated file, say
        raise ValueError(f"{path}: not a plain numeric .npy array ({error})") from None


def _read_table(
    path: str | os.PathLike[str],
    *,
    hard: _Limit | None = None,
    expected: _Expected | None = None,
    widths: tuple[int, ...] = (1, 2),
) -> tuple[NDArray[np.float64], _RowNames]:
    """The record's rows ``(N, W)``, W one of ``widths``, checked, and where each row is.

    Reading stops past ``hard.rows`` rows, or past the rows the ``expected`` record allows.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise ValueError(
            f"response file must end in {' or '.join(_SUFFIXES)}, received {str(path)!r}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"no response file at {str(path)!r}")

    soft = None if expected is None else partial(expected.limit, path)
    if suffix == ".csv":
        size = path.stat().st_size
        if hard is not None and size > hard.bytes:
            raise hard.size_error(path, size, exact=True, where="from its size, before reading it")
        table, where = _parse_csv(path, hard, soft, widths)
    else:
        table = _load_npy(path, hard, soft, widths)
        where = _RowNames(table.shape[0])
    _check_values(path, table, where)
    return table, where


def read_record(
    path: str | os.PathLike[str],
    *,
    max_rows: int | None = None,
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64]]:
    """Read a record's time stamps and values, checking every value is finite and not huge.

    Args:
        path: a ``.csv`` file (one column of values, or two columns time and value; an optional
            header line; ``#`` comments) or a ``.npy`` file (``(N,)`` values or ``(N, 2)`` time
            and value; loaded without pickle).
        max_rows: refuse a record of more rows, before reading it whole: a CSV file is read up
            to the first row over, an NPY file is refused from its header. ``None``: no limit.

    Returns:
        ``(times, values)``: ``times`` ``(N,)`` in seconds, or ``None`` for a one-column record,
        and ``values`` ``(N,)`` float64.

    Raises:
        FileNotFoundError: if there is no file at ``path``.
        ValueError: on an unknown extension, a malformed file, more than ``max_rows`` rows, a
            non-finite value, or a value beyond 1e18 in magnitude (whose squares overflow
            float32); the message names the line of a CSV file, the row index of an NPY array.
    """
    hard = None
    if max_rows is not None:
        if int(max_rows) != max_rows or max_rows < 1:
            raise ValueError(f"max_rows must be a positive integer or None, received {max_rows!r}")
        hard = _Limit(int(max_rows), f"expected at most max_rows={int(max_rows)} rows")
    table, _ = _read_table(path, hard=hard)
    if table.shape[1] == 1:
        return None, table[:, 0]
    return table[:, 0], table[:, 1]


def sampling_interval(times: ArrayLike, *, where: Sequence[str] | None = None) -> float:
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
    with np.errstate(over="ignore"):  # stamps near the ends of float64's range: refused below
        step = np.diff(t)
        span = float(t[-1] - t[0])
    overflow = np.flatnonzero(~np.isfinite(step))
    if overflow.size or not math.isfinite(span):
        i = int(overflow[0]) + 1 if overflow.size else t.size - 1
        name = f"row {i}" if where is None else where[i]
        raise ValueError(
            f"times overflow float64: at {name}, time {t[i]:.9g} s follows {t[i - 1]:.9g} s "
            f"(the first {t[0]:.9g} s)"
        )
    median = float(np.median(step))
    checks = (
        (step <= 0, "times must be strictly increasing"),
        (step > _GAP_FACTOR * median, f"gap in the record (a step over {_GAP_FACTOR}x the median)"),
        (np.abs(step - median) > _JITTER * median, "times are not uniformly spaced"),
    )
    for failed, message in checks:
        if failed.any():
            i = int(np.flatnonzero(failed)[0]) + 1
            name = f"row {i}" if where is None else where[i]
            raise ValueError(
                f"{message}: at {name}, time {t[i]:.9g} s follows {t[i - 1]:.9g} s "
                f"(step {step[i - 1]:.6g} s; median step {median:.6g} s)"
            )
    return span / (t.size - 1)


def _stamped_interval(path: Path, times: NDArray[np.float64], where: Sequence[str]) -> float:
    try:
        return sampling_interval(times, where=where)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _check_interval(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number of seconds, received {value!r}")


def _rate_fraction(source_dt: float, dt: float) -> Fraction:
    """``source_dt / dt`` as the fraction ``p / q`` (p, q <= 1000) resampling uses; 1 when equal.

    The bound keeps the resampling filter at most ``40 * 1000 + 1`` taps: the nearest fraction
    of a ratio such as 1499.9995 has terms of a million and a filter of 60 million taps.
    """
    _check_interval("source_dt", source_dt)
    _check_interval("dt", dt)
    ratio = source_dt / dt
    if abs(ratio - 1.0) <= _RATIO_RTOL:
        return Fraction(1)
    rates = f"cannot resample from {source_dt!r} s ({1 / source_dt:.6g} Hz) to {dt!r} s"
    if not 1 / _MAX_TERMS / (1 + _RATIO_RTOL) <= ratio <= _MAX_TERMS * (1 + _RATIO_RTOL):
        raise ValueError(f"{rates}: the ratio {ratio:.6g} is beyond {_MAX_TERMS}-fold")
    # A numerator p = ratio * q of at most 1000 caps the denominator at 1000 / ratio too.
    most = min(_MAX_TERMS, math.floor(_MAX_TERMS * (1 + _RATIO_RTOL) / ratio))
    fraction = Fraction(ratio).limit_denominator(max(most, 1))
    if fraction.numerator > _MAX_TERMS or abs(float(fraction) / ratio - 1.0) > _RATIO_RTOL:
        raise ValueError(
            f"{rates}: the ratio {ratio!r} is not a fraction p/q with p and q at most "
            f"{_MAX_TERMS} (to a relative {_RATIO_RTOL:g})"
        )
    return fraction


def _fewest_samples(fraction: Fraction) -> int:
    """The fewest samples a record resampled by ``fraction`` must hold: beyond the filter's reach.

    The filter reaches ``_FILTER_REACH`` samples of the coarser rate, ``max(1, q / p)`` source
    samples each, either way; a record spanning less than twice that is transient end to end.
    """
    p, q = fraction.numerator, fraction.denominator
    return -(-2 * _FILTER_REACH * max(p, q) // p) + 1


def resample_response(values: ArrayLike, source_dt: float, dt: float) -> NDArray[np.float64]:
    r"""Resample a uniformly sampled response from interval ``source_dt`` to ``dt``.

    The rate ratio :math:`\Delta t_{src} / \Delta t = p / q` is approximated by a fraction with
    :math:`p, q \le 1000` (it must match to a relative 1e-6). The record is upsampled by p,
    low-pass filtered and downsampled by q in one polyphase pass
    (``scipy.signal.resample_poly``). The filter is a linear-phase Kaiser-window FIR
    (:math:`\beta = 8`, :math:`40 \max(p, q) + 1` taps) with its cutoff at 0.9 of the lower of the
    two Nyquist frequencies: content below it passes to about 1e-4 (a 1.47 Hz mode at 0.005 s ->
    0.01 s: 2e-5 of its amplitude), content above the new Nyquist frequency, which would alias,
    is suppressed to about 1e-5. The filter reaches 20 samples of the coarser rate either way, so
    a record must span at least 40 of them (:math:`40 \max(1, q / p) + 1` samples). The record's
    ends are padded by linear extrapolation; the first and last ~20 output samples carry filter
    transients of up to about 1 % of the amplitude.

    Args:
        values: ``(N,)`` samples every ``source_dt`` seconds.
        source_dt: the record's sampling interval, s.
        dt: the wanted interval, s.

    Returns:
        ``(ceil(N p / q),)`` float64 samples every ``dt`` seconds, the first at the record's first
        sample time; ``values`` itself (as float64) when the intervals agree to 1e-6.

    Raises:
        ValueError: on non-positive intervals, a ratio no fraction with p, q <= 1000 matches,
            or a record too short for the filter.

    Example:
        >>> t = 0.005 * np.arange(400)
        >>> resample_response(np.sin(2 * np.pi * t), 0.005, 0.01).shape
        (200,)
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be (N,), received shape {x.shape}")
    fraction = _rate_fraction(source_dt, dt)
    if fraction == 1:
        return x
    fewest = _fewest_samples(fraction)
    if x.size < fewest:
        raise ValueError(
            f"values must hold at least {fewest} samples to resample from {source_dt!r} s to "
            f"{dt!r} s (the filter reaches {_FILTER_REACH} samples of the coarser rate either "
            f"way), received {x.size}"
        )
    from scipy.signal import firwin, resample_poly

    up, down = fraction.numerator, fraction.denominator
    widest = max(up, down)
    taps = firwin(2 * _FILTER_REACH * widest + 1, 0.9 / widest, window=("kaiser", 8.0))
    return np.asarray(resample_poly(x, up, down, window=taps, padtype="line"), dtype=np.float64)


def load_response(
    path: str | os.PathLike[str],
    *,
    dt: float = 0.01,
    num_samples: int = 5000,
    source_dt: float | None = None,
) -> NDArray[np.float64]:
    """Read a measured response and return it as the classifier's input, sampled every ``dt``.

    Reads the file as :func:`read_record` does, but stops at the first row past what
    ``num_samples * dt`` allows (at the interval ``source_dt``, or that of the first 16 time
    stamps, with 5 % to spare), and never past ``1000 * (num_samples + 1)`` rows, the most that
    resample to ``num_samples``; an NPY array is refused from its header. With time stamps,
    checks them and takes their interval (:func:`sampling_interval`). Then counts the samples
    resampling to ``dt`` would make, and only when they come out right resamples
    (:func:`resample_response`). Resampling may yield one sample more than ``num_samples`` from a
    record that covers exactly ``num_samples * dt`` (the last output sample lands at the
    record's end); that sample is dropped.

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
            :func:`sampling_interval`), a file larger than the rows it may hold take, a rate
            no fraction p/q with p, q <= 1000 matches (naming both intervals), a resampled
            record shorter than the filter's reach, or a record of the wrong duration: the
            message gives the expected and the received number of samples and duration (and,
            for a file too long to read whole, the line where reading stopped).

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
    num_samples = int(num_samples)
    _check_interval("dt", dt)
    if source_dt is not None:
        _check_interval("source_dt", source_dt)
    expected = _Expected(num_samples, dt, dt if source_dt is None else float(source_dt))
    table, where = _read_table(path, hard=expected.cap(), expected=expected)
    try:
        return _to_model_rate(Path(path), table, where, expected, source_dt)
    except ValueError as error:  # a CSV of whole-number pairs: say it may hold decimal commas
        raise ValueError(f"{error}{where.hint}") from None


def _to_model_rate(
    path: Path,
    table: NDArray[np.float64],
    where: _RowNames,
    expected: _Expected,
    source_dt: float | None,
) -> NDArray[np.float64]:
    """The record's values resampled to ``expected``, after every check of its rate and length."""
    num_samples, dt = expected.num_samples, expected.dt
    values = table[:, -1]
    if table.shape[1] == 1:
        interval = expected.interval
    else:
        interval = _stamped_interval(path, table[:, 0], where)
        if source_dt is not None and abs(source_dt / interval - 1.0) > _JITTER:
            raise ValueError(
                f"{path}: source_dt={source_dt!r} s disagrees with the record's time stamps, "
                f"which are {interval:.6g} s apart"
            )
    try:
        fraction = _rate_fraction(interval, dt)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    # The length resample_poly gives, ceil(N p / q), counted before anything is allocated.
    size = -(-values.size * fraction.numerator // fraction.denominator)
    if size != num_samples and not (fraction != 1 and size == num_samples + 1):
        raise ValueError(
            f"{path}: expected a record of {num_samples} samples at {dt:g} s "
            f"({num_samples * dt:g} s), received {values.size} samples at {interval:.6g} s "
            f"({values.size * interval:g} s), which would make {size} samples at {dt:g} s"
        )
    fewest = _fewest_samples(fraction)
    if fraction != 1 and values.size < fewest:
        raise ValueError(
            f"{path}: received {values.size} sample{'s' * (values.size != 1)} at "
            f"{interval:.6g} s, fewer than the "
            f"{fewest} that resampling to the model's {num_samples} samples at {dt:g} s needs: "
            f"the filter reaches {_FILTER_REACH} samples of the coarser rate either way, so "
            f"every sample of a shorter record would be an end transient"
        )
    return resample_response(values, interval, dt)[:num_samples]
