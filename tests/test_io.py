"""Atomic writes: many threads at once get the mode a plain open() gives, the umask untouched;
a damaged .npz is refused with its file closed."""

import gc
import os
import stat
import threading
import warnings
import zipfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from torchreal._io import atomic_write, load_npz, save_npz


@pytest.fixture(params=[0o022, 0o077, 0o027])
def umask(request):
    previous = os.umask(request.param)
    yield request.param
    os.umask(previous)


def test_threads_writing_at_once_get_the_umask_mode_and_never_set_it(tmp_path, umask, monkeypatch):
    calls = []
    real_umask = os.umask

    def recording_umask(mask):
        calls.append(mask)
        return real_umask(mask)

    monkeypatch.setattr(os, "umask", recording_umask)
    threads, writes = 8, 25
    start = threading.Barrier(threads)

    def writer(worker):
        start.wait()  # every thread writes at the same time
        paths = []
        for k in range(writes):
            payload = f"{worker}:{k}".encode()
            paths.append(
                atomic_write(tmp_path / f"{worker}-{k}.txt", lambda f, p=payload: f.write(p))
            )
        paths.append(save_npz(tmp_path / f"{worker}.npz", x=np.arange(worker)))
        return paths

    with ThreadPoolExecutor(threads) as pool:
        written = [p for paths in pool.map(writer, range(threads)) for p in paths]
    monkeypatch.undo()

    assert calls == []
    assert len(written) == threads * (writes + 1)
    modes = {stat.S_IMODE(path.stat().st_mode) for path in written}
    assert modes == {0o666 & ~umask}
    assert (tmp_path / "3-7.txt").read_bytes() == b"3:7"
    written = np.load(tmp_path / "5.npz", allow_pickle=False)
    np.testing.assert_array_equal(written["x"], np.arange(5))
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = atomic_write(tmp_path / "a.json", lambda f: f.write(b"old"))

    def failing(file):
        file.write(b"half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        atomic_write(target, failing)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_a_damaged_npz_is_refused_and_its_file_closed(tmp_path):
    path = save_npz(tmp_path / "a.npz", x=np.arange(1000))
    assert load_npz(path)["x"].tolist() == list(range(1000))
    path.write_bytes(path.read_bytes()[:100])  # truncated: the zip's central directory is gone
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(zipfile.BadZipFile):
            load_npz(path)
        gc.collect()  # an unclosed file warns when it is collected (np.load alone leaves one)
    assert not [w for w in caught if issubclass(w.category, ResourceWarning)]
