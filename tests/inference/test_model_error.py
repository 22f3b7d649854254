"""Refine's simulated nuisances: the release's amplitude, and a config's stiffness group."""

import dataclasses
import json

import numpy as np
import pytest

from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.inference import refine
from torchreal.inference.nuisance import NUISANCES
from torchreal.model import load_model
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

CONFIGS = {
    "station": {"station": {"duration": 8.0}},
    "appendage": {"appendage": {"duration": 10.0}},
}


def _grouped(description: StructureDescription) -> StructureDescription:
    """The description with every joint that has a spring named as its model-error group."""
    springs = description.build(nthread=1).springs
    options = {**description.options, "model_error": {"stiffness": list(springs)}}
    return dataclasses.replace(description, options=options)


@pytest.fixture(scope="module", params=list(CONFIGS))
def model(request, tmp_path_factory):
    description = StructureDescription.from_config(CONFIGS[request.param])
    directory = tmp_path_factory.mktemp(request.param)
    _, _, structure = write_model_dir(directory, _grouped(description))
    return {
        "dir": directory,
        "loaded": load_model(directory),
        "structure": structure,
        "stiffer": description.perturbed(stiffness=1.02).build(nthread=1),
    }


def _noisy(signal, seed):
    return signal + signal.std() / 30 * np.random.default_rng(seed).standard_normal(signal.size)


def test_the_config_names_a_stiffness_group_refine_fits(model):
    loaded, structure = model["loaded"], model["structure"]
    joints, bounds = loaded.structure.model_error
    assert joints == structure.springs and bounds == (0.9, 1.1)
    theta = loaded.partition.regions[2].centre
    record = _noisy(model["stiffer"].simulate(theta), seed=5)
    fit = refine(record, loaded, structure=structure, nuisance=True)
    # The group takes the frequency scale's place, and reads the springs' 2 % exactly.
    assert fit.nuisance.names == ("gain", "offset", "shift", "stiffness")
    assert fit.converged and not fit.misfit and fit.misfit_ratio < 1.1
    assert fit.nuisance["stiffness"] == pytest.approx(1.02, abs=2e-3)
    assert fit.class_index == loaded.partition.classify(theta[None])[0]
    low, high = fit.nuisance.band(0.99)
    assert low[3] <= 1.02 <= high[3]
    # The frequency scale stands in for it, and leaves the knot values farther off: it
    # scales the damping's decay with the periods, the springs do not.
    scaled = refine(record, loaded, structure=structure, nuisance=list(NUISANCES))
    error = np.abs(fit.values / theta - 1).max()
    assert error < np.abs(scaled.values / theta - 1).max()


def test_refine_fits_the_release_amplitude(model):
    loaded, structure = model["loaded"], model["structure"]
    theta = loaded.partition.regions[1].centre
    record = _noisy(structure.perturbed(release=1.3).simulate(theta), seed=9)
    fit = refine(record, loaded, structure=structure, nuisance=["amplitude", "offset", "shift"])
    assert fit.nuisance.names == ("offset", "shift", "amplitude")
    assert fit.converged and not fit.misfit
    assert fit.nuisance["amplitude"] == pytest.approx(1.3, rel=0.01)
    encoded = json.loads(json.dumps(fit.to_dict()))["nuisance"]
    assert set(encoded) == {"offset", "shift", "amplitude", "phase"}
    # The release's phase is the shift, in degrees of the dominant mode's period.
    phase, shift = encoded["phase"], encoded["shift"]
    assert phase["of"] == "shift" and np.sign(phase["estimate"]) == np.sign(shift["estimate"])
    with pytest.raises(KeyError, match="'gain' was not fitted"):
        fit.nuisance["gain"]
    # What the fit simulated: the structure released 1.3 times as far, to the noise.
    simulated = fit.fitted_structure(structure).simulate(fit.values)
    predicted = fit.nuisance.predict(simulated, structure.dt)
    valid = slice(50, -50)  # the samples a shift may move past the ends
    noise = np.std(record - structure.perturbed(release=1.3).simulate(theta))
    assert np.std((record - predicted)[valid]) < 1.1 * noise


def test_nuisances_are_named_from_a_known_list(model):
    loaded, structure = model["loaded"], model["structure"]
    record = structure.simulate(loaded.partition.regions[0].centre)
    with pytest.raises(ValueError, match=r"unknown \['tilt'\]"):
        refine(record, loaded, structure=structure, nuisance=["gain", "tilt"])
    with pytest.raises(ValueError, match="at most once"):
        refine(record, loaded, structure=structure, nuisance=["gain", "gain"])
    with pytest.raises(TypeError, match="list of nuisance names"):
        refine(record, loaded, structure=structure, nuisance="gain")


def test_a_group_is_checked_when_the_config_is_read(tmp_path):
    base = {"appendage": {"duration": 10.0}}
    with pytest.raises(ValueError, match=r"'tip' is not a joint of it.*\['root', 'bend1'"):
        StructureDescription.from_config(
            {"appendage": {**base["appendage"], "model_error": {"stiffness": ["tip"]}}}
        )
    with pytest.raises(ValueError, match="must hold 1 between two positive factors"):
        StructureDescription.from_config(
            {
                "appendage": {
                    **base["appendage"],
                    "model_error": {"stiffness": ["root"], "bounds": [1.05, 1.2]},
                }
            }
        )
    with pytest.raises(TypeError, match="model_error must be a mapping"):
        StructureDescription.from_config(
            {"appendage": {**base["appendage"], "model_error": {"mass": ["root"]}}}
        )
    grouped = StructureDescription.from_config(
        {
            "appendage": {
                **base["appendage"],
                "model_error": {"stiffness": ["root", "bend1"], "bounds": [0.95, 1.05]},
            }
        }
    )
    assert grouped.model_error == (("root", "bend1"), (0.95, 1.05))
    # What refine may fit is not the structure: the same responses, the same fingerprint.
    plain = StructureDescription.from_config(base)
    assert grouped.build(nthread=1).fingerprint == plain.build(nthread=1).fingerprint


def test_the_command_line_names_the_nuisances(model, tmp_path, capsys):
    loaded, structure = model["loaded"], model["structure"]
    signal = structure.perturbed(release=1.2).simulate(loaded.partition.regions[0].centre)
    path = tmp_path / "record.csv"
    np.savetxt(path, np.column_stack([structure.time, signal]), delimiter=",")
    argv = ["realize", "--model", str(model["dir"]), str(path), "--refine"]
    assert cli([*argv, "--nuisances", "amplitude,shift", "--json"]) == 0
    refined = json.loads(capsys.readouterr().out)["refined"]
    assert refined["nuisance"]["amplitude"]["estimate"] == pytest.approx(1.2, rel=0.01)
    assert cli([*argv, "--nuisances", "amplitude,shift"]) == 0
    assert "amplitude 1.2" in capsys.readouterr().out
    assert cli([*argv, "--nuisances", "amplitude,shift", "--plot", str(tmp_path / "a.png")]) == 0
    assert (tmp_path / "a.png").stat().st_size > 0
    with pytest.raises(SystemExit) as refused:  # argparse's own exit, no traceback
        cli([*argv, "--nuisances", "amplitude,tilt"])
    assert refused.value.code == 2
    assert "error: argument --nuisances: unknown ['tilt']" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:
        cli([*argv, "--nuisance", "--nuisances", "gain"])
    assert "not allowed with argument --nuisance" in capsys.readouterr().err
