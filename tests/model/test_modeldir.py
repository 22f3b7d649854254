"""The model directory: written whole, verified whole on load, portable, never unpickled."""

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tests._models import STATION_SAMPLES, reseal
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.inference import realize
from torchreal.model import REQUIRED, Calibration, ModelDirectoryError, load_model, save_model
from torchreal.model.manifest import EMULATOR
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

NUM_SAMPLES = STATION_SAMPLES


def edit_json(directory: Path, name: str, change) -> None:
    path = directory / name
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    reseal(directory, name)


def test_the_directory_holds_the_classes_not_the_training_data(written):
    directory = written["dir"]
    names = sorted(p.name for p in directory.iterdir())
    assert names == sorted([*REQUIRED, EMULATOR, "manifest.json"])
    assert (directory / "partition.json").stat().st_size < 8_000
    # The emulator keeps the responses' principal components, not the responses: at most 96
    # of them, fewer where fewer hold all but 1e-7 of their variance.
    emulator = np.load(directory / EMULATOR, allow_pickle=False)
    rank = emulator["basis"].shape[0]
    assert emulator["components"].shape == (64, rank) and rank < 64
    total = sum(p.stat().st_size for p in directory.iterdir() if p.name != EMULATOR)
    assert total < 1_000_000  # the dichotomy's 64 x 800 responses alone would be 410 kB
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["num_samples"] == NUM_SAMPLES and manifest["num_classes"] == 4
    assert manifest["structure_fingerprint"] == written["structure"].fingerprint


def test_load_answers_as_the_classifier(written):
    model = load_model(written["dir"])
    x = torch.from_numpy(written["designed"].responses).float()
    classifier = written["classifier"]
    with torch.no_grad():
        assert torch.equal(model.program(x), classifier(x))
        scores, embedded = model.scores_program(x)
        torch.testing.assert_close(scores, classifier.scores(x))
        torch.testing.assert_close(embedded, classifier.embed(x))
        scripted = torch.jit.load(str(written["dir"] / "model.pt"))
        assert torch.equal(scripted(x), classifier(x))
    assert model.partition.to_dict() == written["designed"].partition.to_dict()


@pytest.mark.slow  # a fresh interpreter: imports torch again
def test_a_copied_directory_works_elsewhere_with_no_cache(written, tmp_path):
    moved = Path(shutil.copytree(written["dir"], tmp_path / "elsewhere" / "model"))
    shutil.rmtree(written["dir"].parent / "cache", ignore_errors=True)
    theta = written["designed"].regions[2].centre
    structure = load_model(moved).build_structure(nthread=1)
    response = structure.simulate(theta)
    np.testing.assert_array_equal(response, written["structure"].simulate(theta))
    record = tmp_path / "record.csv"
    np.savetxt(record, np.c_[0.01 * np.arange(NUM_SAMPLES), response], delimiter=",")
    workdir = tmp_path / "somewhere_else"
    workdir.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    done = subprocess.run(
        [sys.executable, "-m", "torchreal.cli", "realize", str(record), "--model", str(moved)]
        + ["--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=workdir,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["class_index"] == 2
    assert not any(workdir.iterdir())  # it wrote nothing where it ran


@pytest.mark.parametrize("name", [*REQUIRED, EMULATOR])
def test_every_file_is_checked(copy, name):
    path = copy / name
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ModelDirectoryError, match=f"{name}: its SHA-256 does not match"):
        load_model(copy)
    path.write_bytes(bytes(data[: len(data) // 2]))
    with pytest.raises(ModelDirectoryError, match=f"{name}: .* bytes, the manifest says"):
        load_model(copy)
    path.unlink()
    with pytest.raises(ModelDirectoryError, match=f"{name}: missing"):
        load_model(copy)


def test_the_manifest_is_checked(copy, tmp_path):
    manifest = json.loads((copy / "manifest.json").read_text())
    for change, message in [
        (lambda m: m.__setitem__("format", "torchreal.model/0"), "field format"),
        (lambda m: m.__setitem__("num_samples", "800"), "field num_samples must be int"),
        (lambda m: m["files"].pop("partition.json"), "does not list partition.json"),
        (lambda m: m.__setitem__("num_samples", 700), "field num_samples is 800, the manifest"),
        (lambda m: m.__setitem__("dt", 0.02), "field dt is 0.01, the manifest says 0.02"),
    ]:
        edited = json.loads(json.dumps(manifest))
        change(edited)
        (copy / "manifest.json").write_text(json.dumps(edited))
        with pytest.raises(ModelDirectoryError, match=message):
            load_model(copy)
    (copy / "manifest.json").unlink()
    with pytest.raises(FileNotFoundError, match="has no manifest.json"):
        load_model(copy)
    with pytest.raises(FileNotFoundError, match="no model directory"):
        load_model(tmp_path / "absent")


@pytest.mark.parametrize(
    ("name", "change", "message"),
    [
        ("calibration.json", lambda c: c.__setitem__("num_samples", 700), "num_samples is 700"),
        ("calibration.json", lambda c: c.__setitem__("dt", 0.02), "calibration.json: field dt"),
        ("calibration.json", lambda c: c.pop("reject_distance"), "missing field reject_dist"),
        ("calibration.json", lambda c: c.__setitem__("temperature", -1), "field temperature"),
        ("calibration.json", lambda c: c.__setitem__("num_samples", 800.7), "must be an integer"),
        ("calibration.json", lambda c: c.__setitem__("dt", "0.01"), "field dt must be a number"),
        ("structure.json", lambda s: s["options"].__setitem__("duration", 5.0), "duration"),
        ("structure.json", lambda s: s.__setitem__("mjcf", "<mujoco/>"), "MJCF text does not"),
        ("structure.json", lambda s: s["options"].__setitem__("bogus", 1), "unknown key 'bog"),
        ("partition.json", lambda p: p.__setitem__("sha256", "0"), "partition.json: the par"),
    ],
)
def test_resealed_files_must_still_agree(copy, name, change, message):
    edit_json(copy, name, change)
    with pytest.raises(ModelDirectoryError, match=message):
        load_model(copy)


def _rewrite_archive(path: Path, edit) -> None:
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    edit(entries)
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def _pickled_weight(entries):
    name = next(n for n in entries if n.endswith("model_weights_config.json"))
    config = json.loads(entries[name])
    first = next(iter(config["config"].values()))
    first["use_pickle"] = True
    entries[name] = json.dumps(config).encode()


def _extra_entry(entries):
    root = next(iter(entries)).split("/")[0]
    entries[f"{root}/data/constants/custom_obj_0"] = b"\x80\x04N."


@pytest.mark.parametrize(
    ("edit", "message"),
    [(_pickled_weight, "stored pickled; not loaded"), (_extra_entry, "unexpected archive entry")],
)
def test_a_program_that_would_be_unpickled_is_not_loaded(copy, monkeypatch, edit, message):
    _rewrite_archive(copy / "model.pt2", edit)
    reseal(copy, "model.pt2")

    def refuse(*args, **kwargs):
        raise AssertionError("torch.export.load was called on an archive that pickles")

    monkeypatch.setattr(torch.export, "load", refuse)
    with pytest.raises(ModelDirectoryError, match=message):
        load_model(copy)


def test_wrong_length_is_refused_in_every_form(written):
    short = torch.zeros(2, NUM_SAMPLES - 100)
    model = load_model(written["dir"])
    scripted = torch.jit.load(str(written["dir"] / "model.pt"))
    for method in (
        written["classifier"],
        written["classifier"].scores,
        written["classifier"].embed,
    ):
        with pytest.raises(ValueError, match="must have 800 samples every 0.01 s"):
            method(short)
    for method in (scripted, scripted.scores, scripted.embed):
        with pytest.raises(torch.jit.Error, match="must have 800 samples every 0.01 s"):
            method(short)
    for program in (model.program, model.scores_program):
        with pytest.raises(RuntimeError, match=r"shape\[1\] to be equal to 800, but got 700"):
            program(short)
    with pytest.raises(ValueError, match=r"shape \(800,\)"):
        realize(np.zeros(NUM_SAMPLES - 100), model)


def test_wrong_dtype_is_refused_with_a_sentence(written):
    x = torch.zeros(2, NUM_SAMPLES, dtype=torch.float64)
    model = load_model(written["dir"])
    with pytest.raises(TypeError, match="must have dtype torch.float32.*received torch.float64"):
        written["classifier"](x)
    with pytest.raises(torch.jit.Error, match="must have dtype torch.float32"):
        torch.jit.load(str(written["dir"] / "model.pt"))(x)
    with pytest.raises(RuntimeError, match="Tensor dtype mismatch"):
        model.program(x)


@pytest.mark.parametrize(
    ("scale", "message"), [(1e200, "1e\\+18"), (1e6, "rms .* calibrated"), (0.0, "rms 0")]
)
def test_absurd_records_are_refused_through_the_cli(written, tmp_path, capsys, scale, message):
    response = scale * written["designed"].responses[0]
    np.save(tmp_path / "record.npy", response)
    assert cli(["realize", str(tmp_path / "record.npy"), "--model", str(written["dir"])]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    assert re.search(message, err), err


def test_a_damaged_directory_through_the_cli(copy, tmp_path, capsys):
    np.save(tmp_path / "record.npy", np.ones(NUM_SAMPLES) * 1e-3)
    (copy / "partition.json").write_text("{}")
    assert cli(["realize", str(tmp_path / "record.npy"), "--model", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: partition.json:") and "Traceback" not in err


def test_save_refuses_parts_that_disagree(written, tmp_path):
    designed, classifier = written["designed"], written["classifier"]
    calibration = Calibration(dt=0.01, num_samples=700, reject_distance=1.0, num_classes=4)
    with pytest.raises(ValueError, match="calibration.num_samples is 700"):
        save_model(
            tmp_path / "bad",
            classifier,
            partition=designed.partition,
            calibration=calibration,
            structure=StructureDescription.station(duration=8.0),
            fingerprint=written["structure"].fingerprint,
        )


# -- the emulator -------------------------------------------------------------------------------


def _forge_emulator(directory: Path, **arrays) -> None:
    """Replace emulator.npz with ``arrays`` and reseal the manifest, as a forger would."""
    path = directory / EMULATOR
    kept = dict(np.load(path, allow_pickle=False))
    with open(path, "wb") as file:
        np.savez(file, **{**kept, **arrays})
    reseal(directory, EMULATOR)


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"extra": np.zeros(3)}, "holds .*'extra'.*, expected"),
        ({"mean": np.zeros(799)}, r"mean has shape \[799\], expected \[800\]"),
        ({"patterns": np.zeros((64, 3))}, r"patterns has shape \[64, 3\], expected \[64, 4\]"),
        ({"mean": np.full(800, np.nan)}, "mean must be finite float64"),
        ({"basis": np.array([[object()]], dtype=object)}, "not a readable .npz of arrays"),
    ],
)
def test_a_forged_emulator_is_refused_by_name(copy, arrays, message):
    _forge_emulator(copy, **arrays)
    with pytest.raises(ModelDirectoryError, match=f"{EMULATOR}: {message}"):
        load_model(copy)


def test_realize_decides_by_the_emulator_on_request(written, tmp_path, capsys):
    model = load_model(written["dir"])
    designed = written["designed"]
    structure = written["structure"]
    centres = np.stack([region.centre for region in designed.regions])
    for c, response in enumerate(structure.simulate(centres)):
        plain = realize(response, model)
        assert plain.emulated_class is None and "emulated" not in plain.to_dict()
        realization = realize(response, model, emulated=True)
        assert realization.emulated_class == c
        assert realization.emulated_probabilities.sum() == pytest.approx(1.0)
        assert realization.class_index == plain.class_index  # the classifier's own, as before
    record = tmp_path / "record.npy"
    np.save(record, structure.simulate(centres[1]))
    argv = ["realize", str(record), "--model", str(written["dir"]), "--emulated"]
    assert cli([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["emulated"]["class_index"] == 1
    assert cli(argv) == 0
    assert "emulated decision: class 1 (probability" in capsys.readouterr().out


def test_many_records_are_decided_by_the_emulator_on_request(written, tmp_path, capsys):
    from torchreal.inference import find_records, realize_records

    model = load_model(written["dir"])
    centres = np.stack([region.centre for region in written["designed"].regions])
    folder = tmp_path / "records"
    folder.mkdir()
    for c, response in enumerate(written["structure"].simulate(centres[:3])):
        np.save(folder / f"record_{c}.npy", response)
    names = find_records([str(folder)])
    lines = list(realize_records(names, str(written["dir"]), emulated=True))
    for c, (name, line) in enumerate(zip(names, lines, strict=True)):
        single = realize(name, model, emulated=True).to_dict()
        assert line["emulated"] == single["emulated"] and line["emulated"]["class_index"] == c
    plain = list(realize_records(names, str(written["dir"])))
    assert all("emulated" not in line for line in plain)
    argv = ["realize", str(folder), "--model", str(written["dir"]), "--emulated", "--quiet"]
    assert cli([*argv, "--json"]) == 0
    printed = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["emulated"]["class_index"] for line in printed] == [0, 1, 2]
    assert cli(argv) == 0
    assert capsys.readouterr().out.splitlines()[2].endswith("; emulated class 2")


def test_a_model_without_an_emulator_says_so(written, copy, tmp_path, capsys):
    (copy / EMULATOR).unlink()
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["files"][EMULATOR]  # a directory written before the emulator
    (copy / "manifest.json").write_text(json.dumps(manifest))
    model = load_model(copy)
    assert model.emulator is None
    response = written["designed"].responses[0]
    with pytest.raises(ValueError, match="holds no emulator.npz .* train it again"):
        realize(response, model, emulated=True)
    assert realize(response, model).class_index == written["designed"].labels[0]
    np.save(tmp_path / "record.npy", response)
    assert cli(["realize", str(tmp_path / "record.npy"), "--model", str(copy), "--emulated"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "holds no emulator.npz" in err and "Traceback" not in err
    # Many records: refused once, before any record is realized.
    many = ["realize", str(tmp_path / "*.npy"), "--model", str(copy), "--emulated", "--json"]
    assert cli(many) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("error: ")
    assert "holds no emulator.npz" in captured.err and "Traceback" not in captured.err
