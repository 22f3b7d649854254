"""Fuzzing ``torchreal realize RECORD --model DIR`` with random CSV and NPY records.

Every record, however malformed, gets an answer (exit 0 and the JSON result) or one line
``error: ...`` naming the file (exit 2): never a traceback, a hang, or unbounded memory. Each
example must finish within the hypothesis deadline (5 s) and allocate at most 64 MiB traced by
tracemalloc, and the whole run may raise the process's peak RSS by at most 512 MiB. Measured on
2 shared cores over 375 examples (``_fuzz(..., examples=300)`` with ``_realize`` timed): a
median of 15 ms and 0.1 s at most an example, 1.9 MiB traced at most, peak RSS up 41 MiB. The
bounds are that generous so that a loaded machine passes; the costs they catch were seconds and
gigabytes. Well-formed records at the model's rate or a resampled one must be answered.
"""

import contextlib
import io
import json
import resource
import shutil
import signal
import tempfile
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import torchreal.model
from tests._models import write_model_dir
from torchreal.cli import main
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

DT = 0.01
NUM_SAMPLES = 800
# Per example: the deadline, a hang guard well past it, and the memory tracemalloc may see.
DEADLINE_MS = 5_000
HANG_S = 60
MAX_TRACED = 64 * 2**20
MAX_RSS_GROWTH_KIB = 512 * 2**10

# Intervals a record may claim: the model's, resampleable ones, and the costly ones
# (nearly round ratios whose fractions have huge terms), beside extremes of float64.
INTERVALS = [
    DT,
    DT / 2,
    0.0125,
    0.2,
    8.0,
    3.999995,
    14.999995,
    29.99999,
    DT * 1000 / 999,
    DT * 1001 / 999,
    1e-9,
    1e-300,
    5e-324,
    1e300,
    1.7e308,
    0.0,
    -DT,
    float("nan"),
    float("inf"),
]
# (interval, rows) pairs that make exactly the model's 800 samples.
MODEL_REFUSALS = ("error: source_dt must be", "error: response has rms")
VALID_RATES = [(DT, 800), (DT / 2, 1600), (0.0125, 640), (0.02, 400), (0.008, 1000)]


class _Hang(BaseException):
    """Raised by the hang guard; a BaseException, so that the CLI's error line cannot catch it."""


def _on_alarm(signum, frame):
    raise _Hang(f"an example ran past {HANG_S} s")


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("model")
    torch.set_num_threads(1)
    write_model_dir(directory, StructureDescription.station(duration=NUM_SAMPLES * DT))
    # Loaded once: the CLI loads a model per call (about 2 s), which the records do not touch.
    model = torchreal.model.load_model(directory)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(torchreal.model, "load_model", lambda path, **options: model)
        # Warmed up outside the deadline: the first resampling imports scipy.signal and the
        # first classification compiles the exported program (8 s on a loaded machine).
        t = 0.005 * np.arange(2 * NUM_SAMPLES)
        np.save(directory.parent / "warm.npy", np.c_[t, 0.004 * np.sin(2 * np.pi * 1.47 * t)])
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["realize", str(directory.parent / "warm.npy"), "--model", "m"]) == 0
        yield str(directory), model.num_classes


def _number(draw, value):
    """``value`` as a record might print it, the ways a careless writer might too."""
    style = draw(st.sampled_from(["repr", "g", "e", "comma", "underscore", "int"]))
    if style == "repr":
        return repr(value)
    if style == "g":
        return f"{value:.6g}"
    if style == "e":
        return f"{value:.18e}"
    if style == "comma":
        return f"{value:.6g}".replace(".", ",")
    if style == "underscore":
        return f"{value:.6g}".replace(".", "_", 1)
    return str(int(value)) if np.isfinite(value) else repr(value)


@st.composite
def messy_csv(draw):
    rows = draw(
        st.one_of(st.sampled_from([0, 1, 2, 3, 16, 17, 40, 41, 799, 800, 801]), st.integers(0, 900))
    )
    interval = draw(st.one_of(st.sampled_from(INTERVALS), st.floats(1e-6, 100)))
    columns = draw(st.sampled_from([1, 2, 3]))
    values = draw(
        st.one_of(
            st.just(np.sin(np.arange(rows) * 0.3)),
            st.lists(
                st.floats(allow_nan=True, allow_infinity=True), min_size=rows, max_size=rows
            ).map(np.array),
        )
    )
    delimiter = draw(st.sampled_from([",", ", ", " ", "\t", ";"]))
    with np.errstate(all="ignore"):  # inf and nan intervals make nan stamps, as they should
        stamped = draw(st.floats(-1e10, 1e10)) + interval * np.arange(rows)
    lines = []
    for i in range(rows):
        fields = [_number(draw, float(values[i]))]
        if columns >= 2:
            fields.insert(0, _number(draw, float(stamped[i])))
        if columns == 3:
            fields.append("0")
        lines.append(delimiter.join(fields))
    header = draw(st.one_of(st.none(), st.just("time,acceleration"), st.text(max_size=30)))
    if header is not None:
        lines.insert(0, header)
    if lines and draw(st.booleans()):  # a header or a stray line in the middle
        at = draw(st.integers(0, len(lines) - 1))
        lines.insert(at, draw(st.sampled_from(["t,a", "# note", "", "oops", '"1,5"'])))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = end.join(lines) + end
    encoding = draw(st.sampled_from(["utf-8", "utf-8-sig", "utf-16", "utf-16-le", "latin-1"]))
    data = text.encode(encoding, errors="replace")
    mutation = draw(st.sampled_from(["none", "nul", "truncate", "random bytes"]))
    if mutation == "nul" and data:
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at] + b"\x00" + data[at:]
    elif mutation == "truncate" and data:
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif mutation == "random bytes":
        data = draw(st.binary(max_size=2000))
    return "record.csv", data


@st.composite
def messy_npy(draw):
    rows = draw(st.one_of(st.sampled_from([0, 1, 2, 40, 41, 800, 1600]), st.integers(0, 2000)))
    shape = draw(st.sampled_from([(rows,), (rows, 1), (rows, 2), (rows, 3), (), (rows, 2, 1)]))
    dtype = draw(st.sampled_from(["<f8", ">f8", "<f4", "<f2", "<i4", "|u1", "|b1", "<c8"]))
    size = int(np.prod(shape))
    fill = draw(st.sampled_from(["sine", "stamps", "random"]))
    if fill == "sine":
        flat = np.sin(0.3 * np.arange(size))
    elif fill == "stamps":  # time stamps in the first column, at a drawn interval
        interval = draw(st.one_of(st.sampled_from(INTERVALS), st.floats(1e-6, 100)))
        with np.errstate(all="ignore"):
            stamps = interval * np.arange(max(rows, 1))
        flat = np.resize(np.repeat(stamps, 2), size).astype(float)
        flat[1::2] = np.sin(np.arange(flat[1::2].size))
    else:
        flat = np.array(draw(st.lists(st.floats(), min_size=size, max_size=size)), dtype=float)
    with np.errstate(all="ignore"):
        array = flat.reshape(shape).astype(dtype)
    buffer = io.BytesIO()
    np.save(buffer, array)
    data = buffer.getvalue()
    if draw(st.booleans()):  # damaged: cut short or with bytes flipped
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at] if draw(st.booleans()) else data[:at] + b"\xff" + data[at + 1 :]
    return "record.npy", data


@st.composite
def well_formed(draw):
    """A record that must be answered: 800 samples at 0.01 s, or a rate resampled to that."""
    interval, rows = draw(st.sampled_from(VALID_RATES))
    amplitude = draw(st.floats(0.002, 0.006))  # the model's calibrated range of rms
    t = interval * np.arange(rows)
    values = amplitude * np.exp(-0.05 * t) * np.sin(2 * np.pi * 1.47 * t)
    suffix = draw(st.sampled_from(["csv", "npy"]))
    stamped = draw(st.booleans())
    if suffix == "npy":
        buffer = io.BytesIO()
        np.save(buffer, np.c_[t, values] if stamped else values)
        options = [] if stamped or interval == DT else [f"--source-dt={interval!r}"]
        return "record.npy", buffer.getvalue(), options
    delimiter = draw(st.sampled_from([",", " ", "\t", ", "]))
    header = draw(st.sampled_from(["", "time,acceleration\n", "# a comment\n"]))
    end = draw(st.sampled_from(["\n", "\r\n"]))
    rows_text = [
        delimiter.join([repr(float(a)), repr(float(b))]) if stamped else repr(float(b))
        for a, b in zip(t, values, strict=True)
    ]
    text = header + end.join(rows_text) + end
    encoding = draw(st.sampled_from(["utf-8", "utf-8-sig"]))
    options = [] if stamped or interval == DT else [f"--source-dt={interval!r}"]
    return "record.csv", text.encode(encoding), options


def _realize(directory, name, data, options, model):
    """Run the CLI on one record written to ``directory``: exit status, stdout, stderr, peak."""
    path = Path(directory) / name
    path.write_bytes(data)
    out, err = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(HANG_S)
    tracemalloc.start()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["realize", str(path), "--model", model, "--json", *options])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return path, status, out.getvalue(), err.getvalue(), peak


def _check_outcome(path, status, out, err, peak, num_classes):
    assert peak < MAX_TRACED, f"{peak / 2**20:.1f} MiB traced"
    assert "Traceback" not in err + out
    if status == 0:
        result = json.loads(out)
        assert 0 <= result["class_index"] < num_classes
        assert err == ""
        return result
    assert status == 2, (status, err)
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert out == ""
    # The error names the record, but for one about the --source-dt option itself, or the
    # model's refusal of a response read well (realize is given the samples, not the file).
    assert str(path) in err or err.startswith(MODEL_REFUSALS), err
    return None


def _fuzz(model_dir, examples):
    model, num_classes = model_dir
    scratch = Path(tempfile.mkdtemp(prefix="torchreal-fuzz-"))
    source_dts = st.one_of(
        st.just([]),
        st.sampled_from(INTERVALS).map(lambda v: [f"--source-dt={v!r}"]),
    )

    @settings(
        max_examples=examples,
        deadline=DEADLINE_MS,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(record=st.one_of(messy_csv(), messy_npy()), options=source_dts)
    def messy(record, options):
        name, data = record
        _check_outcome(*_realize(scratch, name, data, options, model), num_classes)

    @settings(max_examples=max(examples // 4, 10), deadline=DEADLINE_MS)
    @given(record=well_formed())
    def answered(record):
        name, data, options = record
        path, status, out, err, peak = _realize(scratch, name, data, options, model)
        assert status == 0, err
        _check_outcome(path, status, out, err, peak, num_classes)

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        messy()
        answered()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert growth < MAX_RSS_GROWTH_KIB, f"peak RSS grew by {growth / 2**10:.0f} MiB"


def test_every_record_is_answered_or_refused(model_dir):
    _fuzz(model_dir, examples=50)


@pytest.mark.slow
def test_every_record_is_answered_or_refused_at_length(model_dir):
    _fuzz(model_dir, examples=1000)
