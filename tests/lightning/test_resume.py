"""--ckpt-path: the job resumes from its own checkpoint and unpickles nothing else."""

import json
import logging
from pathlib import Path

import pytest
import torch

from tests.lightning.test_training import TINY
from torchreal.lightning.job import main


class _Payload:
    """An object whose unpickling writes a file: the code a planted checkpoint could run."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "ran"))


def _job(tmp_path, out, *extra):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    main(
        ["--config", str(config), "--output-dir", str(out), "--data.cache_dir", str(tmp_path)]
        + list(extra)
    )


def test_the_job_resumes_from_its_own_checkpoint(tmp_path, caplog):
    _job(tmp_path, tmp_path / "first")
    # Its checkpoint (optimiser and loop states too) is tensors and plain containers only.
    saved = torch.load(tmp_path / "first" / "checkpoint.ckpt", weights_only=True)
    assert saved["epoch"] == 2  # the epochs done: TINY trains two
    checkpoint = str(tmp_path / "first" / "checkpoint.ckpt")
    with caplog.at_level(logging.INFO, logger="lightning.pytorch"):
        _job(tmp_path, tmp_path / "more", "--ckpt-path", checkpoint, "--trainer.max_epochs", "3")
    assert f"Restoring states from the checkpoint path at {checkpoint}" in caplog.text
    resumed = torch.load(tmp_path / "more" / "checkpoint.ckpt", weights_only=True)
    assert resumed["epoch"] == 3  # one epoch more than the checkpoint's two
    assert json.loads((tmp_path / "more" / "results.json").read_text())["num_classes"] == 3


def test_a_checkpoint_that_would_run_code_is_refused_unrun(tmp_path, monkeypatch, capsys):
    # Even where the environment asks torch to unpickle everything by default.
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    marker = tmp_path / "ran.txt"
    planted = tmp_path / "planted.ckpt"
    torch.save({"state_dict": {}, "payload": _Payload(str(marker))}, planted)
    with pytest.raises(SystemExit) as stopped:
        _job(tmp_path, tmp_path / "out", "--ckpt-path", str(planted))
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert f"error: --ckpt-path {planted} holds objects other than tensors" in err, err[-2000:]
    assert "Traceback" not in err
    assert not marker.exists()
