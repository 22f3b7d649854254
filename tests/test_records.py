"""Measured response records: reading, checking, resampling, and refusing bad ones cheaply."""

import math
import re
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from torchreal.inference import records
from torchreal.inference.records import (
    load_response,
    read_record,
    resample_response,
    sampling_interval,
)

DT = 0.01
NUM_SAMPLES = 800
# load_response reads at most this many rows of a record at DT: the 801 rows that resample to
# 800 or 801 samples, 5 % and 2 rows more (a near miss is reported with its exact length).
READ_LIMIT = math.ceil((NUM_SAMPLES + 1) * 1.05) + 2


# -- reading and resampling records -------------------------------------------------------------


def _sinusoid(t):
    return np.exp(-0.05 * t) * np.sin(2 * np.pi * 1.47 * t + 0.3)


@pytest.mark.parametrize("source_dt", [0.005, 0.02, 0.003, 0.0125])
def test_resampling_a_known_sinusoid(source_dt):
    t = source_dt * np.arange(int(round(50.0 / source_dt)))
    out = resample_response(_sinusoid(t), source_dt, 0.01)
    assert abs(out.size - 5000) <= 1
    error = np.abs(out - _sinusoid(0.01 * np.arange(out.size)))
    # The filter's passband ripple in the interior; padding transients at the ends.
    assert error[40:-40].max() < 1e-4
    assert error.max() < 0.03


def test_downsampling_removes_what_would_alias():
    # 60 Hz sampled every 0.005 s would alias to 40 Hz at 0.01 s; the filter removes it.
    t = 0.005 * np.arange(10_000)
    out = resample_response(np.sin(2 * np.pi * 60 * t), 0.005, 0.01)
    assert np.abs(out[40:-40]).max() < 1e-4
    # without a filter, plain decimation keeps it at full amplitude
    assert np.abs(np.sin(2 * np.pi * 60 * t)[::2]).max() > 0.9


def test_resampling_an_equal_interval_is_the_identity():
    x = np.random.default_rng(0).normal(size=100)
    assert np.array_equal(resample_response(x, 0.01, 0.01), x)


def test_resampling_rejects_bad_intervals():
    with pytest.raises(ValueError, match="source_dt must be a positive"):
        resample_response(np.ones(10), -0.01, 0.01)
    with pytest.raises(ValueError, match="not a fraction"):
        resample_response(np.ones(10), 1.5e-5, 0.01)  # 3/2000: a denominator over 1000


def test_sampling_interval_accepts_rounded_stamps_and_names_the_bad_row():
    t = np.round(0.003 * np.arange(100), 4)  # printed to 0.1 ms
    assert sampling_interval(t) == pytest.approx(0.003, rel=1e-4)
    with pytest.raises(ValueError, match=r"strictly increasing: at row 5,"):
        sampling_interval(np.r_[np.arange(5.0), 3.5, np.arange(6.0, 10)])
    with pytest.raises(ValueError, match=r"not uniformly spaced: at row 3,"):
        sampling_interval(np.r_[0.0, 1.0, 2.0, 3.2, 4.2])


def _save_csv(path, columns, header=None):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header or "", comments="")
    return path


@pytest.mark.parametrize("header", [None, "time,acceleration"])
def test_load_csv_one_and_two_columns(tmp_path, header):
    values = np.random.default_rng(1).normal(size=NUM_SAMPLES)
    one = load_response(
        _save_csv(tmp_path / "one.csv", [values], header), dt=DT, num_samples=NUM_SAMPLES
    )
    t = DT * np.arange(NUM_SAMPLES) + 12.0  # the stamps may start anywhere
    two = load_response(
        _save_csv(tmp_path / "two.csv", [t, values], header), dt=DT, num_samples=NUM_SAMPLES
    )
    np.testing.assert_allclose(one, values, rtol=1e-15)
    np.testing.assert_array_equal(one, two)


def test_load_npy_one_and_two_columns(tmp_path):
    values = np.random.default_rng(2).normal(size=NUM_SAMPLES)
    np.save(tmp_path / "one.npy", values)
    np.save(tmp_path / "two.npy", np.c_[DT * np.arange(NUM_SAMPLES), values])
    for name in ("one.npy", "two.npy"):
        out = load_response(tmp_path / name, dt=DT, num_samples=NUM_SAMPLES)
        np.testing.assert_array_equal(out, values)


class _Payload:
    """An object whose unpickling writes a file: the code a pickled record could run."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "ran"))


def test_load_rejects_pickled_npy(tmp_path):
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="not a plain numeric"):
        load_response(tmp_path / "objects.npy")
    # A payload that would run code is refused from the header, without being unpickled.
    marker = tmp_path / "ran.txt"
    payload = np.array([_Payload(str(marker))], dtype=object)
    np.save(tmp_path / "payload.npy", payload, allow_pickle=True)
    with pytest.raises(ValueError, match="not a plain numeric"):
        load_response(tmp_path / "payload.npy")
    assert not marker.exists()


def test_one_column_record_at_another_rate(tmp_path):
    t = 0.005 * np.arange(2 * NUM_SAMPLES)
    path = _save_csv(tmp_path / "fast.csv", [_sinusoid(t)])
    out = load_response(path, dt=DT, num_samples=NUM_SAMPLES, source_dt=0.005)
    assert out.shape == (NUM_SAMPLES,)
    np.testing.assert_allclose(
        out[40:-40], _sinusoid(DT * np.arange(NUM_SAMPLES))[40:-40], atol=1e-4
    )
    with pytest.raises(ValueError, match="expected a record of 800 samples"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)  # read at 0.01 s: twice too long


@pytest.mark.parametrize(
    ("length", "stamp_dt"), [(NUM_SAMPLES - 1, DT), (NUM_SAMPLES + 5, DT), (1000, 0.005)]
)
def test_wrong_length_says_expected_and_received(tmp_path, length, stamp_dt):
    t = stamp_dt * np.arange(length)
    path = _save_csv(tmp_path / "short.csv", [t, np.sin(t)])
    with pytest.raises(ValueError, match=rf"800 samples at 0.01 s \(8 s\), received {length}"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)


def test_gap_names_the_line(tmp_path):
    t = DT * np.arange(NUM_SAMPLES + 3)
    t = np.delete(t, [100, 101, 102])  # three samples missing after the 100th
    path = _save_csv(tmp_path / "gap.csv", [t, np.sin(t)], header="t,a")
    # line 1 is the header, so the sample at index 100 is on line 102
    with pytest.raises(ValueError, match=r"gap in the record .* at line 102, time 1.03"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)


def test_nan_names_the_line_and_row(tmp_path):
    values = np.ones(NUM_SAMPLES)
    values[7] = np.nan
    with pytest.raises(ValueError, match=r"line 8 holds a non-finite value"):
        load_response(_save_csv(tmp_path / "nan.csv", [values]), num_samples=NUM_SAMPLES)
    np.save(tmp_path / "inf.npy", np.where(np.arange(NUM_SAMPLES) == 9, np.inf, 1.0))
    with pytest.raises(ValueError, match=r"row 9 holds a non-finite value"):
        load_response(tmp_path / "inf.npy", num_samples=NUM_SAMPLES)


def test_malformed_and_missing_files(tmp_path):
    with pytest.raises(ValueError, match=r"must end in \.csv or \.npy, received .*\.mat"):
        load_response(tmp_path / "response.mat")
    with pytest.raises(FileNotFoundError, match="no response file"):
        load_response(tmp_path / "absent.csv")
    (tmp_path / "text.csv").write_text("t,a\n0,1\n0.01,oops\n")
    with pytest.raises(ValueError, match=r"line 3 is not numeric"):
        load_response(tmp_path / "text.csv")
    (tmp_path / "three.csv").write_text("0,1,2\n")
    with pytest.raises(ValueError, match=r"line 1 has 3 columns"):
        load_response(tmp_path / "three.csv")
    np.save(tmp_path / "matrix.npy", np.ones((10, 3)))
    with pytest.raises(ValueError, match=r"received shape \(10, 3\)"):
        load_response(tmp_path / "matrix.npy")


# -- refusing a record before it costs anything -------------------------------------------------


def _stopped_at(message):
    """The rows received and the line reading stopped at, from a too-long record's message."""
    found = re.search(r"received at least (\d+) .*reading stopped at line (\d+)", message)
    assert found, message
    return int(found[1]), int(found[2])


@pytest.mark.parametrize("columns", [1, 2])
def test_far_too_long_csv_stops_reading_early(tmp_path, columns):
    # 2 million rows (200 000 with time stamps, whose formatting is slower to write); the last
    # line is not numeric, so a parser that read the whole file would report that line instead.
    num_rows = 2_000_000 if columns == 1 else 200_000
    rows = ["0.5"] * num_rows if columns == 1 else [f"{DT * i:.2f},0.5" for i in range(num_rows)]
    path = tmp_path / "long.csv"
    path.write_text("# a comment\nacceleration\n" + "\n".join(rows) + "\noops\n")
    start = time.perf_counter()
    with pytest.raises(
        ValueError, match=r"expected a record of 800 samples at 0.01 s \(8 s\)"
    ) as e:
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    elapsed = time.perf_counter() - start
    received, line = _stopped_at(str(e.value))
    assert received == READ_LIMIT + 1 and line == received + 2  # the comment and the header
    assert ("about 0.01 s" in str(e.value)) == (columns == 2)
    assert elapsed < 1.0  # measured: 0.01 s; reading all 2 million rows took 3.2 s before


def test_millisecond_time_stamps_are_refused_without_allocating(tmp_path):
    # A 50 s record at 10 ms with its stamps in ms looks like 5 million seconds: resampling it
    # to 0.01 s asked for 3.7 GiB. It is refused at its 16th row, from the stamps' interval.
    path = tmp_path / "ms.csv"
    path.write_text("t_ms,a\n" + "\n".join(f"{10 * i},0.25" for i in range(500_000)) + "\n")
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(ValueError, match=r"received at least 16 samples at about 10 s") as e:
            load_response(path, dt=DT, num_samples=5000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - start < 1.0
    assert peak < 2**20  # measured: 30-50 KiB
    assert _stopped_at(str(e.value)) == (16, 17)
    # The same stamps in an NPY array: refused from its header and first rows.
    np.save(tmp_path / "ms.npy", np.c_[10.0 * np.arange(5000), np.ones(5000)])
    with pytest.raises(ValueError, match=r"received 5000 samples at about 10 s .*\.npy header"):
        load_response(tmp_path / "ms.npy", dt=DT, num_samples=5000)


def test_length_is_counted_before_resampling(tmp_path, monkeypatch):
    def resample(*args):
        raise AssertionError("resampled a record of the wrong length")

    monkeypatch.setattr(records, "resample_response", resample)
    # 10 rows at 10 "s" (ms stamps): few enough to read, but 10 000 samples once resampled.
    path = _save_csv(tmp_path / "ms.csv", [10.0 * np.arange(10), np.ones(10)])
    message = r"800 samples at 0.01 s \(8 s\), received 10 samples at 10 s \(100 s\), which would"
    with pytest.raises(ValueError, match=message + r" make 10000 samples at 0.01 s"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    # A one-column record at another rate, too short: 1000 rows at 0.005 s make 500 samples.
    path = _save_csv(tmp_path / "short.csv", [np.ones(1000)])
    with pytest.raises(ValueError, match=r"received 1000 samples at 0.005 s .* make 500 samples"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES, source_dt=0.005)


def test_a_valid_record_whose_first_steps_are_longest_is_read_whole(tmp_path):
    # The first 15 steps 0.9 % long, the rest short so that the mean is exactly 0.005 s: every
    # step within 1 % of the median. Its 1602 rows resample to 801 samples, the most allowed;
    # the interval estimated from the first rows is 0.9 % long, which the read limit's slack covers.
    num_rows, source_dt = 2 * NUM_SAMPLES + 2, 0.005
    head = 1.009 * source_dt
    rest = ((num_rows - 1) * source_dt - 15 * head) / (num_rows - 16)
    t = np.r_[0.0, np.cumsum(np.r_[np.full(15, head), np.full(num_rows - 16, rest)])]
    path = _save_csv(tmp_path / "edge.csv", [t, _sinusoid(t)])
    out = load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    assert out.shape == (NUM_SAMPLES,)


def test_near_miss_reports_its_exact_length(tmp_path):
    path = _save_csv(tmp_path / "long.csv", [np.ones(READ_LIMIT)])  # read whole, refused
    with pytest.raises(ValueError, match=rf"received {READ_LIMIT} samples at 0.01 s"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    path = _save_csv(tmp_path / "longer.csv", [np.ones(READ_LIMIT + 1)])  # reading stops
    with pytest.raises(ValueError, match=rf"received at least {READ_LIMIT + 1} samples"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)


def test_bad_first_stamps_stop_reading(tmp_path):
    # Stamps that do not increase give no interval to judge the length by: they are refused
    # from the first rows, before the poisoned last line.
    (tmp_path / "flat.csv").write_text("0,0.5\n" * 100_000 + "oops\n")
    with pytest.raises(ValueError, match=r"strictly increasing: at line 2,"):
        load_response(tmp_path / "flat.csv", dt=DT, num_samples=NUM_SAMPLES)
    (tmp_path / "nan.csv").write_text("nan,1\n" + "0.01,0.5\n" * 100_000 + "oops\n")
    with pytest.raises(ValueError, match=r"line 1 holds a non-finite value"):
        load_response(tmp_path / "nan.csv", dt=DT, num_samples=NUM_SAMPLES)


def test_absolute_cap_whatever_the_stamps_say(tmp_path):
    # Stamps 1 ns apart would allow 8 million rows at 0.01 s; no record of more than 1000 * 11
    # rows resamples to 10 samples (resampling shrinks at most 1000-fold).
    t = 1e-9 * np.arange(20_000)
    path = _save_csv(tmp_path / "dense.csv", [t, np.ones(t.size)])
    with pytest.raises(
        ValueError, match=r"received at least 11001 rows, more than any record"
    ) as e:
        load_response(path, dt=DT, num_samples=10)
    assert "at most 1000-fold" in str(e.value) and "stopped at line 11001" in str(e.value)


def _spy_on_np_load(monkeypatch):
    calls = []
    real_load = np.load

    def load(*args, **kwargs):
        calls.append(kwargs.get("mmap_mode"))
        return real_load(*args, **kwargs)

    monkeypatch.setattr(np, "load", load)
    return calls


def test_too_long_npy_is_refused_from_its_header(tmp_path, monkeypatch):
    calls = _spy_on_np_load(monkeypatch)
    # A header claiming a billion rows, and no data: reading the data would fail otherwise.
    with open(tmp_path / "huge.npy", "wb") as file:
        header = {"descr": "<f8", "fortran_order": False, "shape": (10**9, 2)}
        np.lib.format.write_array_header_1_0(file, header)
    with pytest.raises(ValueError, match=r"received 1000000000 rows, more than any record"):
        load_response(tmp_path / "huge.npy", dt=DT, num_samples=NUM_SAMPLES)
    assert calls == []
    # Within the cap but over the expected duration: the first rows are memory-mapped, no more.
    np.save(tmp_path / "long.npy", np.c_[DT * np.arange(20_000), np.ones(20_000)])
    with pytest.raises(ValueError, match=r"received 20000 samples at about 0.01 s \(200 s\)"):
        load_response(tmp_path / "long.npy", dt=DT, num_samples=NUM_SAMPLES)
    np.save(tmp_path / "long1.npy", np.ones(20_000))
    with pytest.raises(ValueError, match=r"received 20000 samples at 0.01 s .*\.npy header"):
        load_response(tmp_path / "long1.npy", dt=DT, num_samples=NUM_SAMPLES)
    assert calls == ["r", "r"]


def test_read_record_max_rows(tmp_path):
    path = _save_csv(tmp_path / "values.csv", [np.ones(100)], header="a")
    with pytest.raises(ValueError, match=r"at most max_rows=10 rows, received at least 11 rows"):
        read_record(path, max_rows=10)
    np.save(tmp_path / "values.npy", np.ones(100))
    with pytest.raises(ValueError, match=r"received 100 rows; from the \.npy header"):
        read_record(tmp_path / "values.npy", max_rows=99)
    times, values = read_record(tmp_path / "values.npy", max_rows=100)
    assert times is None and values.shape == (100,)
    with pytest.raises(ValueError, match="max_rows must be a positive integer"):
        read_record(path, max_rows=0)


def test_huge_values_are_refused_with_their_line(tmp_path):
    values = np.ones(NUM_SAMPLES)
    values[41] = 1e200
    path = _save_csv(tmp_path / "scaled.csv", [values])
    with pytest.raises(ValueError, match=r"line 42 holds the value 1e\+200, beyond .* 1e\+18"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    with pytest.raises(ValueError, match=r"line 42 holds the value 1e\+200"):
        read_record(path)
    values[41] = -3e18
    np.save(tmp_path / "scaled.npy", np.c_[DT * np.arange(NUM_SAMPLES), values])
    with pytest.raises(ValueError, match=r"row 41 holds the value -3e\+18"):
        load_response(tmp_path / "scaled.npy", dt=DT, num_samples=NUM_SAMPLES)
    values[41] = 9e17  # large, but its squares fit float32
    np.save(tmp_path / "large.npy", values)
    assert load_response(tmp_path / "large.npy", dt=DT, num_samples=NUM_SAMPLES)[41] == 9e17
    # Time stamps are not responses: nanoseconds since 1970 (1.7e18) are read.
    np.save(tmp_path / "epoch.npy", np.c_[1.7e18 + 1e7 * np.arange(10), np.ones(10)])
    times, _ = read_record(tmp_path / "epoch.npy")
    assert times[0] == 1.7e18


def test_malformed_npy_and_long_lines(tmp_path):
    np.save(tmp_path / "truncated.npy", np.ones((100, 2)))
    data = (tmp_path / "truncated.npy").read_bytes()
    (tmp_path / "truncated.npy").write_bytes(data[: len(data) - 80])
    with pytest.raises(ValueError, match=r"not a plain numeric \.npy array"):
        load_response(tmp_path / "truncated.npy", dt=DT, num_samples=100)
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    with pytest.raises(ValueError, match=r"not a plain numeric \.npy array .*magic"):
        load_response(tmp_path / "junk.npy")
    (tmp_path / "line.csv").write_text("0.5\n" + "1" * 20_000 + "\n")
    with pytest.raises(ValueError, match=r"line 2 is longer than 10000 characters"):
        load_response(tmp_path / "line.csv")


# -- bounded resampling: the rate fraction, the filter, the fewest samples ----------------------


def _refusal_and_peak(call):
    """The ValueError ``call()`` raises and the peak memory (bytes) traced while it ran."""
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as e:
            call()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return str(e.value), peak


def test_a_nearly_round_rate_is_refused_before_any_filter(tmp_path):
    # 14.999995 s / 0.01 s = 1499.9995, whose nearest fraction with q <= 1000 is 1499999/1000: a
    # 60-million-tap filter, 13-33 s and 3.2 GB for a 26-byte file before the terms were bounded.
    path = tmp_path / "two.csv"
    path.write_text("0,1.5e-3\n14.999995,1.0e-3\n")
    message, peak = _refusal_and_peak(lambda: load_response(path, dt=DT, num_samples=3000))
    assert message.startswith(f"{path}: cannot resample from 14.999995 s")
    assert "to 0.01 s" in message and "beyond 1000-fold" in message
    assert peak < 2**20  # measured: about 20 KiB
    # One value said to be 29.99999 s long: 6 GB and a wrong "NaN or inf" message before.
    path = tmp_path / "one.csv"
    path.write_text("1.5e-3\n")
    message, peak = _refusal_and_peak(
        lambda: load_response(path, dt=DT, num_samples=3000, source_dt=29.99999)
    )
    assert message.startswith(f"{path}: cannot resample from 29.99999 s")
    assert peak < 2**20


def test_fraction_terms_bound_the_filter(monkeypatch):
    lengths = []
    real_firwin = scipy.signal.firwin

    def firwin(numtaps, *args, **kwargs):
        lengths.append(numtaps)
        return real_firwin(numtaps, *args, **kwargs)

    monkeypatch.setattr(scipy.signal, "firwin", firwin)
    x = np.sin(0.01 * np.arange(50_000))
    # 999/1000 and 1000/999: the largest terms, a 40 001-tap filter.
    assert resample_response(x, 0.00999, 0.01).size == 49_950
    assert resample_response(x[:1000], 0.01 * 1000 / 999, 0.01).size == 1002
    assert resample_response(x[:100], 10.0, 0.01).size == 100_000  # 1000/1
    assert lengths == [40_001, 40_001, 40_001]
    # 1001/999: q <= 1000 matches it exactly, but p over 1000 would lengthen the filter.
    with pytest.raises(ValueError, match=r"from 0\.01002.* s .* not a fraction p/q with p and q"):
        resample_response(x, 0.01 * 1001 / 999, 0.01)
    with pytest.raises(ValueError, match=r"ratio 1001 is beyond 1000-fold"):
        resample_response(x, 10.01, 0.01)
    with pytest.raises(ValueError, match=r"ratio 0\.000999 is beyond 1000-fold"):
        resample_response(x, 0.00000999, 0.01)
    with pytest.raises(ValueError, match=r"beyond 1000-fold"):
        resample_response(x, 1e300, 1e-300)  # the ratio overflows to inf
    assert len(lengths) == 3


def test_a_record_shorter_than_the_filter_is_refused_with_both_lengths(tmp_path):
    # One value at 8 s makes 800 samples at 0.01 s, all of them padding: refused, not NaN.
    path = tmp_path / "one.csv"
    path.write_text("1.5e-3\n")
    with pytest.raises(ValueError, match=r"one\.csv: received 1 sample at 8 s, fewer than the 41"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES, source_dt=8.0)
    # Upsampled, 40 source samples span the filter's reach (20 each way) plus one.
    t = 0.2 * np.arange(40)
    path = _save_csv(tmp_path / "coarse.csv", [t, np.sin(t)])
    with pytest.raises(ValueError, match=r"received 40 samples at 0\.2 s, fewer than the 41"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    t = 0.2 * np.arange(41)
    path = _save_csv(tmp_path / "coarse41.csv", [t, np.sin(t)])
    assert load_response(path, dt=DT, num_samples=820).size == 820
    # Downsampled twofold, 20 output samples either way: 81 source samples.
    with pytest.raises(ValueError, match=r"at least 81 samples .* received 80"):
        resample_response(np.ones(80), 0.005, 0.01)
    assert resample_response(np.ones(81), 0.005, 0.01).size == 41


def test_time_stamps_that_overflow_are_refused():
    with pytest.raises(ValueError, match=r"times overflow float64: at row 2"):
        sampling_interval([-1e308, 0.0, 1e308])
    with pytest.raises(ValueError, match=r"times overflow float64: at row 1"):
        sampling_interval([-1.7e308, 1.7e308])


def test_file_size_is_bounded_by_the_rows_allowed(tmp_path):
    # At most 1000 * 11 rows resample to 10 samples: 128 bytes a row and 64 KiB beside.
    most = 11_000 * 128 + 2**16
    comments = b"#" * 999 + b"\n"
    path = tmp_path / "big.csv"
    path.write_bytes(comments * (most // 1000) + b"#" * (most % 1000 - 1) + b"\n")
    assert path.stat().st_size == most
    with pytest.raises(ValueError, match=r"no numeric rows"):  # comments, read whole
        load_response(path, dt=DT, num_samples=10)
    path.write_bytes(path.read_bytes() + b"\n")
    with pytest.raises(ValueError, match=rf"file of {most + 1} bytes, .* from its size"):
        load_response(path, dt=DT, num_samples=10)
    # Comments between the rows count too, against the rows the record's rate allows: 109
    # rows for 100 samples at 0.01 s, 79 488 bytes, reached at the 9th line of 9001 characters.
    path.write_text("0.5\n" * 16 + ("#" * 9_000 + "\n") * 100)
    with pytest.raises(ValueError, match=r"file of at least 81073 bytes.*stopped at line 25$"):
        load_response(path, dt=DT, num_samples=100)


# -- a CSV file's errors name the file, the line and what is wrong ------------------------------


def _lines(values, pattern):
    return "".join(pattern.format(DT * i, v) for i, v in enumerate(values))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        # Semicolon fields with decimal commas, as some locales write them.
        (
            _lines(np.full(NUM_SAMPLES, 1.5), "{:.2f};{:.1f}\n").replace(".", ","),
            r"line 1 is not numeric: its fields are separated by ';' and decimals with a comma",
        ),
        # Quoted fields holding decimal commas.
        (
            _lines(np.full(NUM_SAMPLES, 1.5), '"{:.2f}","{:.1f}"\n').replace(".", ","),
            r"line 1 is not numeric: '0,00' holds a decimal comma.* \('0\.00'\)",
        ),
        # One column of decimal commas reads as time 0, value 1: its leading zero shows it.
        (
            "t,a\n" + _lines(np.full(NUM_SAMPLES, 0.01), "{1:.2f}\n").replace(".", ","),
            r"line 2 reads '0,01' as the two numbers 0 and 1: a decimal comma\?",
        ),
        # Python's float reads 1_0 as 10; a record never means that.
        ("0.5\n1_0\n", r"line 2 is read as \[10\.0\] only by Python's rules"),
        ("0.5\n\u0661\u0660\n", r"line 2 is read as \[10\.0\] only by Python's rules"),
        ("0.5\n0.5\n0\x00.5\n", r"line 3 holds a NUL byte at character 2: a binary file"),
        ("t,a\n0,1\n0.01,2\nt,a\n0,1\n", r"line 4 is not numeric, received 't,a': a header after"),
    ],
)
def test_csv_errors_name_the_file_and_the_line(tmp_path, content, message):
    path = tmp_path / "record.csv"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}: {message}"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)


def test_csv_in_another_encoding_or_binary(tmp_path):
    values = "".join(f"{v}\n" for v in np.full(NUM_SAMPLES, 0.25))
    cases = {
        "utf16.csv": (("t,a\n" + values).encode("utf-16"), r"the file is UTF-16 text"),
        "utf16le.csv": (values.encode("utf-16-le"), r"line 1 holds a NUL byte at character 2"),
        "latin1.csv": (b"0.5\n0.5\n1.5\xb2\n", r"line 3 is not UTF-8 text \(byte 0xb2 at char"),
        "binary.csv": (bytes(range(256)) * 4, r"line 1 holds a NUL byte at character 1"),
    }
    for name, (data, message) in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match=rf"^{re.escape(str(tmp_path / name))}: {message}"):
            load_response(tmp_path / name, dt=DT, num_samples=NUM_SAMPLES)
    # A Latin-1 header is skipped as any header is; the record is read.
    (tmp_path / "header.csv").write_bytes(b"Zeit,Beschl. m/s\xb2\n" + values.encode())
    assert load_response(tmp_path / "header.csv", dt=DT, num_samples=NUM_SAMPLES)[0] == 0.25


def test_whole_number_pairs_hint_at_decimal_commas(tmp_path):
    # 1,5 / 1,6 / ...: time 1, value 5, then time 1 again: decimals written with a comma?
    path = tmp_path / "pairs.csv"
    path.write_text("".join(f"1,{d}\n" for d in range(5, 10)) * 200)
    with pytest.raises(ValueError, match=r"strictly increasing.*every line reads as two whole"):
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    # Whole-number stamps that fail with a value holding a point get no hint.
    path.write_text("".join(f"1,{d}.5\n" for d in range(5, 10)) * 200)
    with pytest.raises(ValueError, match=r"strictly increasing") as e:
        load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    assert "whole numbers" not in str(e.value)
