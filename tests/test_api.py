"""The top-level API: curated, lazy, and 0.2's import paths still working with a warning."""

import importlib
import subprocess
import sys
import warnings

import pytest

import torchreal

OLD_PATHS = {
    "torchreal.modeldir": ("load_model", "torchreal.model"),
    "torchreal.bayes": ("sampled_bayes_check", "torchreal.evaluation"),
    "torchreal.figures": ("write_figures", "torchreal.evaluation"),
    "torchreal.report": ("write_report", "torchreal.training.report"),
    "torchreal.realize": ("Realization", "torchreal.inference"),
    "torchreal.records": ("load_response", "torchreal.inference"),
    "torchreal.batch": ("realize_records", "torchreal.inference"),
    "torchreal.job": ("main", "torchreal.lightning.job"),
    "torchreal.recipes": ("calibrate", "torchreal.training"),
    "torchreal.refine": ("refine_rounds", "torchreal.inference"),
}


def test_every_name_in_all_resolves_to_its_one_home():
    for name in torchreal.__all__:
        if name == "__version__":
            continue
        home = importlib.import_module(torchreal._API[name])
        # The lazy lookup itself: once 0.2's module torchreal.realize or torchreal.refine has been
        # imported (the doctest collection imports every module), the package attribute of that
        # name is the old module, whose calls the last test of this file checks.
        assert torchreal.__getattr__(name) is getattr(home, name)


def _fresh(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return done.stdout.strip()


def test_import_torchreal_loads_neither_torch_nor_mujoco():
    loaded = _fresh(
        "import sys, torchreal, torchreal.cli\n"
        "print(sorted(m for m in ('torch', 'mujoco', 'lightning') if m in sys.modules))"
    )
    assert loaded == "[]"


def test_the_simulator_layer_does_not_import_torch():
    loaded = _fresh("import sys, torchreal.sim, torchreal.patterns\nprint('torch' in sys.modules)")
    assert loaded == "False"


def test_the_command_lines_help_does_not_import_torch():
    loaded = _fresh(
        "import sys\nfrom torchreal.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print('torch' in sys.modules)"
    )
    assert loaded.endswith("False")


@pytest.mark.parametrize("old", sorted(OLD_PATHS))
def test_an_old_path_warns_and_gives_the_same_object(old):
    name, new = OLD_PATHS[old]
    module = importlib.import_module(old)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated"):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(new), name)


def test_a_moved_top_level_name_warns_and_resolves():
    from torchreal.nn import FisherProjection

    with pytest.warns(DeprecationWarning, match="import it from torchreal.nn"):
        assert torchreal.FisherProjection is FisherProjection
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = torchreal.nothing


def test_the_verbs_stay_callable_after_the_old_modules_are_imported(tmp_path):
    importlib.import_module("torchreal.realize")
    importlib.import_module("torchreal.refine")
    missing = str(tmp_path / "no-model")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # calling the verb is not a use of the old path
        for verb in (torchreal.realize, torchreal.refine):
            # The function itself answers: its own check of the model directory.
            with pytest.raises(FileNotFoundError, match="no model directory"):
                verb(tmp_path / "record.csv", missing)
