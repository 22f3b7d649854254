"""Every benchmark of a trained model takes ``--model DIR`` and says plainly when it is missing."""

import importlib
from pathlib import Path

import pytest

# The benchmarks that load a trained model directory.
MODEL_BENCHMARKS = ("accuracy", "bayes_check", "curves", "refinement")


@pytest.mark.parametrize("name", MODEL_BENCHMARKS)
@pytest.mark.parametrize("kind", ["missing", "empty", "damaged"])
def test_a_benchmark_without_a_model_directory_exits_2(name, kind, tmp_path, capsys):
    directory = tmp_path / "model"
    if kind != "missing":
        directory.mkdir()
    if kind == "damaged":  # a manifest that is not one
        (directory / "manifest.json").write_text("{}")
    benchmark = importlib.import_module(f"benchmarks.{name}")
    with pytest.raises(SystemExit) as stopped:
        benchmark.main(["--model", str(directory), "--cache-dir", str(tmp_path / "cache")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: no model directory at {directory}"), err
    assert f"train one with torchreal train --output-dir {directory}" in err
    assert not (tmp_path / "cache").exists()  # stopped before simulating anything
    # SystemExit(2) is all Python shows of it when run as a script: no traceback.


def test_every_benchmark_that_loads_a_model_is_checked_here():
    root = Path(__file__).resolve().parents[1] / "benchmarks"
    loading = {
        path.stem
        for path in root.glob("*.py")
        if any(call in path.read_text() for call in ("load_model(", "model_or_exit("))
    }
    assert loading == set(MODEL_BENCHMARKS)
