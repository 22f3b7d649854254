"""Stiffness and damping realized together: a softening slider's two curves, and the job.

The slider is ``benchmarks/softening.py``'s (its spring softens 10 % by the release, its damper
is linear): the mass alone, its stiffness and its damping the unknown. Gymnasium's
``reacher.xml``, as it ships, goes through the training job with a stiffness at both hinges and
a damper at one.
"""

import json
import math
import shutil
from importlib import resources

import numpy as np
import pytest

from benchmarks import softening
from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.evaluation import equivalent_stiffness
from torchreal.inference import equivalent_mode, realize, refine, refine_rounds, refinement
from torchreal.lightning.job import main as train
from torchreal.model import load_model

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    """The pair's model directory, its structure, and a record of the truth at SNR 30."""
    workdir = tmp_path_factory.mktemp("together")
    description = softening.together_description(workdir)
    write_model_dir(workdir / "model", description)
    true_structure, true_values = softening.truth(workdir)
    clean = true_structure.simulate(true_values)
    rng = np.random.default_rng(2026)  # the benchmark's record
    record = clean + clean.std() / 30 * rng.standard_normal(clean.size)
    np.save(workdir / "record.npy", record)
    model = load_model(workdir / "model")
    return {"dir": workdir, "model": model, "structure": model.build_structure(), "record": record}


def test_refine_recovers_the_softening_spring_and_the_damper_together(slider):
    """The benchmark's claim (results/softening.json): the pair's time-domain fit gives the
    damping ratio against amplitude within 1 %, the aim being 5 %."""
    model, structure = slider["model"], slider["structure"]
    fit = refine(slider["record"], model, structure=structure)
    assert fit.converged and not fit.misfit, (fit.simulations, fit.misfit_ratio)
    assert fit.sizes == (4, 4) and fit.to_dict()["sizes"] == [4, 4]
    spring, damper = structure.parameter_space.split(fit.values)
    deflections, rates = structure.parameter_space.split(structure.knots)
    # Both curves: the spring at its knots within 0.5 %, the damper within 10 % (its first
    # knot, a rate the decay passes late, in the noise, is the least well read).
    np.testing.assert_allclose(spring, softening.spring_force(deflections), rtol=5e-3)
    np.testing.assert_allclose(damper, softening.C * rates, rtol=0.1)
    at = softening.X0 * np.geomspace(0.1, 0.95, 12)
    mode = equivalent_mode(structure, fit.knots, fit.values, fit.posterior.samples, amplitudes=at)
    omega = softening.frequency_at(at)
    zeta = softening.C / (2 * softening.MASS * omega)
    assert np.abs(mode.damping_ratio / zeta - 1).max() < 0.01
    np.testing.assert_allclose(mode.frequency, omega / (2 * math.pi), rtol=2e-3)
    np.testing.assert_allclose(mode.rate_amplitude, 2 * math.pi * mode.frequency * at)
    assert mode.unknown == "stiffness and damping" and mode.unit == "m"


def test_the_stages_pin_the_frequency_a_whole_record_fit_loses(tmp_path, monkeypatch):
    """A slider damped at 0.2 % of critical rings 160 cycles an e-fold: fitted on the whole
    record at once from its class centre, the phase slips; in stages, the fit reaches the
    noise."""
    monkeypatch.setattr(softening, "C", softening.C / 5)
    write_model_dir(tmp_path / "model", softening.together_description(tmp_path))
    model = load_model(tmp_path / "model")
    structure = model.build_structure()
    true_structure, true_values = softening.truth(tmp_path)
    clean = true_structure.simulate(true_values)
    record = clean + clean.std() / 30 * np.random.default_rng(0).standard_normal(clean.size)
    spent = {}
    stages = refinement._staged_start

    def recording(problem, z0, horizons, tolerance):
        before, budget = problem.simulations, problem.budget
        z = stages(problem, z0, horizons, tolerance)
        spent.update(stages=problem.simulations - before, left=budget - before, count=len(horizons))
        return z

    monkeypatch.setattr(refinement, "_staged_start", recording)
    staged = refine(record, model, structure=structure)
    assert staged.converged and not staged.misfit, staged.misfit_ratio
    # Three stages (1.6, 3.2 and 6.4 s of the 10 s record) spent at most half the budget.
    assert spent["count"] == 3 and 0 < spent["stages"] <= spent["left"] // 2, spent
    monkeypatch.setattr(refinement, "horizons", lambda num_samples, window: [])  # one stage
    whole = refine(record, model, structure=structure)
    assert whole.misfit_ratio > 10 * staged.misfit_ratio, (whole.misfit_ratio, staged.misfit_ratio)
    assert refinement.default_budget(8, staged=True) == 2 * refinement.default_budget(8) == 216


def test_the_equivalent_mode_of_a_linear_pair_is_the_oscillators_own(slider):
    """k and c as two linear curves: f = sqrt(k / m) / 2 pi and zeta = c / (2 sqrt(k m))."""
    structure = slider["structure"]
    space = structure.parameter_space
    k = 0.95 * softening.K0
    values = np.concatenate([k * space.knots[:4], softening.C * space.knots[4:]])
    mode = equivalent_mode(structure, space.knots, values, values[None].repeat(3, 0))
    np.testing.assert_allclose(mode.frequency, math.sqrt(k / softening.MASS) / (2 * math.pi))
    zeta = softening.C / (2 * math.sqrt(k * softening.MASS))
    # Past the damper's last knot its force is flat, so the ratio falls at the largest rates.
    below = mode.rate_amplitude < space.knots[-1]
    np.testing.assert_allclose(mode.damping_ratio[below], zeta, rtol=1e-3)
    assert np.all(mode.damping_ratio[~below] < zeta)
    assert equivalent_stiffness(space.knots[:4], values[:4], [0.01])[0] == pytest.approx(k)


def test_the_cli_reports_each_curve_in_its_own_units(slider, capsys, tmp_path):
    directory, record = slider["dir"], slider["dir"] / "record.npy"
    plot = tmp_path / "pair.png"
    assert cli(["realize", "--model", str(directory / "model"), str(record), "--refine",
                "--plot", str(plot)]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "stiffness band at the knots:" in out and "damping band at the knots:" in out
    assert "fitted stiffness curve at the knots, 90 % band:" in out
    assert "slide deflection (m)" in out and "slide rate (m/s)" in out and "(N)" in out
    assert "slide deflection amplitude (m)" in out and "frequency (Hz)" in out
    assert plot.stat().st_size > 10_000
    assert cli(["realize", "--model", str(directory / "model"), str(record), "--refine",
                "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result["sizes"] == [4, 4] and result["refined"]["sizes"] == [4, 4]
    assert len(result["knots"]) == len(result["refined"]["estimate"]) == 8
    ratio = result["refined"]["damping_ratio"]
    assert ratio["unknown"] == "stiffness and damping" and len(ratio["rate_amplitude"]) == 24


REACHER_JOB = """
repeats: 1
trainer: {max_epochs: 2, logger: false, enable_progress_bar: false}
data:
  structure:
    mjcf: reacher.xml                       # Gymnasium's, as it ships
    joints: [joint0, joint1]
    sensors: ["qvel:joint0"]
    initial: {qpos: {joint0: 0.3, joint1: -0.2}}
    duration: 8.0
    unknown:
      - {kind: stiffness, knots: [0.1, 0.2, 0.3, 0.4], lower: 20.0, upper: 60.0}
      - {kind: damping, joints: [joint1], knots: [0.5, 1.0, 1.5, 2.0], upper: 2.0}
  features: {window: 2.0}
  samples_per_region: 6
  max_regions: 3
  num_test: 6
  fine_knots: 8
  batch_size: 8
  progress: false
model: {exemplars_per_class: 2, copies: 1}
"""


def test_the_job_trains_a_published_model_on_two_curves(tmp_path, monkeypatch):
    pytest.importorskip("gymnasium", reason="the model ships with gymnasium (dev)")
    source = resources.files("gymnasium") / "envs" / "mujoco" / "assets" / "reacher.xml"
    shutil.copy(source, tmp_path / "reacher.xml")
    (tmp_path / "job.yaml").write_text(REACHER_JOB)
    monkeypatch.chdir(tmp_path)
    train(["--config", str(tmp_path / "job.yaml"), "--output-dir", str(tmp_path / "model")])
    model = load_model(tmp_path / "model")
    assert model.partition.space.sizes == (4, 4)
    assert [axes["y"] for axes in model.manifest["labels"]] == [
        "stiffness torque (N m)",
        "damping torque (N m)",
    ]
    assert (tmp_path / "model" / "classes.png").stat().st_size > 10_000
    structure = model.build_structure()
    theta = model.partition.regions[1].centre
    answer = realize(structure.simulate(theta), model)
    assert answer.sizes == (4, 4) and answer.to_dict()["sizes"] == [4, 4]
    assert answer.class_index == 1


def test_the_papers_rounds_narrow_the_box_of_both_curves(slider):
    model, structure = slider["model"], slider["structure"]
    rounds = refine_rounds(
        slider["record"], model, rounds=1, samples_per_region=4, max_regions=4, structure=structure
    )
    assert rounds.sizes == (4, 4) and rounds.simulations == 16
    assert rounds.history[1]["width"] < rounds.history[0]["width"]
    # The spring's last knot lies in the final box.
    spring = softening.spring_force(structure.knots[3])
    assert rounds.lower[3] <= spring <= rounds.upper[3]
