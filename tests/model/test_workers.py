"""Workers load exactly the model they were sent: never a copy found on their disk."""

import hashlib
import json
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tests._models import STATION_SAMPLES, reseal
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.inference import many
from torchreal.model import ModelDirectoryError, load_model

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")


@pytest.fixture
def worker_tmp(tmp_path, monkeypatch):
    """A fresh temporary directory for the 'worker', with nothing cached in its process."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(many, "_PROCESS_MODELS", {})
    return tmp_path


def plant_forgery(model_dir: Path, tmp: Path) -> Path:
    """A resealed copy with another temperature, where workers used to look for the model."""
    old_path = tmp / "torchreal-models"
    old_path /= hashlib.sha256((model_dir / "manifest.json").read_bytes()).hexdigest()[:32]
    shutil.copytree(model_dir, old_path)
    calibration = json.loads((old_path / "calibration.json").read_text())
    (old_path / "calibration.json").write_text(json.dumps(calibration | {"temperature": 123.0}))
    reseal(old_path, "calibration.json")
    assert load_model(old_path).calibration.temperature == 123.0  # a loadable forgery
    return old_path


def test_a_worker_ignores_a_copy_planted_at_the_old_path(written, worker_tmp):
    real = load_model(written["dir"])
    planted = plant_forgery(written["dir"], worker_tmp)
    before = {p.name: p.read_bytes() for p in planted.iterdir()}
    source = many._ModelSource.of(real, carry_files=True)
    model, _ = source.load(with_structure=False)
    assert model.calibration == real.calibration and model.digest == real.digest
    assert model.directory == written["dir"]  # named as the client loaded it
    assert {p.name: p.read_bytes() for p in planted.iterdir()} == before  # nor written over
    assert [p.name for p in worker_tmp.iterdir()] == ["torchreal-models"]  # nothing left


def test_a_worker_loads_from_a_private_directory_of_its_own(written, worker_tmp, monkeypatch):
    seen = []

    def load_and_look(directory, **options):
        seen.append((Path(directory), stat.S_IMODE(Path(directory).stat().st_mode), options))
        return load_model(directory, **options)

    monkeypatch.setattr(many, "load_model", load_and_look)
    real = load_model(written["dir"])
    many._ModelSource.of(real, carry_files=True).load(with_structure=False)
    [(directory, mode, options)] = seen
    assert directory.parent == worker_tmp and directory.name.startswith("torchreal-model-")
    assert mode == 0o700
    assert options == {"expect_digest": real.digest}
    assert not directory.exists()  # removed once the model is in memory


@pytest.mark.parametrize("change", ["a byte", "a file less", "a file more"])
def test_a_worker_refuses_bytes_that_do_not_match_the_clients_digest(written, worker_tmp, change):
    source = many._ModelSource.of(load_model(written["dir"]), carry_files=True)
    assert source.files is not None
    if change == "a byte":
        data = bytearray(source.files["model.pt2"])
        data[100] ^= 1
        source.files["model.pt2"] = bytes(data)
    elif change == "a file less":
        del source.files["partition.json"]
    else:
        source.files["extra.json"] = b"{}"
    with pytest.raises(ModelDirectoryError, match="do not match the SHA-256 the client sent"):
        source.load(with_structure=False)
    assert not any(worker_tmp.iterdir())  # nothing written


def test_a_consistent_forgery_sent_with_the_real_models_digest_is_refused(
    written, worker_tmp, tmp_path_factory
):
    # Bytes and their digest replaced together (the forgery resealed): the manifest digest
    # the client loaded still pins the model.
    real = load_model(written["dir"])
    forged = plant_forgery(written["dir"], tmp_path_factory.mktemp("elsewhere"))
    source = many._ModelSource.of(load_model(forged), carry_files=True)
    source.digest = real.digest
    with pytest.raises(ModelDirectoryError, match="not the expected"):
        source.load(with_structure=False)


def test_bytes_altered_with_their_digest_are_refused_by_the_digest_the_task_carries(
    written, worker_tmp, tmp_path_factory
):
    # The files and their digest travel together; a copy altered on the way and resealed
    # (bytes, files digest and manifest digest all recomputed) matches itself. The task
    # carries the client's digest apart from the files, and that one refuses it.
    real = many._ModelSource.of(load_model(written["dir"]), carry_files=True)
    forged_dir = plant_forgery(written["dir"], tmp_path_factory.mktemp("elsewhere"))
    forged = many._ModelSource.of(load_model(forged_dir), carry_files=True)
    forged.path = real.path
    assert forged.load(False)[0].calibration.temperature == 123.0  # consistent by itself
    many._PROCESS_MODELS.clear()
    with pytest.raises(ModelDirectoryError, match="not the one the client sent"):
        forged.load(False, real.key)
    result = many._realize_one(
        forged, "r.npy", np.zeros(STATION_SAMPLES), {"refine": False}, False, real.key
    )
    assert "not the one the client sent" in result["error"]
    assert real.load(False, real.key)[0].digest == load_model(written["dir"]).digest


def test_a_directory_changed_after_loading_is_not_sent(written, tmp_path):
    directory = Path(shutil.copytree(written["dir"], tmp_path / "copy"))
    model = load_model(directory)
    path = directory / "model.pt"
    data = bytearray(path.read_bytes())
    data[-10] ^= 1
    path.write_bytes(bytes(data))
    with pytest.raises(ModelDirectoryError, match="changed while it was being read"):
        many._ModelSource.of(model, carry_files=True)


@pytest.mark.slow  # a Dask cluster's worker imports torch afresh
def test_realize_on_a_cluster_ignores_a_planted_copy(written, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the workers' temporary directory
    monkeypatch.setattr(tempfile, "tempdir", None)
    planted = plant_forgery(written["dir"], Path(tempfile.gettempdir()))
    record = tmp_path / "record.npy"
    np.save(record, written["designed"].responses[0])
    # The emulated decision too: the emulator's arrays travel with the model's bytes.
    here = list(many.realize_records([str(record)], str(written["dir"]), emulated=True))
    on_cluster = list(
        many.realize_records([str(record)], str(written["dir"]), scheduler="local:1", emulated=True)
    )
    assert "error" not in here[0] and on_cluster[0].keys() == here[0].keys()
    assert on_cluster[0]["class_index"] == here[0]["class_index"]
    probabilities = np.array(on_cluster[0]["probabilities"])
    np.testing.assert_allclose(probabilities, here[0]["probabilities"], rtol=1e-4, atol=1e-9)
    emulated = on_cluster[0]["emulated"]
    assert emulated["class_index"] == here[0]["emulated"]["class_index"]
    np.testing.assert_allclose(emulated["probabilities"], here[0]["emulated"]["probabilities"])
    # The forgery's (temperature 123) would differ far beyond that.
    forged = list(many.realize_records([str(record)], str(planted)))
    assert not np.allclose(forged[0]["probabilities"], probabilities, rtol=1e-2, atol=1e-3)
    assert not list(tmp_path.glob("torchreal-model-*"))
