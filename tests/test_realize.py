"""Realizing a measured response: the model directory, realize, the command line."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main
from torchreal.inference import Realization, load_response, realize
from torchreal.model import load_model
from torchreal.patterns import Partition
from torchreal.sim import SpaceStation, StructureDescription

# model.pt is TorchScript as well; torch 2.10+ warns on every jit call.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

DT = 0.01
NUM_SAMPLES = 800  # an 8 s station: enough for the 256-point log-power decay (>= 442 samples)


@pytest.fixture(scope="module")
def station():
    return SpaceStation(duration=NUM_SAMPLES * DT, nthread=2)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    directory = tmp_path_factory.mktemp("model")
    torch.set_num_threads(1)
    description = StructureDescription.station(duration=NUM_SAMPLES * DT)
    designed, classifier, _ = write_model_dir(directory, description)
    calibration = json.loads((directory / "calibration.json").read_text())
    return {
        "dir": directory,
        "partition": designed,
        "classifier": classifier,
        "calibration": calibration,
    }


@pytest.fixture(scope="module")
def centre_responses(model, station):
    """Fresh simulations at the centre of every class, (C, T) float64."""
    centres = np.array([region.centre for region in model["partition"].regions])
    return station.simulate(centres)


def _save_csv(path, columns, header=None):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header or "", comments="")
    return path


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
    # The paper's layers read no knot values (model.regression does: tests/training).
    assert result.estimate is None and "estimate" not in encoded


def test_pure_noise_is_rejected(model):
    noise = 0.005 * np.random.default_rng(3).normal(size=NUM_SAMPLES)
    result = realize(noise, model["dir"])
    assert result.reject
    assert result.distance > result.reject_distance
    # Its probabilities still rank the classes, but a rejected record has no confidence.
    assert result.confidence == 0.0 and result.to_dict()["confidence"] == 0.0
    assert result.probabilities.max() > 0.25


def test_a_record_in_another_unit_is_refused(model, centre_responses):
    response = centre_responses[1]
    # A gain 10 % off is classified (the log-power features shift by 2 log 1.1 = 0.19).
    assert realize(1.1 * response, model["dir"]).class_index >= 0
    assert realize(9.0 * response, model["dir"]).class_index >= 0  # inside the factor 10
    for factor in (1000.0, 1e-3):  # mm/s against m/s, either way
        with pytest.raises(
            ValueError, match=r"more than a factor 10 away, so it is not classified \(another unit"
        ):
            realize(factor * response, model["dir"])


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
    assert (
        "gimbal rate (mrad/s)" in out
        and "lower (N m)" in out
        and "rad/s)" not in out.replace("mrad/s)", "")
    )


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
    assert "has no manifest.json" in capsys.readouterr().err


@pytest.mark.slow  # a fresh interpreter: imports torch again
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


# -- many records -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def records(model, centre_responses, tmp_path_factory):
    """A directory of the class centres' records (csv and npy) and one bad record."""
    directory = tmp_path_factory.mktemp("fleet")
    time = DT * np.arange(NUM_SAMPLES)
    for c, response in enumerate(centre_responses):
        if c % 2:
            np.save(directory / f"record_{c}.npy", response)
        else:
            _save_csv(directory / f"record_{c}.csv", [time, response], header="t,a")
    (directory / "record_9_bad.csv").write_text("0,1\n0.01,nan\n")
    return directory


def _lines(out):
    return [json.loads(line) for line in out.strip().splitlines()]


def test_many_records_give_one_json_line_each_and_a_bad_one_its_error(model, records, capsys):
    argv = ["realize", str(records), "--model", str(model["dir"]), "--json", "--quiet"]
    assert main(argv) == 2  # one record could not be realized
    captured = capsys.readouterr()
    lines = _lines(captured.out)
    names = sorted(p.name for p in records.iterdir())
    assert [Path(line["response"]).name for line in lines] == names  # every record, in order
    good, bad = lines[:-1], lines[-1]
    assert [line["class_index"] for line in good] == list(range(len(good)))
    loaded = load_model(model["dir"])
    for line in good:
        single = realize(line["response"], loaded).to_dict()
        assert line["probabilities"] == single["probabilities"]
    assert "line 2 holds a non-finite value" in bad["error"] and "class_index" not in bad
    assert captured.err.startswith("error: 1 of 5 records")
    # A glob and a list of files name the same records; the summary lines say the same.
    assert main(["realize", str(records / "record_[0-3].*"), "--model", str(model["dir"])]) == 0
    summary = capsys.readouterr().out.strip().splitlines()
    assert len(summary) == 4 and "record_2.csv: class 2 of 4" in summary[2]


def test_many_records_refuse_what_cannot_apply(model, records, tmp_path, capsys):
    pattern = str(tmp_path / "*.csv")
    assert main(["realize", pattern, "--model", str(model["dir"])]) == 2
    assert "no record matches this pattern" in capsys.readouterr().err
    argv = ["realize", str(records), "--model", str(model["dir"]), "--plot", "x.png"]
    assert main(argv) == 2
    assert "--plot draws one record" in capsys.readouterr().err
    assert main(["realize", str(records), "--model", str(model["dir"]), "--jobs", "0"]) == 2
    assert "jobs must be a positive integer" in capsys.readouterr().err


@pytest.mark.slow  # worker processes and a Dask cluster import torch afresh
def test_many_records_on_local_processes_and_a_dask_cluster(model, records, capsys):
    from torchreal.inference.many import find_records, realize_records

    names = find_records([str(records)])
    here = list(realize_records(names, str(model["dir"])))
    on_processes = list(realize_records(names, str(model["dir"]), jobs=2))
    on_cluster = list(realize_records(names, str(model["dir"]), scheduler="local:2"))
    assert on_processes == here and on_cluster == here
    assert "error" in here[-1] and all("error" not in r for r in here[:-1])
    # refine's batches on the workers: the same fits as here.
    options = dict(refine=True, max_simulations=12)
    refined = list(realize_records(names[:2], str(model["dir"]), **options))
    remote = list(realize_records(names[:2], str(model["dir"]), scheduler="local:2", **options))
    drop = ("seconds",)
    for a, b in zip(refined, remote, strict=True):
        assert {k: v for k, v in a["refined"].items() if k not in drop} == {
            k: v for k, v in b["refined"].items() if k not in drop
        }
        assert a["refined"]["simulations"] <= 12


def test_an_existing_file_wins_over_the_pattern_its_name_reads_as(model, records, tmp_path, capsys):
    from torchreal.inference import find_records

    shutil.copy(records / "record_0.csv", tmp_path / "trial[2].csv")
    shutil.copy(records / "record_2.csv", tmp_path / "trial2.csv")
    assert find_records([str(tmp_path / "trial[2].csv")]) == [str(tmp_path / "trial[2].csv")]
    # Realized as the one record it is: class 0, not trial2.csv's class 2.
    single = main(["realize", str(tmp_path / "trial[2].csv"), "--model", str(model["dir"])])
    assert single == 0 and "class: 0 of 4" in capsys.readouterr().out


def test_a_record_that_exhausts_memory_gets_its_line_and_the_rest_go_on(
    model, records, monkeypatch, capsys
):
    from torchreal.inference import many

    real = many.load_record

    def load(name, **kwargs):
        if name.endswith("record_1.npy"):
            raise MemoryError("Unable to allocate 3.2 GiB")
        return real(name, **kwargs)

    monkeypatch.setattr(many, "load_record", load)
    argv = ["realize", str(records), "--model", str(model["dir"]), "--json", "--quiet"]
    assert main(argv) == 2
    lines = {Path(line["response"]).name: line for line in _lines(capsys.readouterr().out)}
    assert len(lines) == 5 and lines["record_1.npy"]["error"].startswith("MemoryError: Unable")
    assert lines["record_2.csv"]["class_index"] == 2 and lines["record_3.npy"]["class_index"] == 3


def test_simulate_refuses_to_write_into_a_model_directory(model, capsys):
    target = model["dir"] / "model.pt2"
    before = target.read_bytes()
    assert main(["simulate", "--model", str(model["dir"]), "--output", str(target)]) == 2
    assert "lies inside the model directory" in capsys.readouterr().err
    assert target.read_bytes() == before


# -- records as measured ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_record(model, tmp_path_factory):
    """Class 1's experiment run 4 s longer, after 1.5 s of rest on a sensor offset, stamped."""
    theta = model["partition"].regions[1].centre
    longer = SpaceStation(duration=NUM_SAMPLES * DT + 4.0, nthread=2).simulate(theta)
    offset = 0.5 * np.abs(longer).max()
    values = np.concatenate([np.zeros(150), longer]) + offset
    path = tmp_path_factory.mktemp("measured") / "long.csv"
    _save_csv(path, [100.0 + DT * np.arange(values.size), values], header="t,a")
    return {"path": path, "offset": offset, "theta": theta}


def test_realize_trims_a_longer_record_from_its_release(model, long_record, station):
    direct = realize(station.simulate(long_record["theta"]), model["dir"])
    found = realize(long_record["path"], model["dir"], detrend="offset")
    assert found.class_index == direct.class_index == 1
    np.testing.assert_allclose(found.probabilities, direct.probabilities, atol=1e-6)
    record = found.record
    assert record is not None and record.release == "found"
    assert record.start == pytest.approx(101.5) and record.trimmed_before == pytest.approx(1.5)
    assert record.offset_removed == pytest.approx(long_record["offset"])
    assert found.to_dict()["record"]["trimmed_after"] == pytest.approx(4.0)
    given = realize(long_record["path"], model["dir"], start=101.5, detrend="offset")
    np.testing.assert_array_equal(given.probabilities, found.probabilities)
    # An array longer than the model's record is trimmed too; a record of the model's length
    # realized as before carries no record.
    padded = realize(np.r_[station.simulate(long_record["theta"]), np.zeros(50)], model["dir"])
    assert padded.class_index == 1 and padded.record.trimmed_after == pytest.approx(0.5)
    assert direct.record is None and "record" not in direct.to_dict()


def test_a_record_from_a_file_that_fails_is_named(model, long_record, tmp_path):
    path = _save_csv(tmp_path / "milli.csv", [np.full(NUM_SAMPLES, 1e9)])
    with pytest.raises(ValueError, match=r"^.*milli.csv: response has rms 1e\+09"):
        realize(path, model["dir"])
    with pytest.raises(ValueError, match=r"long.csv: expected a record of 800 samples .* from"):
        realize(long_record["path"], model["dir"], start=101.5, stop=105.0)


def test_cli_start_and_detrend_are_reported(model, long_record, capsys):
    argv = ["realize", str(long_record["path"]), "--model", str(model["dir"])]
    assert main([*argv, "--start", "101.5", "--detrend", "offset", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["class_index"] == 1
    assert result["record"]["release"] == "given" and result["record"]["trimmed"] is True
    assert result["record"]["offset_removed"] == pytest.approx(long_record["offset"])
    assert main([*argv, "--detrend", "linear"]) == 0
    out = capsys.readouterr().out
    assert "release at 101.5 s (found)" in out and "offset removed" in out
    assert "drift removed" in out and "fitted before the release" in out
    assert main([*argv, "--stop", "104"]) == 2
    assert "expected a record of 800 samples" in capsys.readouterr().err
