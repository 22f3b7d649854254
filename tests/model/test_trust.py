"""A model directory as a trust boundary: it reads nothing outside itself, every JSON file is
bounded, the two programs are one classifier, a model can be pinned by its digest, and a save
over an existing directory replaces it whole or not at all."""

import contextlib
import copy as copying
import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tests._models import STATION_SAMPLES, reseal
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.model import ModelDirectoryError, archive, load_model
from torchreal.model import save as saving
from torchreal.model.archive import ScoresAndFeatures, export_program
from torchreal.patterns import Partition

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

NUM_SAMPLES = STATION_SAMPLES


def write_resealed(directory: Path, name: str, text: str) -> None:
    (directory / name).write_text(text)
    reseal(directory, name)


def set_mjcf(directory: Path, text: str) -> None:
    """Replace structure.json's MJCF text, its own SHA-256 and the manifest's kept consistent."""
    data = json.loads((directory / "structure.json").read_text())
    data["mjcf"], data["mjcf_sha256"] = text, hashlib.sha256(text.encode()).hexdigest()
    write_resealed(directory, "structure.json", json.dumps(data))


def with_element(mjcf: str, element: str) -> str:
    """``mjcf`` with ``element`` as the first child of its <mujoco> root."""
    return re.sub(r"(<mujoco\b[^>]*>)", lambda m: m.group(1) + element, mjcf, count=1)


# -- reads nothing outside itself ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("mjcf", "message"),
    [
        ("/etc/hostname", "must hold MJCF text, not a file name"),
        ("model.xml", "must hold MJCF text, not a file name"),
        ("<robot/>", "must be a <mujoco> document"),
    ],
)
def test_an_mjcf_field_that_is_not_mjcf_text_is_refused(copy, mjcf, message):
    set_mjcf(copy, mjcf)
    with pytest.raises(ModelDirectoryError, match=f"structure.json: field mjcf {message}"):
        load_model(copy)


@pytest.mark.parametrize(
    ("element", "message"),
    [
        ('<include file="/etc/passwd"/>', "an <include>"),
        ('<compiler meshdir="/etc"/>', "<compiler meshdir='/etc'>"),
        ('<compiler texturedir="textures"/>', "<compiler texturedir="),
        ('<compiler assetdir="/tmp"/>', "<compiler assetdir="),
        ('<asset><mesh name="m" file="/abs/part.stl"/></asset>', "<mesh file='/abs/part.stl'>"),
        ('<asset><texture name="t" type="cube" fileright="r.png"/></asset>', "fileright="),
        ('<asset><hfield name="h" file="h.png"/></asset>', "<hfield file="),
        # MuJoCo reads names as written, ElementTree would see {urn:x}compiler, {urn:x}file
        ('<compiler xmlns="urn:x" meshdir="/etc"/>', "<compiler> uses an XML namespace"),
        ('<m:compiler xmlns:m="urn:x" meshdir="/etc"/>', "<m:compiler> uses an XML namespace"),
        ('<asset><mesh xmlns:a="urn:x" a:file="/abs/part.stl"/></asset>', "an XML namespace"),
        ('<include xmlns="urn:x" file="/etc/passwd"/>', "<include> uses an XML namespace"),
    ],
)
def test_mjcf_that_names_a_file_is_refused_at_load(copy, element, message):
    mjcf = json.loads((copy / "structure.json").read_text())["mjcf"]
    set_mjcf(copy, with_element(mjcf, element))
    with pytest.raises(ModelDirectoryError, match=re.escape(message)) as raised:
        load_model(copy)
    assert str(raised.value).startswith("structure.json: ")


@pytest.mark.parametrize(
    "declaration", ['<!DOCTYPE m [<!ENTITY e "x">]>\n', '<?xml version="1.0"?><!DOCTYPE  m>']
)
def test_a_document_type_declaration_is_refused(copy, declaration):
    mjcf = json.loads((copy / "structure.json").read_text())["mjcf"]
    set_mjcf(copy, declaration + mjcf)
    with pytest.raises(ModelDirectoryError, match="document type declaration"):
        load_model(copy)


# -- each file read once: what is checked is what is used -----------------------------------------


@pytest.mark.parametrize(
    "name", ["partition.json", "calibration.json", "structure.json", "model.pt2"]
)
def test_a_file_replaced_once_its_checksum_is_computed_is_not_used(
    copy, written, monkeypatch, name
):
    # The moment the loader has the file's SHA-256, the file is overwritten (same size, other
    # bytes): a loader that reads it again to parse it would use what it never checked.
    path = copy / name
    original = path.read_bytes()
    checked = hashlib.sha256(original).hexdigest()
    sha256 = hashlib.sha256

    class Replacing:
        def __init__(self, data=b"", **options):
            self._hash = sha256(data, **options)

        def update(self, data):
            self._hash.update(data)

        def digest(self):
            return self._hash.digest()

        def hexdigest(self):
            value = self._hash.hexdigest()
            if value == checked:
                path.write_bytes(b"\0" * len(original))
            return value

    monkeypatch.setattr(hashlib, "sha256", Replacing)
    model = load_model(copy)
    monkeypatch.undo()
    assert path.read_bytes() != original  # it was replaced, after its check
    reference = load_model(written["dir"])
    assert model.digest == reference.digest
    assert model.calibration == reference.calibration
    assert model.partition.to_json() == reference.partition.to_json()
    assert model.structure.mjcf == reference.structure.mjcf


# -- program archives bounded before decompressing -----------------------------------------------


def _with_entry(path: Path, entry: str, mebibytes: int, *, force_zip64: bool = True) -> None:
    """Add ``entry`` (``mebibytes`` MiB of zeros, deflated) to the zip file at ``path``."""
    chunk = b"\0" * (1 << 20)
    with zipfile.ZipFile(path, "a") as out:
        prefix = out.namelist()[0].split("/")[0]
        info = zipfile.ZipInfo(f"{prefix}/{entry}")
        info.compress_type = zipfile.ZIP_DEFLATED
        with out.open(info, "w", force_zip64=force_zip64) as file:
            for _ in range(mebibytes):
                file.write(chunk)


def test_a_zip_bomb_in_a_program_is_refused_before_it_is_decompressed(copy):
    # 300 MiB of zeros in about 300 KB: refused on its header, naming the entry and the bound.
    _with_entry(copy / "model.pt2", "data/weights/weight_99", 300)
    assert (copy / "model.pt2").stat().st_size < 4 << 20
    reseal(copy, "model.pt2")
    with pytest.raises(
        ModelDirectoryError,
        match=r"model.pt2: archive entry '[^']*/data/weights/weight_99' declares 314572800 bytes "
        r"uncompressed, more than the 268435456 an entry may hold",
    ):
        load_model(copy)


def test_an_archive_whose_entries_add_up_past_the_bound_is_refused(copy, monkeypatch):
    monkeypatch.setattr(archive, "MAX_ENTRY_BYTES", 3 << 20)
    monkeypatch.setattr(archive, "MAX_ARCHIVE_BYTES", 5 << 20)
    for index in (98, 99):
        _with_entry(copy / "model.pt2", f"data/weights/weight_{index}", 3)
    with pytest.raises(ModelDirectoryError, match="more than the 5242880 an archive may hold"):
        archive.check_archive(copy / "model.pt2")


def test_an_entry_whose_header_understates_its_size_is_refused(copy):
    # The headers say 1 KiB; the deflated stream holds 8 MiB: reading stops at the headers'
    # size and the entry is refused as damaged, naming it, not decompressed whole.
    path = copy / "model.pt2"
    _with_entry(path, "data/weights/weight_99", 8, force_zip64=False)
    data = bytearray(path.read_bytes())
    name = next(n for n in zipfile.ZipFile(path).namelist() if n.endswith("weight_99")).encode()
    patched = 0
    for at in (m.start() for m in re.finditer(re.escape(name), bytes(data))):
        for signature, header, size_at in ((b"PK\x01\x02", 46, 24), (b"PK\x03\x04", 30, 22)):
            if data[at - header : at - header + 4] == signature:
                data[at - header + size_at : at - header + size_at + 4] = struct.pack("<I", 1024)
                patched += 1
    assert patched == 2  # the central directory's header and the entry's own
    path.write_bytes(bytes(data))
    assert zipfile.ZipFile(path).getinfo(name.decode()).file_size == 1024
    with pytest.raises(ModelDirectoryError, match=r"archive entry '[^']*weight_99' is damaged"):
        archive.check_archive(path)


@pytest.mark.parametrize("name", ["partition.json", "model.pt2", "manifest.json"])
def test_a_symbolic_link_in_the_directory_is_refused(copy, tmp_path, name):
    # The link's target is the very file, so sizes and checksums all still match.
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.move(copy / name, outside / name)
    (copy / name).symlink_to(outside / name)
    with pytest.raises(ModelDirectoryError, match=f"{re.escape(name)}: a symbolic link"):
        load_model(copy)


# -- bounded JSON --------------------------------------------------------------------------------


def test_deeply_nested_json_is_refused_by_name(copy):
    write_resealed(copy, "calibration.json", "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ModelDirectoryError, match="calibration.json: .*nested deeper than 64"):
        load_model(copy)


def test_json_strings_do_not_count_as_nesting(copy):
    # Brackets inside a string are text: the partition's info may hold any.
    data = json.loads((copy / "calibration.json").read_text())
    write_resealed(copy, "calibration.json", json.dumps(data | {"note": "[[[{{{" * 1000}))
    assert load_model(copy).calibration == load_model(copy).calibration


def test_a_huge_json_file_is_refused_unread(copy):
    write_resealed(copy, "structure.json", " " * (16 << 20) + "{}")
    with pytest.raises(ModelDirectoryError, match="structure.json: larger than 16777216 bytes"):
        load_model(copy)


@pytest.mark.parametrize("constant", ["Infinity", "-Infinity", "NaN"])
@pytest.mark.parametrize("name", ["calibration.json", "manifest.json"])
def test_nan_and_infinity_are_refused_in_every_json_file(copy, name, constant):
    data = (copy / name).read_text()
    edited = re.sub(r'"dt": [0-9.e-]+', f'"dt": {constant}', data, count=1)
    assert edited != data
    if name == "manifest.json":
        (copy / name).write_text(edited)
    else:
        write_resealed(copy, name, edited)
    with pytest.raises(ModelDirectoryError, match=f"{name}: .*constant {constant} is not a JSON"):
        load_model(copy)


def test_partition_json_with_nan_is_refused(copy):
    text = (copy / "partition.json").read_text()
    edited = re.sub(r'"threshold": [0-9.e-]+', '"threshold": NaN', text)
    assert edited != text
    write_resealed(copy, "partition.json", edited)
    with pytest.raises(ModelDirectoryError, match="partition.json: .*constant NaN"):
        load_model(copy)


def test_no_written_json_holds_a_non_finite_constant(written):
    # The writers put null where a value is infinite (never reject) or absent (no threshold).
    constants: list[str] = []
    for path in Path(written["dir"]).glob("*.json"):
        json.loads(path.read_text(), parse_constant=constants.append)
    assert constants == []
    partition = dataclasses.replace(load_model(written["dir"]).partition, threshold=math.nan)
    text = partition.to_json()
    assert '"threshold": null' in text
    assert math.isnan(Partition.from_json(text).threshold)


# -- the two programs are one classifier ---------------------------------------------------------


def test_a_scores_program_in_place_of_the_classifier_is_refused(copy):
    shutil.copyfile(copy / "model_scores.pt2", copy / "model.pt2")
    reseal(copy, "model.pt2")
    with pytest.raises(ModelDirectoryError, match="model.pt2: a program of 2 outputs, expected 1"):
        load_model(copy)


def test_programs_with_other_labels_are_refused(copy, written):
    other = copying.deepcopy(written["classifier"]).eval()
    labels = other.similarity.exemplar_labels
    labels.copy_(labels.roll(1))  # two classes' exemplars swapped
    with torch.no_grad():
        export_program(ScoresAndFeatures(other), NUM_SAMPLES, copy / "model_scores.pt2")
    reseal(copy, "model_scores.pt2")
    with pytest.raises(ModelDirectoryError, match="different exemplars or labels"):
        load_model(copy)


def test_programs_that_answer_differently_on_the_probes_are_refused(copy, written):
    other = copying.deepcopy(written["classifier"]).eval()
    with torch.no_grad():
        other.projection.weight.neg_()  # the same exemplars and labels, other projected features
        export_program(ScoresAndFeatures(other), NUM_SAMPLES, copy / "model_scores.pt2")
    reseal(copy, "model_scores.pt2")
    with pytest.raises(ModelDirectoryError, match="not the best-scoring class"):
        load_model(copy)


# -- pinned by its digest ------------------------------------------------------------------------


def test_the_digest_is_the_manifests_sha256_and_pins_the_model(copy):
    model = load_model(copy)
    assert model.digest == hashlib.sha256((copy / "manifest.json").read_bytes()).hexdigest()
    assert load_model(copy, expect_digest=model.digest.upper()).digest == model.digest
    other = "0" * 64
    with pytest.raises(ModelDirectoryError, match=f"its SHA-256 is {model.digest}, not .*{other}"):
        load_model(copy, expect_digest=other)
    with pytest.raises(ValueError, match="expect_digest must be a SHA-256 in hex"):
        load_model(copy, expect_digest=model.digest[:32])


def test_a_resealed_forgery_loads_but_not_when_pinned(copy):
    # What the manifest does not protect against: a writer who recomputes the checksums.
    digest = load_model(copy).digest
    data = json.loads((copy / "calibration.json").read_text())
    write_resealed(copy, "calibration.json", json.dumps(data | {"temperature": 123.0}))
    assert load_model(copy).calibration.temperature == 123.0
    with pytest.raises(ModelDirectoryError, match="not the expected"):
        load_model(copy, expect_digest=digest)


# -- an atomic save ------------------------------------------------------------------------------


def _save_again(directory: Path, written) -> Path:
    designed, structure = written["designed"], written["structure"]
    model = load_model(written["dir"])
    return saving.save_model(
        directory,
        written["classifier"],
        partition=designed.partition,
        calibration=model.calibration,
        structure=model.structure,
        fingerprint=structure.fingerprint,
    )


def test_an_interrupted_save_leaves_the_old_model_whole(copy, written, monkeypatch):
    before = {p.name: p.read_bytes() for p in copy.iterdir()}
    digest = load_model(copy).digest

    def interrupted(*args):
        raise KeyboardInterrupt  # as if the save were killed after writing every file

    monkeypatch.setattr(saving, "_check_round_trip", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _save_again(copy, written)
    assert {p.name: p.read_bytes() for p in copy.iterdir()} == before
    assert load_model(copy).digest == digest
    assert sorted(p.name for p in copy.parent.iterdir()) == ["copy"]  # nothing left beside it


def test_a_save_over_a_model_replaces_it_and_keeps_the_jobs_files(copy, written):
    (copy / "results.json").write_text('{"kept": true}')
    (copy / "figures").mkdir()
    (copy / "figures" / "curves.png").write_bytes(b"png")
    (copy / "model_stale.pt").write_bytes(b"an old variant")  # a model file: not carried over
    (copy / "model.pt2").write_bytes(b"damaged")
    assert _save_again(copy, written) == copy
    load_model(copy)
    assert (copy / "results.json").read_text() == '{"kept": true}'
    assert (copy / "figures" / "curves.png").read_bytes() == b"png"
    assert not (copy / "model_stale.pt").exists()
    assert sorted(p.name for p in copy.parent.iterdir()) == ["copy"]


def test_a_save_killed_between_its_renames_is_recovered_by_the_next(copy, written):
    # The crash came after the old model was renamed aside and before the new one took its
    # place: no directory at the name, the old one and a new one beside it.
    (copy / "results.json").write_text('{"kept": true}')
    aside = copy.with_name(".copy.0123456789abcdef.old")
    copy.rename(aside)
    copy.with_name(".copy.fedcba9876543210.new").mkdir()
    with pytest.raises(FileNotFoundError, match=r"an interrupted save left .*\.copy\.0123.*\.old"):
        load_model(copy)
    _save_again(copy, written)
    load_model(copy)
    assert (copy / "results.json").read_text() == '{"kept": true}'  # the old one was put back
    assert sorted(p.name for p in copy.parent.iterdir()) == ["copy"]


def test_two_saves_at_once_take_turns(copy, written, monkeypatch):
    # Both saves are held at their swap until the other arrives there too (or 3 s pass): saves
    # that took no turns would rename at once, and one would strand the other's old directory.
    arrived = threading.Barrier(2, timeout=3)
    inside, most, lock = [0], [0], threading.Lock()
    swap = saving._swap

    def swap_when_both_arrive(new, target):
        with contextlib.suppress(threading.BrokenBarrierError):
            arrived.wait()
        with lock:
            inside[0] += 1
            most[0] = max(most[0], inside[0])
        try:
            time.sleep(0.2)
            swap(new, target)
        finally:
            with lock:
                inside[0] -= 1

    monkeypatch.setattr(saving, "_swap", swap_when_both_arrive)
    errors = []
    # Loaded once, here: torch.export.load is not thread-safe (a module-global deserializer),
    # so the threads load nothing outside the saves, which take turns.
    model = load_model(written["dir"])
    parts = {
        "partition": written["designed"].partition,
        "calibration": model.calibration,
        "structure": model.structure,
        "fingerprint": written["structure"].fingerprint,
    }

    def save():
        try:
            saving.save_model(copy, written["classifier"], **parts)
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    threads = [threading.Thread(target=save) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    assert not errors and most[0] == 1
    load_model(copy)
    assert sorted(p.name for p in copy.parent.iterdir()) == ["copy"]


def test_loads_in_two_threads_at_once_take_turns_at_the_deserializer(written):
    # torch.export.load keeps one deserializer in a global: two loads at once collided there
    # ("_CURRENT_DESERIALIZER is already set") before the archive's lock.
    errors, start = [], threading.Barrier(3, timeout=30)

    def load():
        start.wait()
        try:
            for _ in range(2):
                load_model(written["dir"])
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    threads = [threading.Thread(target=load) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    assert not errors, errors


# -- no absolute paths of the checkout -----------------------------------------------------------

_SAVE_FROM_WEIGHTS = """
import json, sys, torch
from torchreal.features import LogPowerDecay
from torchreal.model import load_model, save_model
from torchreal.nn import FisherProjection, HammingSimilarity, MaxNet, RealizationClassifier
spec = json.loads(open(sys.argv[1]).read())
state = torch.load(sys.argv[2], weights_only=True)  # plain tensors: nothing is unpickled
weight = state["projection.weight"]
classifier = RealizationClassifier(  # its classes from this checkout's source
    LogPowerDecay(**spec["features"]),
    FisherProjection(weight.shape[1], weight.shape[0], dtype=weight.dtype),
    HammingSimilarity(
        state["similarity.exemplars"], state["similarity.exemplar_labels"], spec["num_classes"]
    ),
    MaxNet(**spec["maxnet"]),
)
classifier.load_state_dict(state)
model = load_model(spec["model"])
print(save_model(
    sys.argv[3],
    classifier.eval(),
    partition=model.partition,
    calibration=model.calibration,
    structure=model.structure,
    fingerprint=model.manifest["structure_fingerprint"],
))
"""


@pytest.mark.slow
def test_two_checkouts_write_byte_identical_model_directories(written, tmp_path):
    # The same classifier, its classes imported from two copies of the source in two places:
    # torch.export and TorchScript compile each copy's files, whose paths differ. Each rebuilds
    # it from its weights (a state_dict) and its constructor options, and takes the partition,
    # calibration and structure from the model directory.
    classifier = written["classifier"]
    features, maxnet = classifier.features, classifier.maxnet
    spec = {
        "model": str(written["dir"]),
        "features": {
            name: getattr(features, name)
            for name in ("dt", "window", "left", "right", "num_points", "floor", "num_samples")
        },
        "maxnet": {name: getattr(maxnet, name) for name in ("epsilon", "max_iter", "strict")},
        "num_classes": classifier.num_classes,
    }
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    torch.save(classifier.state_dict(), tmp_path / "weights.pt")
    package = Path(__file__).resolve().parents[2] / "torchreal"
    runs = []
    for name in ("first", "second-checkout"):
        checkout = tmp_path / name / "src"
        shutil.copytree(
            package, checkout / "torchreal", ignore=shutil.ignore_patterns("__pycache__")
        )
        env = {**os.environ, "PYTHONPATH": str(checkout)}
        command = [sys.executable, "-c", _SAVE_FROM_WEIGHTS, str(tmp_path / "spec.json")]
        command += [str(tmp_path / "weights.pt"), str(tmp_path / name / "model")]
        runs.append(subprocess.Popen(command, env=env, cwd=tmp_path, stderr=subprocess.PIPE))
    for run in runs:
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err.decode()
    first, second = (load_model(tmp_path / name / "model") for name in ("first", "second-checkout"))
    for program in ("model.pt2", "model_scores.pt2", "model.pt"):
        data = (tmp_path / "first" / "model" / program).read_bytes()
        assert str(tmp_path).encode() not in data, program  # no path of either checkout
    assert first.digest == second.digest


def test_realize_prints_the_digest_and_refuses_another(written, tmp_path, capsys):
    digest = load_model(written["dir"]).digest
    record = tmp_path / "record.npy"
    np.save(record, written["designed"].responses[0])
    argv = ["realize", str(record), "--model", str(written["dir"])]
    assert cli([*argv, "--json", "--expect-digest", digest]) == 0
    assert json.loads(capsys.readouterr().out)["model_digest"] == digest
    assert cli(argv) == 0
    assert f"model digest: {digest}" in capsys.readouterr().out
    np.save(tmp_path / "other.npy", written["designed"].responses[1])
    many = [str(record), str(tmp_path / "other.npy"), "--model", str(written["dir"]), "--quiet"]
    assert cli(["realize", *many, "--json", "--expect-digest", digest]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["model_digest"] for line in lines] == [digest, digest]
    for command in (argv, ["realize", *many]):
        assert cli([*command, "--expect-digest", "f" * 64]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: manifest.json: its SHA-256 is") and "Traceback" not in err
