"""``torchreal train``: the built-in configurations by name, the job's errors, named structures."""

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from torchreal.cli import main as cli
from torchreal.configs import TRAINING_CONFIGS, config_path
from torchreal.lightning.job import resolve_configs
from torchreal.sim import APPENDAGE_MJCF, StructureDescription
from torchreal.sim.models import BUILTIN_STRUCTURES


def test_every_built_in_configuration_ships_and_reads():
    for name in TRAINING_CONFIGS:
        config = yaml.safe_load(config_path(name).read_text())
        assert {"output_dir", "data", "model", "trainer"} <= set(config), name
    with pytest.raises(ValueError, match="no built-in configuration 'nope'"):
        config_path("nope")


def test_a_name_is_a_packaged_file_and_a_file_stays_the_users(tmp_path, monkeypatch, capsys):
    assert resolve_configs(["--config", "quick"]) == ["--config", str(config_path("quick"))]
    assert resolve_configs(["--config=appendage", "--repeats", "1"]) == [
        f"--config={config_path('appendage')}",
        "--repeats",
        "1",
    ]
    # A file of a built-in's name in the working directory is the user's own file.
    monkeypatch.chdir(tmp_path)
    Path("quick").write_text("repeats: 1\n")
    assert resolve_configs(["--config", "quick"]) == ["--config", "quick"]
    # A directory of that name (an earlier --output-dir quick) is no configuration.
    Path("quick").unlink()
    Path("quick").mkdir()
    assert resolve_configs(["--config", "quick"]) == ["--config", str(config_path("quick"))]
    # 0.2's checkout paths still find the packaged file, with a warning.
    assert resolve_configs(["--config", "configs/paper.yaml"])[1] == str(config_path("paper"))
    assert "give --config paper" in capsys.readouterr().err
    with pytest.raises(ValueError, match="no such file, and not a built-in configuration"):
        resolve_configs(["--config", "papr"])


def test_the_command_refuses_an_unknown_configuration_with_exit_2(tmp_path, capsys):
    assert cli(["train", "--config", str(tmp_path / "absent.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --config") and "absent.yaml" in err[-1]
    assert cli(["train", "--data.nonsense", "1", "--output-dir", str(tmp_path)]) == 2
    assert re.search(r"error: .*nonsense", capsys.readouterr().err)


def test_the_command_help_lists_the_jobs_options(capsys):
    assert cli(["train", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: torchreal train") and "--data.samples_per_region" in out


def test_a_named_structure_is_its_mjcf_form():
    defaults = BUILTIN_STRUCTURES["appendage"]
    named = StructureDescription.from_config({"appendage": {"duration": 4.0}})
    explicit = StructureDescription.from_config(
        {**defaults, "mjcf": str(APPENDAGE_MJCF), "duration": 4.0}
    )
    assert named == explicit and named.kind == "mjcf"
    assert named.build().fingerprint == explicit.build().fingerprint
    assert named.options["duration"] == 4.0 and named.options["knots"] == defaults["knots"]
    with pytest.raises(TypeError, match="data.structure.appendage.knots must be"):
        StructureDescription.from_config({"appendage": {"knots": "fast"}}, where="data.structure")
    with pytest.raises(ValueError, match="brings its own MJCF"):
        StructureDescription.from_config({"appendage": {"mjcf": "other.xml"}})
    with pytest.raises(ValueError, match="'appendage' stands alone"):
        StructureDescription.from_config({"appendage": {}, "joints": ["root"]})


def test_the_appendage_configuration_names_the_packaged_structure():
    config = yaml.safe_load(config_path("appendage").read_text())
    assert config["data"]["structure"] == {"appendage": {}}


def _cli(args):
    from torchreal.lightning import RealizationModule, ResponseDataModule
    from torchreal.lightning.cli import TrainCLI

    return TrainCLI(
        RealizationModule,
        ResponseDataModule,
        seed_everything_default=0,
        run=False,
        args=resolve_configs(args),
        parser_kwargs={"default_config_files": [str(config_path("paper"))]},
        trainer_defaults={"logger": False},
    )


def test_paths_in_a_users_config_are_relative_to_that_file(tmp_path, monkeypatch):
    configs, work = tmp_path / "configs", tmp_path / "work"
    configs.mkdir()
    work.mkdir()
    (configs / "small.yaml").write_text(
        "output_dir: runs/small\n"
        "data:\n  structure: {station: {duration: 6.0}}\n  cache_dir: cache\n  progress: false\n"
    )
    monkeypatch.chdir(work)  # the job runs elsewhere than its config
    cli = _cli(["--config", str(configs / "small.yaml")])
    assert cli.config["output_dir"] == str(configs / "runs" / "small")
    assert cli.trainer.default_root_dir == str(configs / "runs" / "small")
    assert cli.datamodule.settings.cache_dir == str(configs / "cache")
    # The command line's paths stay the working directory's, as do a packaged config's.
    cli = _cli(
        ["--config", str(configs / "small.yaml"), "--output-dir", "here", "--data.cache_dir", "c"]
    )
    assert cli.config["output_dir"] == "here" and cli.datamodule.settings.cache_dir == "c"
    # ... also when they spell the file's own values; a --config after them wins, anchored.
    given = ["--output-dir", "runs/small", "--data.cache_dir", "cache"]
    cli = _cli(["--config", str(configs / "small.yaml"), *given])
    assert cli.config["output_dir"] == "runs/small"
    assert cli.datamodule.settings.cache_dir == "cache"
    cli = _cli([*given, "--config", str(configs / "small.yaml")])
    assert cli.config["output_dir"] == str(configs / "runs" / "small")
    cli = _cli(["--config", "quick", "--data.structure", "{station: {duration: 6.0}}"])
    assert cli.config["output_dir"] == "outputs/quick"
    assert cli.datamodule.settings.cache_dir == "outputs/cache"
    # The window was not given: two periods of the station's dominant mode, the paper's.
    assert cli.datamodule.feature_options["window"] == 1.36


def test_the_models_stiffness_range_reaches_the_training_set(tmp_path):
    # model.augment is linked to the data module, which simulates the springs' scales.
    config = tmp_path / "stiff.yaml"
    config.write_text(
        "data:\n"
        "  structure: {appendage: {duration: 10.0}}\n"
        "  samples_per_region: 6\n  max_regions: 2\n  num_test: 4\n  fine_knots: 8\n"
        "  cache_dir: cache\n  progress: false\n"
        "model: {augment: {stiffness: [0.98, 1.02], gain: [0.9, 1.1]}}\n"
    )
    cli = _cli(["--config", str(config)])
    data = cli.datamodule
    assert data.augment == {"stiffness": [0.98, 1.02], "gain": [0.9, 1.1]}
    data.setup("fit")
    train, designed = data.datasets["train"], data.dichotomy
    count = designed.samples.shape[0]
    assert len(train) == 3 * count  # as simulated, and with the springs 2 % softer and stiffer
    np.testing.assert_array_equal(train.patterns[count:], np.tile(designed.samples, (2, 1)))
    softer = data.structure.perturbed(stiffness=0.98).simulate(designed.samples[:2])
    np.testing.assert_allclose(train.clean[count : count + 2].numpy(), softer, rtol=1e-6)
    with pytest.raises(ValueError, match="model.augment.stiffness must be finite"):
        from torchreal.lightning import ResponseDataModule

        ResponseDataModule(structure={"appendage": {}}, augment={"stiffness": [1.02, 0.98]})
