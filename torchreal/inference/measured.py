r"""Records as measured: the release, the model's window, an offset and a drift, several sensors.

A measured ring-down is rarely the model's record: it starts before the release (pre-trigger
samples) or is cut at a given time, runs longer than the model's duration, sits on a sensor
offset that drifts, and may hold one column per sensor. :func:`prepare_record` turns it into the
model's input, ``num_samples`` samples every ``dt`` from the release, and says what it did
(:class:`MeasuredRecord`):

1. **Sensors.** The model's response is the mean of its ``S`` sensors
   (:mod:`torchreal.sim._response`); a record of ``S`` value columns, one per sensor in the
   model's order, is averaged to it. One column is taken as that mean already.
2. **The window.** ``stop`` (s, in the record's time base: its time stamps, or ``k`` intervals
   for sample k of a record without them) drops the samples after it. ``start`` is the release:
   the nearest sample to it is the model's time 0. Without ``start``, a record longer than the
   model is searched for its release (``release="auto"``, :func:`find_release`), or starts at
   its first sample (``release="first"``); a record of exactly the model's duration is taken
   whole, as :func:`~torchreal.inference.load_response` takes it. The model's duration from
   the release is kept, the rest is trimmed; a record holding less than that from the release
   is refused with both lengths.
3. **Offset and drift** (``detrend``, default ``"none"``): ``"offset"`` removes a constant,
   ``"linear"`` the least-squares line :math:`a + b t`. They are fitted over the rest before
   the release, when the record holds at least 16 samples there: the sensor's offset and drift
   with no ring-down in them, extrapolated over the window. A record without that is fitted
   over the window itself, where the ring-down biases the fit: its mean over :math:`[0, T]` is,
   for an acceleration released from rest, :math:`v(T) / T`, small; its least-squares slope
   is not (the early cycles are the large ones): measured 31 % of a drift of 5 % of the peak
   per second on the station's 6 s record, under 20 % on the appendage's. Off by default: a
   fit moves a clean record, and the classifier was trained on records without offset.
4. **Rate.** The window is resampled to ``dt`` as :func:`~torchreal.inference.resample_response`
   does (with up to the filter's reach of samples past the window, where the record has them,
   so the window's end carries no end transient).

Release, window and detrend act on the record's own samples, before resampling.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.inference.records import (
    _FILTER_REACH,
    _JITTER,
    _MAX_MAGNITUDE,
    _check_interval,
    _Expected,
    _fewest_samples,
    _rate_fraction,
    _read_table,
    resample_response,
    sampling_interval,
)

__all__ = ["MeasuredRecord", "find_release", "load_record", "prepare_record"]

Release = Literal["auto", "first"]
Detrend = Literal["none", "offset", "linear"]
_RELEASES = ("auto", "first")
# The fewest samples before a release taken as the record's rest (find_release, detrend).
_PRETRIGGER = 16
_DETRENDS = ("none", "offset", "linear")


@dataclass(frozen=True)
class MeasuredRecord:
    """A record made the model's input, and what was done to it.

    Attributes:
        values: ``(num_samples,)`` float64, every ``dt`` from the release, in the record's unit.
        dt: the model's sampling interval, s.
        source: the file read, or ``"response"`` for an array.
        received_samples: the record's samples, at ``received_interval``.
        received_interval: its sampling interval, s.
        columns: the value columns averaged (the model's sensors), 1 for one column.
        start: the release, s in the record's time base (the first sample kept).
        release: how the release was chosen: ``"given"`` (``start``), ``"found"``
            (:func:`find_release`) or ``"first sample"``.
        trimmed_before: seconds of record dropped before the release.
        trimmed_after: seconds dropped after the model's window (``stop`` included).
        offset_removed: the offset removed at the release (the record's unit), None if none.
        drift_removed: the drift removed, record unit per second, None if none.
        detrended_over: where offset and drift were fitted, ``"before the release"`` or
            ``"the window"``; None if not removed.
    """

    values: NDArray[np.float64]
    dt: float
    source: str
    received_samples: int
    received_interval: float
    columns: int
    start: float
    release: str
    trimmed_before: float
    trimmed_after: float
    offset_removed: float | None = None
    drift_removed: float | None = None
    detrended_over: str | None = None

    @property
    def trimmed(self) -> bool:
        """Whether any of the record was dropped."""
        return self.trimmed_before > 0 or self.trimmed_after > 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (without the values): the ``record`` of ``realize --json``."""
        return {
            "source": self.source,
            "received_samples": self.received_samples,
            "received_interval": self.received_interval,
            "columns": self.columns,
            "start": self.start,
            "release": self.release,
            "trimmed": self.trimmed,
            "trimmed_before": self.trimmed_before,
            "trimmed_after": self.trimmed_after,
            "offset_removed": self.offset_removed,
            "drift_removed": self.drift_removed,
            "detrended_over": self.detrended_over,
        }

    def describe(self) -> str:
        """One line for the text output: the window kept, the trimming, the offset and drift."""
        n = self.values.size
        text = (
            f"record: {self.received_samples} samples at {self.received_interval:.6g} s"
            + (f" ({self.columns} sensor columns averaged)" if self.columns > 1 else "")
            + f"; release at {self.start:g} s ({self.release}); kept {n} samples at "
            f"{self.dt:g} s ({n * self.dt:g} s)"
        )
        if self.trimmed:
            text += f", trimmed {self.trimmed_before:g} s before and {self.trimmed_after:g} s after"
        if self.offset_removed is not None:
            text += f"; offset removed {self.offset_removed:.6g}"
        if self.drift_removed is not None:
            text += f", drift removed {self.drift_removed:.6g} per s"
        if self.detrended_over is not None:
            text += f" (fitted {self.detrended_over})"
        return text


def find_release(values: ArrayLike, *, trigger: float = 0.1, pretrigger: int = _PRETRIGGER) -> int:
    r"""The release of a free-decay ring-down: a trigger, then back to where the rest ends.

    The rule, as an engineer reads a triggered record:

    1. **Trigger.** With the record's median m as its rest level, the trigger is the first
       sample k with :math:`|x_k - m| \ge` ``trigger`` :math:`\max_j |x_j - m|`.
    2. **Back to the onset.** Fewer than ``pretrigger`` samples before the trigger cannot tell
       rest from motion: the record is taken to start at its release (0). Otherwise the
       samples before the trigger are the rest: their least-squares line (an offset and a
       drift) and the robust std :math:`\sigma = 1.4826\,\mathrm{MAD}` about it. The release
       is the trigger moved back over every sample before it that stands more than
       :math:`4\sigma` from the line (more than 1e-9 of the peak in a record without noise);
       the line is refitted over the samples before that release, up to three times (the
       first fit takes in the rise between the release and the trigger).

    A ring-down released from a deflection starts at its largest acceleration, and the trigger
    is its release. One that starts from zero (a velocity released from rest, or the
    station's slew, whose acceleration crosses 10 % of its peak 7 samples after the start at
    0.01 s) is traced back to where it leaves the noise band: exactly its release without
    noise, and late by the time it takes to rise to :math:`4\sigma` with it (the station
    with white noise of 1/200 of its peak: 6 samples, 0.06 s; give ``start`` where that
    matters).

    Args:
        values: ``(N,)`` the record.
        trigger: the trigger level, a fraction of the peak, in (0, 1).
        pretrigger: the fewest samples before the trigger taken as rest.

    Returns:
        int: the index of the release.

    Raises:
        ValueError: ``values`` not ``(N,)`` or constant, ``trigger`` outside (0, 1).

    Example:
        >>> t = np.arange(300) * 0.01
        >>> x = np.where(t >= 1.0, np.sin(9.0 * (t - 1.0)) * np.exp(-0.2 * (t - 1.0)), 0.0)
        >>> int(np.argmax(np.abs(x) >= 0.1)), find_release(x)
        (102, 101)
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"values must be (N,) with N >= 2, received shape {x.shape}")
    if not 0 < trigger < 1:
        raise ValueError(f"trigger must lie in (0, 1), received {trigger!r}")
    if int(pretrigger) != pretrigger or pretrigger < 2:
        raise ValueError(f"pretrigger must be an integer >= 2, received {pretrigger!r}")
    deviation = np.abs(x - np.median(x))
    peak = float(deviation.max())
    if not peak > 0:
        raise ValueError("values are constant: no release to find")
    k = int(np.argmax(deviation >= trigger * peak))
    if k < pretrigger:
        return 0
    # The rest as a least-squares line (a sensor's offset and its drift), refitted over the rest
    # found: the first fit takes in the rise before the trigger.
    index = np.arange(k, dtype=np.float64)
    onset = k
    for _ in range(3):
        slope, intercept = np.polyfit(index[:onset], x[:onset], 1)
        rest = x[:k] - (intercept + slope * index)
        quiet = rest[:onset]
        sigma = 1.4826 * float(np.median(np.abs(quiet - np.median(quiet))))
        # The floor: the line's rounding on a record without noise (1e-9 of the peak).
        moving = np.abs(rest) > max(4.0 * sigma, 1e-9 * peak)
        still = np.flatnonzero(~moving)
        found = int(still[-1]) + 1 if still.size else 0
        if found == onset or found < pretrigger:
            onset = found
            break
        onset = found
    return onset


def _check_time(name: str, value: float | None) -> None:
    if value is not None and not (isinstance(value, int | float) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number of seconds or None, received {value!r}")


def _combine(x: NDArray[np.float64], sensors: int, source: str) -> NDArray[np.float64]:
    """The response ``(N,)`` from one column or one per sensor, ``(N, S)``."""
    if x.ndim == 1:
        return x
    if x.ndim != 2 or x.shape[1] not in (1, sensors):
        raise ValueError(
            f"{source}: expected 1 value column (the response, the mean of the model's "
            f"{sensors} sensor{'s' * (sensors != 1)}) or {sensors} (one per sensor), received "
            f"shape {x.shape}"
        )
    return x.mean(axis=1)


def prepare_record(
    values: ArrayLike,
    *,
    dt: float,
    num_samples: int,
    times: ArrayLike | None = None,
    source_dt: float | None = None,
    sensors: int = 1,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    trigger: float = 0.1,
    source: str = "response",
) -> MeasuredRecord:
    """Make a measured record the model's input: window, release, offset and drift, rate.

    See the module docstring for each step's rule.

    Args:
        values: ``(N,)`` the response, or ``(N, sensors)`` one column per sensor.
        dt: the model's sampling interval, s.
        num_samples: the model's record length, samples.
        times: ``(N,)`` time stamps, s; default sample k at ``k source_dt``.
        source_dt: the interval of a record without time stamps, s; default ``dt``.
        sensors: the model's sensors, whose mean is its response.
        start: the release, s in the record's time base; default found or the first sample.
        stop: drop the samples after this time, s.
        release: without ``start``, how a record longer than the model finds its release:
            ``"auto"`` (:func:`find_release`) or ``"first"`` (its first sample).
        detrend: ``"none"``, ``"offset"`` (the mean) or ``"linear"`` (a least-squares line).
        trigger: :func:`find_release`'s level.
        source: the record's name in messages (its path).

    Returns:
        MeasuredRecord: the ``(num_samples,)`` input and what was done.

    Raises:
        ValueError: a bad option (naming it), bad time stamps, a value non-finite or beyond
            1e18, a ``start`` or ``stop`` outside the record, or a record shorter than the
            model's duration from its release (the message gives both lengths).
    """
    if int(num_samples) != num_samples or num_samples < 1:
        raise ValueError(f"num_samples must be a positive integer, received {num_samples!r}")
    num_samples = int(num_samples)
    _check_interval("dt", dt)
    if int(sensors) != sensors or sensors < 1:
        raise ValueError(f"sensors must be a positive integer, received {sensors!r}")
    if release not in _RELEASES:
        raise ValueError(f"release must be one of {_RELEASES}, received {release!r}")
    if detrend not in _DETRENDS:
        raise ValueError(f"detrend must be one of {_DETRENDS}, received {detrend!r}")
    _check_time("start", start)
    _check_time("stop", stop)
    if start is not None and stop is not None and not stop > start:
        raise ValueError(f"stop must be after start, received start={start!r}, stop={stop!r}")
    columns = np.asarray(values, dtype=np.float64)
    x = _combine(columns, int(sensors), source)
    if not np.isfinite(x).all():
        bad = np.flatnonzero(~np.isfinite(x))
        raise ValueError(f"{source}: non-finite values at samples {bad[:5].tolist()}")
    if x.size and float(np.abs(columns).max()) > _MAX_MAGNITUDE:
        raise ValueError(
            f"{source}: holds a value beyond the largest magnitude accepted, {_MAX_MAGNITUDE:g};"
            " check the record's unit and scale"
        )
    n = x.size
    if times is None:
        if source_dt is not None:
            _check_interval("source_dt", source_dt)
        interval, t0 = float(dt if source_dt is None else source_dt), 0.0
    else:
        t = np.asarray(times, dtype=np.float64)
        if t.shape != (n,):
            raise ValueError(f"times must be ({n},), as the values, received shape {t.shape}")
        try:
            interval = sampling_interval(t)
        except ValueError as error:
            raise ValueError(f"{source}: {error}") from None
        if source_dt is not None and abs(source_dt / interval - 1.0) > _JITTER:
            raise ValueError(
                f"{source}: source_dt={source_dt!r} s disagrees with the record's time stamps, "
                f"which are {interval:.6g} s apart"
            )
        t0 = float(t[0])
    end_time = t0 + (n - 1) * interval
    spans = f"the record spans {t0:g} s to {end_time:g} s"
    try:
        fraction = _rate_fraction(interval, dt)
    except ValueError as error:
        raise ValueError(f"{source}: {error}") from None
    p, q = fraction.numerator, fraction.denominator
    # The fewest source samples that resample to num_samples: ceil(m p / q) >= num_samples.
    needed = max(-(-num_samples * q // p), _fewest_samples(fraction) if fraction != 1 else 1)
    last = n
    if stop is not None:
        last = min(n, math.floor((stop - t0) / interval + 1e-9) + 1)
        if last < 1:
            raise ValueError(f"{source}: stop={stop!r} s lies before the record's start; {spans}")
    how = "first sample"
    if start is not None:
        first = round((start - t0) / interval)
        if not 0 <= first < last:
            raise ValueError(f"{source}: start={start!r} s lies outside the record; {spans}")
        how = "given"
    else:
        size = -(-last * p // q)  # the samples the whole record resamples to
        exact = size == num_samples or (fraction != 1 and size == num_samples + 1)
        first = 0
        if size > num_samples and not exact and release == "auto":
            reference = x[:last] - _trend(x[:last], detrend == "linear")
            if not np.any(reference != reference[0]):  # find_release would name its own values
                raise ValueError(f"{source}: the record is constant: no release to find")
            first, how = find_release(reference, trigger=trigger), "found"
    available = last - first
    if available < needed:
        model = f"{num_samples} samples at {dt:g} s ({num_samples * dt:g} s)"
        where = "its end" if stop is None or last == n else f"stop={stop:g} s"
        raise ValueError(
            f"{source}: expected a record of {model} from the release, received "
            f"{available} samples at {interval:.6g} s ({available * interval:g} s) from the "
            f"release at {t0 + first * interval:g} s ({how}) to {where}"
        )
    end = first + needed
    reach = 0 if fraction == 1 else _FILTER_REACH * max(1, -(-q // p))
    segment = x[first : min(last, end + reach)].copy()
    offset = drift = None
    over = None
    if detrend != "none":
        # The rest before the release holds no ring-down; the window does (see the module).
        lo, hi = (0, first) if first >= _PRETRIGGER else (first, end)
        over = "before the release" if lo == 0 and hi == first else "the window"
        fitted = x[lo:hi]
        if detrend == "offset":
            offset = float(fitted.mean())
            segment -= offset
        else:
            slope, intercept = np.polyfit(interval * np.arange(lo, hi), fitted, 1)
            at = interval * np.arange(first, first + segment.size)
            segment -= intercept + slope * at
            offset, drift = float(intercept + slope * at[0]), float(slope)
    out = segment[:num_samples] if fraction == 1 else resample_response(segment, interval, dt)
    return MeasuredRecord(
        values=np.ascontiguousarray(out[:num_samples]),
        dt=float(dt),
        source=source,
        received_samples=n,
        received_interval=interval,
        columns=1 if columns.ndim == 1 else int(columns.shape[1]),
        start=t0 + first * interval,
        release=how,
        trimmed_before=first * interval,
        trimmed_after=(n - end) * interval,
        offset_removed=offset,
        drift_removed=drift,
        detrended_over=over,
    )


def _trend(x: NDArray[np.float64], linear: bool) -> NDArray[np.float64] | float:
    """The rest level the release is searched against: the median, or a least-squares line."""
    if not linear or x.size < 2:
        return float(np.median(x))
    k = np.arange(x.size, dtype=np.float64)
    slope, intercept = np.polyfit(k, x, 1)
    return intercept + slope * k


def _widths(sensors: int) -> tuple[int, ...]:
    """The columns a record of a model of ``sensors`` sensors may hold."""
    if sensors == 1:
        return (1, 2)
    if sensors == 2:  # two columns are a time and a value: two sensors need their time stamps
        return (1, 2, 3)
    return (1, 2, sensors, sensors + 1)


def load_record(
    path: str | os.PathLike[str],
    *,
    dt: float,
    num_samples: int,
    source_dt: float | None = None,
    sensors: int = 1,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    trigger: float = 0.1,
) -> MeasuredRecord:
    """Read a record file and make it the model's input (:func:`prepare_record`).

    The file is read as :func:`~torchreal.inference.read_record` reads it, with more columns
    for a model of several sensors: one column (values), two (time, value), ``S`` (a value per
    sensor, ``S >= 3``) or ``S + 1`` (time, then a value per sensor). Reading stops past
    ``1000 (num_samples + 1)`` rows, the bound :func:`~torchreal.inference.load_response` keeps,
    so a record may be up to that many rows long, and is trimmed to the model's window.

    Args:
        path: a ``.csv`` or ``.npy`` record.
        dt: the model's sampling interval, s.
        num_samples: the model's record length, samples.
        source_dt: the interval of a record without time stamps, s; default ``dt``.
        sensors: the model's sensors.
        start: the release, s; see :func:`prepare_record`.
        stop: drop the samples after this time, s.
        release: ``"auto"`` or ``"first"``; see :func:`prepare_record`.
        detrend: ``"none"``, ``"offset"`` or ``"linear"``.
        trigger: :func:`find_release`'s level.

    Returns:
        MeasuredRecord: with ``source`` the path.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: as :func:`~torchreal.inference.read_record` and :func:`prepare_record`;
            every message names the file.
    """
    if int(num_samples) != num_samples or num_samples < 1:
        raise ValueError(f"num_samples must be a positive integer, received {num_samples!r}")
    _check_interval("dt", dt)
    expected = _Expected(int(num_samples), dt, dt if source_dt is None else float(source_dt))
    widths = _widths(int(sensors))
    table, where = _read_table(path, hard=expected.cap(), widths=widths)
    stamped = table.shape[1] == 2 or (table.shape[1] == sensors + 1 and sensors >= 2)
    times = table[:, 0] if stamped else None
    values = table[:, 1:] if stamped else table
    try:
        return prepare_record(
            values[:, 0] if values.shape[1] == 1 else values,
            dt=dt,
            num_samples=int(num_samples),
            times=times,
            source_dt=source_dt,
            sensors=int(sensors),
            start=start,
            stop=stop,
            release=release,
            detrend=detrend,
            trigger=trigger,
            source=str(Path(path)),
        )
    except ValueError as error:  # a CSV of whole-number pairs: say it may hold decimal commas
        raise ValueError(f"{error}{where.hint}") from None
