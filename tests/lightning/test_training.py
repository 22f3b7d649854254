"""The training job end to end on a tiny station, its outputs, the checkpoint, the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests.optim.test_lvq import hand_written_lvq
from torchreal.lightning import RealizationModule
from torchreal.lightning.job import main
from torchreal.patterns import Partition

# The whole job on a tiny station, then its outputs: end to end, under the slow marker (CI
# runs it); tests/test_own_structure.py keeps a small end-to-end run in the default suite.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
TINY = """
repeats: 1
trainer:
  max_epochs: 2
  accelerator: cpu
  devices: 1
  logger: false
  enable_progress_bar: false
data:
  duration: 6.0
  slew_duration: 4.0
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


def _uniform_test_set(cache):
    """The job's uniform test set, (6, 600) float32 and (6,), read back from its cache."""
    from torchreal.lightning import ResponseDataModule

    data = ResponseDataModule(**yaml.safe_load(TINY)["data"], cache_dir=str(cache))
    data.setup()
    uniform = data.datasets["uniform"]
    return uniform.clean.to(torch.float32), uniform.labels


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    root = tmp_path_factory.mktemp("job")
    config = root / "tiny.yaml"
    config.write_text(TINY)
    out = root / "out"
    results = main(
        ["--config", str(config), "--output-dir", str(out), "--data.cache_dir", str(root / "cache")]
    )
    return out, results


def test_the_job_writes_every_output(job):
    out, results = job
    for name in (
        "model.pt",
        "model_faithful.pt",
        "model.pt2",
        "model_scores.pt2",
        "partition.json",
        "structure.json",
        "manifest.json",
        "results.json",
        "calibration.json",
        "checkpoint.ckpt",
        "response.png",
        "log_power_decay.png",
        "classes.png",
        "confusion.png",
        "accuracy_vs_snr.png",
    ):
        assert (out / name).stat().st_size > 0, name
    saved = json.loads((out / "results.json").read_text())
    assert saved["num_classes"] == 3 and saved["num_test"] == 6 and saved["world_size"] == 1
    assert [row["snr"] for row in saved["fixed_noise"]] == ["inf", 30.0, 15.0, 10.0, 7.5]
    assert {(row["level"], row["floor"]) for row in saved["proportional_noise"]} == {
        (level, floor) for level in (0.05, 0.1, 0.15, 0.2) for floor in (5e-5, 1e-4)
    }
    for key in ("uniform", "centre", "smooth", "training"):
        assert key in saved["faithful"] and key in saved["noise_aware"]
    # One noise draw of six cases per setting: every accuracy counts whole cases.
    for row in saved["fixed_noise"] + saved["proportional_noise"]:
        assert 6 * row["accuracy"] == pytest.approx(round(6 * row["accuracy"]), abs=1e-9)
    # Without noise the table is what the shipped programs make of the uniform test set.
    clean, labels = _uniform_test_set(out.parent / "cache")
    for variant, program in (("noise_aware", "model.pt"), ("faithful", "model_faithful.pt")):
        hits = (torch.jit.load(str(out / program))(clean) == labels).double().mean()
        assert saved[variant]["uniform"]["fixed_noise"][0]["accuracy"] == float(hits), variant
    assert saved["fixed_noise"] == saved["noise_aware"]["uniform"]["fixed_noise"]
    assert Partition.load(out / "partition.json").num_classes == 3
    assert not (out / "partition.npz").exists()  # the training responses stay in the cache
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["num_samples"] == 600 and manifest["dt"] == 0.01
    assert manifest["variant"] == "noise_aware" and "model_faithful.pt" in manifest["files"]


def test_two_identical_runs_write_byte_identical_model_directories(job, tmp_path):
    # From scratch (a cache of its own): every file the manifest lists, and the manifest.
    out, _ = job
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    again = tmp_path / "out"
    main(["--config", str(config), "--output-dir", str(again), "--data.cache_dir", str(tmp_path)])
    files = ["manifest.json", *json.loads((out / "manifest.json").read_text())["files"]]
    differ = [name for name in files if (out / name).read_bytes() != (again / name).read_bytes()]
    assert not differ


def test_shipped_models_load_in_a_fresh_process_and_agree(job):
    out, _ = job
    script = f"""
import torch
x = torch.randn(3, 600, generator=torch.Generator().manual_seed(0)) * 1e-3
a = torch.jit.load({str(out / "model.pt")!r})(x)
b = torch.export.load({str(out / "model.pt2")!r}).module()(x)
assert a.dtype == torch.int64 and a.shape == (3,)
assert torch.equal(a, b), (a, b)
print(a.tolist())
"""
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_checkpoint_rebuilds_both_classifiers(job):
    out, _ = job
    restored = RealizationModule.load_from_checkpoint(out / "checkpoint.ckpt", weights_only=True)
    scripted = torch.jit.load(str(out / "model.pt"))
    x = torch.randn(4, 600, generator=torch.Generator().manual_seed(1)) * 1e-3
    assert torch.equal(restored.classifiers["noise_aware"](x), scripted(x))
    assert set(restored.classifiers) == {"noise_aware", "faithful"}
    checkpoint = torch.load(out / "checkpoint.ckpt", weights_only=True, map_location="cpu")
    assert checkpoint["partition"]["tree"]["axis"]
    assert checkpoint["reference_rms"] > 0


def test_lvq_moves_the_exemplars_in_every_step_without_autograd(job, tmp_path, monkeypatch):
    """Each training step changes both variants' exemplars, leaves no gradient behind and
    builds no graph: the LVQ rule is the optimiser's own step, not a backward pass. The
    faithful variant's step is, bit for bit, the rule written as a loop (eqs. 12-14).

    The sequential rule: this tiny problem's exemplars of a class lie closer together than the
    float32 rounding of the vectorised rule's expanded distances, so its winner could flip
    (tests/optim/test_lvq.py checks the vectorised rule on separated data)."""
    import lightning as L

    from torchreal.lightning import ResponseDataModule

    out, _ = job
    options = yaml.safe_load(TINY)
    data = ResponseDataModule(**options["data"], cache_dir=str(out.parent / "cache"))
    module = RealizationModule(**options["model"], lvq_mode="sequential")
    steps, faithful = [], []
    backward = torch.Tensor.backward
    backwards = []

    def counted_backward(self, *args, **kwargs):
        backwards.append(self.shape)
        return backward(self, *args, **kwargs)

    monkeypatch.setattr(torch.Tensor, "backward", counted_backward)

    class Watch(L.Callback):
        def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
            self.before = {
                v: c.similarity.exemplars.detach().clone() for v, c in pl_module.classifiers.items()
            }
            classifier = pl_module.classifiers["faithful"]
            with torch.no_grad():
                self.embedded = classifier.embed(batch[0]).numpy()
            (self.lr,) = (
                group["lr"]
                for optimizer in trainer.optimizers
                for group in optimizer.param_groups
                if group["params"][0] is classifier.similarity.exemplars
            )

        def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
            for variant, classifier in pl_module.classifiers.items():
                exemplars = classifier.similarity.exemplars
                steps.append(
                    (
                        variant,
                        not torch.equal(exemplars.detach(), self.before[variant]),
                        exemplars.grad is None and exemplars.grad_fn is None,
                    )
                )
            similarity = pl_module.classifiers["faithful"].similarity
            expected = hand_written_lvq(
                self.before["faithful"].numpy(),
                similarity.exemplar_labels.numpy(),
                [[(self.embedded, batch[1].numpy())]],
                [[self.lr]],
                attract_epochs=1,  # epoch 0 of the two attracting ones
            )
            faithful.append((similarity.exemplars.detach().numpy().copy(), expected))

    trainer = L.Trainer(
        max_epochs=1,
        accelerator="cpu",
        devices=1,
        logger=False,
        enable_progress_bar=False,
        enable_checkpointing=False,
        enable_model_summary=False,
        callbacks=[Watch()],
        default_root_dir=tmp_path,
    )
    trainer.fit(module, datamodule=data)
    assert backwards == []  # no loss was ever backpropagated
    assert {variant for variant, _, _ in steps} == {"noise_aware", "faithful"}
    assert all(moved for _, moved, _ in steps), steps
    assert all(clean for _, _, clean in steps), steps
    assert faithful
    for exemplars, expected in faithful:
        np.testing.assert_array_equal(exemplars, expected)


def test_help_lists_the_options():
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "train.py"), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    for option in (
        "--output-dir",
        "--ckpt-path",
        "--trainer.max_epochs",
        "--trainer.devices",
        "--trainer.strategy",
        "--data.samples_per_region",
        "--model.exemplars_per_class",
    ):
        assert option in result.stdout


def test_realize_reads_the_jobs_output(job):
    from torchreal.inference import realize
    from torchreal.model import load_model

    out, _ = job
    model = load_model(out)
    assert model.calibration.temperature > 0 and model.calibration.reject_distance > 0
    # The structure rebuilt from the directory alone simulates the classes' centres.
    structure = model.build_structure(nthread=1)
    centres = np.array([region.centre for region in model.partition.regions])
    # The references: the shipped TorchScript program, and the checkpoint's eager classifier
    # for the scores behind the confidence (realize reads the exported programs).
    scripted = torch.jit.load(str(out / "model.pt"))
    restored = RealizationModule.load_from_checkpoint(out / "checkpoint.ckpt", weights_only=True)
    temperature = model.calibration.temperature
    hits = 0
    for label, response in enumerate(structure.simulate(centres)):
        result = realize(response, model)
        x = torch.from_numpy(response).to(torch.float32)[None]
        assert result.class_index == int(scripted(x)[0])
        box = model.partition.regions[result.class_index]
        assert np.array_equal(result.lower, box.lower) and np.array_equal(result.upper, box.upper)
        with torch.no_grad():
            scores = restored.classifiers["noise_aware"].scores(x)[0].double()
        probabilities = torch.softmax(scores / temperature, dim=0)
        assert int(probabilities.argmax()) == result.class_index
        assert result.confidence == pytest.approx(float(probabilities.max()), abs=1e-4)
        hits += result.class_index == label
    assert hits >= 2
    # White noise at the responses' rms fits no class; at a factor 10 off it is refused.
    noise = np.random.default_rng(0).normal(0, model.calibration.rms_min, 600)
    assert realize(noise, model).reject
    with pytest.raises(ValueError, match="more than a factor 10 away"):
        realize(noise / 20, model)


DDP = """
repeats: 2
trainer:
  max_epochs: 4
  accelerator: cpu
  devices: 1
  logger: false
  enable_progress_bar: false
data:
  structure:
    station:
      duration: 10.0
  samples_per_region: 8
  max_regions: 4
  num_test: 32
  progress: false
model:
  exemplars_per_class: 3
  copies: 2
"""


def _pooled_accuracy(results):
    """The noise-aware accuracy pooled over every test set and SNR row: 4 x 5 x 32 x 2 draws."""
    rows = [row for rows in results["noise_aware"].values() for row in rows["fixed_noise"]]
    return float(np.mean([row["accuracy"] for row in rows]))


def test_ddp_on_two_cpu_ranks_reaches_the_single_process_accuracy(tmp_path):
    # The launcher re-runs the command per rank, so the job runs as the user runs it.
    config = tmp_path / "ddp.yaml"
    config.write_text(DDP)
    common = ["--config", str(config), "--data.cache_dir", str(tmp_path / "cache")]
    runs = {}
    for name, extra in (
        ("one", []),
        ("ddp", ["--trainer.strategy", "ddp", "--trainer.devices", "2"]),
    ):
        out = tmp_path / name
        done = subprocess.run(
            [
                sys.executable,
                str(ROOT / "scripts" / "train.py"),
                *common,
                "--output-dir",
                str(out),
                *extra,
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr[-3000:]
        runs[name] = json.loads((out / "results.json").read_text())
    assert runs["one"]["world_size"] == 1 and runs["ddp"]["world_size"] == 2
    # on_train_end raised had the ranks' exemplars differed; the accuracy is within a point.
    assert abs(_pooled_accuracy(runs["ddp"]) - _pooled_accuracy(runs["one"])) <= 0.01


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_the_job_trains_on_a_gpu_as_on_the_cpu(job, tmp_path):
    out, on_cpu = job
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    cache = out.parent / "cache"  # the CPU run's simulations
    argv = ["--config", str(config), "--output-dir", str(tmp_path / "gpu"), "--data.cache_dir"]
    on_gpu = main([*argv, str(cache), "--trainer.accelerator", "gpu", "--trainer.devices", "1"])
    # float32 on another device: the same classes within a case per test set.
    for name, rows in on_cpu["noise_aware"].items():
        for a, b in zip(
            rows["fixed_noise"], on_gpu["noise_aware"][name]["fixed_noise"], strict=True
        ):
            assert abs(a["accuracy"] - b["accuracy"]) <= 1.0 / on_cpu["num_test"] + 1e-9


def test_the_job_on_a_dask_cluster_gives_the_same_model(job, tmp_path, monkeypatch):
    import torchreal.sim._backends as structure_module
    from torchreal.sim.dask import dask_client

    out, here = job
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    sent = []
    run_chunks = structure_module.run_chunks

    def counted(structure, torques, executor, chunk, on_chunk):
        sent.append((dask_client(executor) is not None, len(torques)))
        return run_chunks(structure, torques, executor, chunk, on_chunk)

    monkeypatch.setattr(structure_module, "run_chunks", counted)
    argv = ["--config", str(config), "--output-dir", str(tmp_path / "out")]
    there = main(
        [*argv, "--data.cache_dir", str(tmp_path / "cache"), "--data.scheduler", "local:2"]
    )
    # The dichotomy and the test sets were simulated on the cluster, from scratch.
    assert sent and all(on_cluster for on_cluster, _ in sent)
    assert sum(n for _, n in sent) == here["partition"]["simulations"] + 4 * here["num_test"]
    assert there["partition"]["simulations"] == here["partition"]["simulations"]
    for variant in ("noise_aware", "faithful"):
        assert there[variant] == here[variant]
    a = Partition.load(out / "partition.json")
    b = Partition.load(tmp_path / "out" / "partition.json")
    same = ("knots", "lower", "upper", "tree", "variations", "threshold")  # info: wall time
    assert {k: a.to_dict()[k] for k in same} == {k: b.to_dict()[k] for k in same}
