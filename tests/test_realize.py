"""Realizing a measured response: reading records, resampling, the model directory, the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main
from torchreal.nn import fit_classifier
from torchreal.patterns import Partition, dichotomy
from torchreal.realize import Realization, load_model, load_response, realize
from torchreal.records import resample_response, sampling_interval
from torchreal.report import calibrate
from torchreal.sim import SpaceStation

# The model directory's format is TorchScript by design; torch 2.10+ warns on every jit call.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

DT = 0.01
NUM_SAMPLES = 800  # an 8 s station: enough for the 256-point log-power decay (>= 442 samples)


def _write_model_dir(directory: Path, station: SpaceStation) -> dict:
    """A real model directory, as the training job writes it, from a small dichotomy."""
    partition = dichotomy(
        station.parameter_space, station.simulate, samples_per_region=16, max_regions=4, seed=0
    )
    x = torch.from_numpy(partition.responses).float()
    labels = torch.from_numpy(partition.labels)
    classifier = fit_classifier(x, labels, exemplars_per_class=1, shrinkage=1e-2, noise=0.0)
    torch.jit.save(torch.jit.script(classifier), str(directory / "model.pt"))
    partition.save(directory / "partition.json")
    calibration = {
        "dt": DT,
        "num_samples": NUM_SAMPLES,
        "num_classes": partition.num_classes,
        **calibrate(classifier, x, labels),  # as the training job calibrates
    }
    (directory / "calibration.json").write_text(json.dumps(calibration))
    return {"partition": partition, "classifier": classifier, "calibration": calibration}


@pytest.fixture(scope="module")
def station():
    return SpaceStation(duration=NUM_SAMPLES * DT, nthread=2)


@pytest.fixture(scope="module")
def model(tmp_path_factory, station):
    directory = tmp_path_factory.mktemp("model")
    torch.set_num_threads(1)
    return {"dir": directory, **_write_model_dir(directory, station)}


@pytest.fixture(scope="module")
def centre_responses(model, station):
    """Fresh simulations at the centre of every class, (C, T) float64."""
    centres = np.array([region.centre for region in model["partition"].regions])
    return station.simulate(centres)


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


def test_load_rejects_pickled_npy(tmp_path):
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="not a plain numeric"):
        load_response(tmp_path / "objects.npy")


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


# -- realize ------------------------------------------------------------------------------------


def test_realize_class_centres_and_training_responses(model, centre_responses):
    partition = model["partition"]
    for c, response in enumerate(centre_responses):
        result = realize(response, model["dir"])
        assert isinstance(result, Realization)
        assert result.class_index == c
        region = partition.regions[c]
        np.testing.assert_array_equal(result.lower, region.lower)
        np.testing.assert_array_equal(result.upper, region.upper)
        np.testing.assert_array_equal(result.knots, partition.space.knots)
        assert not result.reject
    # On the training responses realize agrees with the model itself, one at a time.
    loaded = load_model(model["dir"])
    x = torch.from_numpy(partition.responses).float()
    expected = model["classifier"](x)
    for i in range(0, x.shape[0], 7):
        assert realize(partition.responses[i], loaded).class_index == int(expected[i])


def test_realization_scores_probabilities_and_distance(model, centre_responses):
    result = realize(centre_responses[1], model["dir"])
    classifier = model["classifier"]
    x = torch.from_numpy(centre_responses[1]).float()[None]
    scores = classifier.scores(x)[0].double().detach()
    np.testing.assert_allclose(result.scores, scores.numpy(), rtol=1e-6)
    temperature = model["calibration"]["temperature"]
    probabilities = np.exp(result.scores / temperature - (result.scores / temperature).max())
    probabilities /= probabilities.sum()
    np.testing.assert_allclose(result.probabilities, probabilities, rtol=1e-9)
    assert result.confidence == pytest.approx(probabilities.max())
    assert result.probabilities.argmax() == result.class_index
    y = classifier.embed(x).double().detach().numpy()[0]
    q = classifier.similarity.exemplars.double().detach().numpy()
    assert result.distance == pytest.approx(np.linalg.norm(q - y, axis=1).min(), rel=1e-6)
    encoded = json.loads(json.dumps(result.to_dict()))
    assert encoded["class_index"] == 1 and len(encoded["probabilities"]) == 4


def test_pure_noise_is_rejected(model):
    noise = 0.005 * np.random.default_rng(3).normal(size=NUM_SAMPLES)
    result = realize(noise, model["dir"])
    assert result.reject
    assert result.distance > result.reject_distance


def test_realize_a_csv_at_twice_the_rate(model, station, tmp_path):
    region = model["partition"].regions[2]
    theta = region.centre
    fine = SpaceStation(duration=NUM_SAMPLES * DT, dt=0.005, nthread=2)
    response = fine.simulate(theta)
    assert response.shape == (2 * NUM_SAMPLES,)
    path = _save_csv(tmp_path / "fine.csv", [fine.time, response], header="time,accel")
    from_file = realize(path, model["dir"])
    direct = realize(station.simulate(theta), model["dir"])
    assert from_file.class_index == direct.class_index == 2
    np.testing.assert_allclose(from_file.probabilities, direct.probabilities, atol=0.05)
    resampled = load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    peak = np.abs(station.simulate(theta)).max()
    # The same experiment simulated at 0.005 s and resampled: the slew's controls are held per
    # sample interval, so the two simulations differ a little (measured: 2.9 % of the peak).
    assert np.abs(resampled - station.simulate(theta))[40:-40].max() < 0.05 * peak


def test_realize_checks_the_response_array(model):
    with pytest.raises(ValueError, match=r"shape \(800,\).*received shape \(799,\)"):
        realize(np.ones(799), model["dir"])
    bad = np.ones(NUM_SAMPLES)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        realize(bad, model["dir"])


def test_model_directory_errors(model, tmp_path):
    with pytest.raises(FileNotFoundError, match="no model directory"):
        load_model(tmp_path / "absent")
    for missing in ("model.pt", "partition.json", "calibration.json"):
        directory = tmp_path / f"without_{missing}"
        directory.mkdir()
        for name in ("model.pt", "partition.json", "partition.npz", "calibration.json"):
            if name != missing:
                (directory / name).write_bytes((model["dir"] / name).read_bytes())
        with pytest.raises(FileNotFoundError, match=f"has no {missing}"):
            load_model(directory)
    directory = tmp_path / "inconsistent"
    directory.mkdir()
    for name in ("model.pt", "partition.json", "partition.npz"):
        (directory / name).write_bytes((model["dir"] / name).read_bytes())
    (directory / "calibration.json").write_text(
        json.dumps({**model["calibration"], "num_classes": 7})
    )
    with pytest.raises(ValueError, match="disagree on the number of classes"):
        load_model(directory)
    (directory / "calibration.json").write_text(json.dumps({"dt": 0.01}))
    with pytest.raises(ValueError, match="malformed calibration"):
        load_model(directory)
    (directory / "calibration.json").write_text(json.dumps(model["calibration"]))
    (directory / "model.pt").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a TorchScript model"):
        load_model(directory)


def test_saved_partition_loads(model):
    loaded = Partition.load(model["dir"] / "partition.json")
    assert loaded.num_classes == model["partition"].num_classes


# -- the command line ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def response_csv(model, centre_responses, tmp_path_factory):
    path = tmp_path_factory.mktemp("records") / "response.csv"
    return _save_csv(path, [DT * np.arange(NUM_SAMPLES), centre_responses[3]], header="t,a")


def test_cli_prints_a_summary(model, response_csv, capsys):
    assert main(["realize", str(response_csv), "--model", str(model["dir"])]) == 0
    out = capsys.readouterr().out
    assert "class: 3 of 4" in out
    assert "verdict: accepted" in out
    assert "damping band at the knots" in out


def test_cli_json_and_plot(model, response_csv, tmp_path, capsys):
    png = tmp_path / "figures" / "realization.png"
    argv = [
        "realize",
        str(response_csv),
        "--model",
        str(model["dir"]),
        "--json",
        "--plot",
        str(png),
    ]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["class_index"] == 3 and result["reject"] is False
    assert result["plot"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("content", "message"),
    [("0,1\n0.01,nan\n", "line 2 holds a non-finite value"), ("1\n2\n", "expected a record")],
)
def test_cli_bad_input_exits_2_without_traceback(model, tmp_path, capsys, content, message):
    (tmp_path / "bad.csv").write_text(content)
    assert main(["realize", str(tmp_path / "bad.csv"), "--model", str(model["dir"])]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err
    assert "Traceback" not in err
    assert main(["realize", str(tmp_path / "bad.csv"), "--model", str(tmp_path)]) == 2
    assert "has no model.pt" in capsys.readouterr().err


def test_cli_as_a_module_process(model, response_csv):
    # The console script calls main(); ``python -m torchreal.cli`` runs the same function.
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "torchreal.cli",
            "realize",
            "missing.npy",
            "--model",
            str(model["dir"]),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.returncode == 2
    assert done.stderr.startswith("error: no response file") and "Traceback" not in done.stderr
