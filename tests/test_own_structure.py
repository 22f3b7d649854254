"""Your own structure as configuration: the training job end to end on an MJCF, config errors."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from torchreal.inference import realize
from torchreal.lightning.job import main
from torchreal.model import load_model
from torchreal.sim import APPENDAGE_MJCF, StructureDescription

ROOT = Path(__file__).resolve().parents[1]
TINY = """
repeats: 1
trainer:
  max_epochs: 2
  logger: false
  enable_progress_bar: false
data:
  structure:
    mjcf: boom.xml            # beside this file
    joints: [root]
    sensors: [tip_angacc]
    knots: [0.11, 0.22, 0.33, 0.44]
    lower: 0.2
    upper: [0.33, 0.66, 0.99, 1.32]
    keyframe: released
    duration: 8.0
    dt: 0.01
    unknown: damping
  features:
    window: 3.05
  samples_per_region: 6
  max_regions: 3
  num_test: 6
  fine_knots: 8
  batch_size: 8
  progress: false
model:
  exemplars_per_class: 2
  copies: 1
"""


def train(args, cwd, timeout=600):
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "train.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    configs = tmp_path_factory.mktemp("configs")
    shutil.copy(APPENDAGE_MJCF, configs / "boom.xml")
    (configs / "tiny.yaml").write_text(TINY)
    work = tmp_path_factory.mktemp("work")  # the job runs elsewhere than the config
    out = work / "model"
    # In this process (the script's own process is tested under slow): the relative MJCF path
    # must resolve beside the config, not in the working directory.
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(work)
        main(
            ["--config", str(configs / "tiny.yaml"), "--output-dir", str(out)]
            + ["--data.cache_dir", str(work / "cache")]
        )
    return out, configs


def test_train_script_trains_an_mjcf_end_to_end(trained):
    out, configs = trained
    results = json.loads((out / "results.json").read_text())
    assert results["num_classes"] == 3 and results["num_test"] == 6
    model = load_model(out)
    assert model.structure.kind == "mjcf" and model.num_samples == 800
    assert model.structure.options["upper"] == [0.33, 0.66, 0.99, 1.32]
    np.testing.assert_allclose(model.partition.space.upper, [0.33, 0.66, 0.99, 1.32])
    np.testing.assert_allclose(model.partition.space.lower, 0.2 * model.partition.space.knots)
    # The description carries the MJCF text: the structure rebuilds with the config gone.
    shutil.rmtree(configs)
    structure = model.build_structure(nthread=1)
    centres = np.array([region.centre for region in model.partition.regions])
    hits = sum(
        realize(response, model).class_index == c
        for c, response in enumerate(structure.simulate(centres))
    )
    assert hits >= 2
    assert json.loads((out / "manifest.json").read_text())["labels"]["x"] == "root rate (rad/s)"


@pytest.mark.parametrize(
    ("structure", "message"),
    [
        ("{station: {dt: 0}}", "data.structure: dt must be positive"),
        ("{station: {max_step_ratio: .nan}}", "max_step_ratio must be a finite number or \\+inf"),
        ("{station: {knotz: [1]}}", "data.structure.station: unknown key 'knotz'"),
        ("{station: {knots: fast}}", "data.structure.station.knots must be a non-empty list"),
        ("{mjcf: absent.xml, joints: root, sensors: [s], knots: [1]}", "no MJCF file at"),
        ("{mjcf: boom.xml, joints: [root]}", "missing \\['sensors', 'knots'\\]"),
        (
            "{mjcf: boom.xml, joints: [nope], sensors: [tip_angacc], knots: [0.1]}",
            "no joint named 'nope'",
        ),
        (
            "{mjcf: boom.xml, joints: [root], sensors: [tip_angacc], knots: [0.1, 0.2], "
            "upper: [1.0]}",
            "upper must be a slope or one value per knot",
        ),
    ],
)
def test_a_bad_structure_is_refused_before_anything_is_simulated(
    tmp_path, capsys, structure, message
):
    shutil.copy(APPENDAGE_MJCF, tmp_path / "boom.xml")
    config = tmp_path / "bad.yaml"
    config.write_text(f"data:\n  structure: {structure}\n  cache_dir: {tmp_path / 'cache'}\n")
    with pytest.raises(SystemExit) as stopped:
        main(["--config", str(config), "--output-dir", str(tmp_path / "out")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert re.search(f"error: .*{message}", err), err[-2000:]
    assert not (tmp_path / "cache").exists()  # nothing was simulated or cached


@pytest.mark.slow  # the script's own process: imports torch and Lightning afresh
def test_the_script_exits_2_without_a_traceback(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text("data:\n  structure: {station: {duration: -1}}\n")
    done = train(["--config", str(config)], cwd=tmp_path, timeout=120)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("error: data.structure: duration must be positive"), done.stderr
    assert "Traceback" not in done.stderr


def test_station_shortcuts_and_structure_are_not_both_given():
    from torchreal.lightning import ResponseDataModule

    # A shortcut goes under the station (the paper configuration, read first, names it)...
    merged = ResponseDataModule(structure={"station": {}}, duration=8.0, progress=False)
    assert merged.description.options["duration"] == 8.0
    # ...but not beside the same key under it, nor beside an MJCF structure.
    with pytest.raises(ValueError, match="not both"):
        ResponseDataModule(structure={"station": {"duration": 6.0}}, duration=8.0)
    with pytest.raises(ValueError, match="not both"):
        ResponseDataModule(structure={"appendage": {}}, duration=8.0)
    with pytest.raises(ValueError, match="data.features: unknown keys \\['dt'\\]"):
        ResponseDataModule(features={"dt": 0.02})
    with pytest.raises(ValueError, match="records of at least 1505 samples"):
        ResponseDataModule(structure={"station": {"duration": 8.0}}, features={"window": 12.0})


def test_descriptions_round_trip_and_rebuild_the_same_structure(tmp_path):
    description = StructureDescription.from_config(
        {
            "mjcf": str(APPENDAGE_MJCF),
            "joints": "root",
            "sensors": ["tip_angacc"],
            "knots": [0.11, 0.22],
            "upper": 3.0,
            "keyframe": "released",
            "duration": 6.0,
        }
    )
    path = description.save(tmp_path / "structure.json")
    loaded = StructureDescription.load(path)
    assert loaded == description
    assert loaded.build().fingerprint == description.build().fingerprint
    # A finer grid keeps the bounds as curves through the origin.
    fine = loaded.build(knots=[0.055, 0.11, 0.22])
    np.testing.assert_allclose(fine.parameter_space.upper, [0.165, 0.33, 0.66])
