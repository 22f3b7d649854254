"""The model tests' station model directory: written once per test module, copied to damage."""

import shutil
from pathlib import Path

import pytest

from tests._models import station_model


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """``dir``, ``designed``, ``classifier`` and ``structure`` of the station model directory.

    Module scope: a module that edits the directory edits its own (the build is cached per
    process, so a second module costs a copy).
    """
    return station_model(tmp_path_factory)


@pytest.fixture
def copy(written, tmp_path):
    """A fresh copy of the model directory to damage."""
    return Path(shutil.copytree(written["dir"], tmp_path / "copy"))
