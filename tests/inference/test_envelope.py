"""Refine's phase-insensitive objective: the log-envelope, on a softening joint and on the boom."""

import json
import math

import numpy as np
import pytest

from benchmarks import softening
from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.inference import equivalent_mode, refine
from torchreal.model import load_model
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    """The softening benchmark's linear model of the mass on a spring, and its truth."""
    workdir = tmp_path_factory.mktemp("softening")
    softening.train(workdir / "model", softening.model_description(workdir))
    model = load_model(workdir / "model")
    true_structure, true_values = softening.truth(workdir)
    return {
        "model": model,
        "structure": model.build_structure(),
        "truth": (true_structure, true_values),
    }


@pytest.fixture(scope="module")
def boom(tmp_path_factory):
    """The appendage over 40 s: 13 windows of two periods of its 0.66 Hz mode."""
    directory = tmp_path_factory.mktemp("boom")
    description = StructureDescription.from_config({"appendage": {"duration": 40.0}})
    _, _, structure = write_model_dir(directory, description)
    return {"model": load_model(directory), "structure": structure}


@pytest.mark.parametrize("which", ["slider", "boom"])
def test_a_record_the_model_explains_is_recovered_and_accepted(which, request):
    setup = request.getfixturevalue(which)
    model, structure = setup["model"], setup["structure"]
    theta = model.partition.regions[1].centre
    clean = structure.simulate(theta)
    record = clean + clean.std() / 30 * np.random.default_rng(7).standard_normal(clean.size)
    fit = refine(record, model, structure=structure, objective="envelope")
    assert fit.converged and not fit.misfit, fit.misfit_ratio
    # Its misfit threshold is the chi-square one on the windows' degrees of freedom.
    assert 1.2 < fit.misfit_threshold < 2.0 and 0.6 < fit.misfit_ratio < fit.misfit_threshold
    seen = theta > 0.05 * structure.parameter_space.upper  # knots the decay reaches
    np.testing.assert_allclose(fit.values[seen], theta[seen], rtol=0.1)
    assert fit.noise_std == pytest.approx(clean.std() / 30, rel=0.25)
    assert fit.objective == "envelope" and fit.to_dict()["objective"] == "envelope"


def test_a_softening_joint_fitted_with_a_linear_spring_reads_its_damping(slider):
    """The benchmark's claim (results/softening.json): the envelope reads the damping ratio
    within 10 % at every amplitude, where the time series' phase drift throws the fit off."""
    true_structure, true_values = slider["truth"]
    clean = true_structure.simulate(true_values)
    record = clean + clean.std() / 30 * np.random.default_rng(2026).standard_normal(clean.size)
    deflections = softening.X0 * np.geomspace(0.1, 0.95, 12)
    omega = softening.frequency_at(deflections)
    zeta = softening.C / (2 * softening.MASS * omega)
    errors = {}
    for objective in ("time", "envelope"):
        fit = refine(
            record,
            slider["model"],
            structure=slider["structure"],
            objective=objective,
            max_simulations=120,
        )
        mode = equivalent_mode(
            slider["structure"],
            fit.knots,
            fit.values,
            fit.posterior.samples,
            amplitudes=omega * deflections,
        )
        errors[objective] = np.abs(mode.damping_ratio / zeta - 1).max()
    assert errors["envelope"] < 0.1 and errors["time"] > 0.5, errors


def test_the_envelope_objective_refuses_what_it_cannot_fit(slider):
    model, structure = slider["model"], slider["structure"]
    clean = structure.simulate(model.partition.regions[1].centre)
    record = clean + clean.std() / 30 * np.random.default_rng(1).standard_normal(clean.size)
    with pytest.raises(ValueError, match="objective must be 'time' or 'envelope'"):
        refine(record, model, structure=structure, objective="log-power")
    with pytest.raises(ValueError, match="objective='envelope' weighs its points by a white"):
        refine(record, model, structure=structure, objective="envelope", noise="proportional")
    # Buried in noise, the decay rises above it in too few windows to fit 4 knots.
    noisy = clean + 3 * clean.std() * np.random.default_rng(2).standard_normal(clean.size)
    with pytest.raises(ValueError, match=r"needs 10 windows of the decay above the noise"):
        refine(noisy, model, structure=structure, objective="envelope")


def test_the_command_line_takes_the_objective(slider, tmp_path, capsys):
    from torchreal.cli import main as cli

    structure = slider["structure"]
    signal = structure.simulate(slider["model"].partition.regions[0].centre)
    path = tmp_path / "record.csv"
    np.savetxt(path, np.column_stack([structure.time, signal]), delimiter=",")
    model_dir = str(slider["model"].directory)
    argv = ["realize", "--model", model_dir, str(path), "--refine", "--objective", "envelope"]
    assert cli([*argv, "--json"]) == 0
    refined = json.loads(capsys.readouterr().out)["refined"]
    assert refined["objective"] == "envelope" and math.isfinite(refined["misfit_ratio"])
