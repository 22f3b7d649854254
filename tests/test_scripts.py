"""The entry points and their configs."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from torchreal.configs import config_path
from torchreal.sim import SpaceStation

ROOT = Path(__file__).resolve().parents[1]


def test_station_config_is_the_default_station():
    options = yaml.safe_load(config_path("station").read_text())
    options["damping_bounds"] = tuple(options["damping_bounds"])
    assert SpaceStation(**options).fingerprint == SpaceStation().fingerprint


@pytest.mark.slow  # the script's own process
def test_simulate_script_writes_responses(tmp_path):
    config = tmp_path / "short.yaml"
    config.write_text("duration: 2.0\nslew_duration: 3.0\n")
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "simulate.py"),
            "--config",
            str(config),
            "--num-random",
            "1",
            "--output-dir",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    assert "dominant mode" in result.stdout
    with np.load(tmp_path / "out" / "responses.npz", allow_pickle=False) as saved:
        assert saved["responses"].shape == (3, 200)
        assert saved["torques"].shape == (3, 4)
    assert (tmp_path / "out" / "responses.png").stat().st_size > 10_000
