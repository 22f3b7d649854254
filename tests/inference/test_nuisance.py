"""The record's nuisances: the record model, and refine fitting them with the knot values."""

import json

import numpy as np
import pytest

from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.inference import refine
from torchreal.inference.nuisance import NUISANCES, FittedNuisances, RecordModel
from torchreal.model import load_model
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

DT = 0.01


def _wave(t):
    return np.exp(-0.1 * t) * np.sin(2 * np.pi * 0.8 * t)


def test_the_record_model_shifts_scales_and_offsets_the_simulation():
    t = DT * np.arange(1000)
    simulated = _wave(t)
    record_model = RecordModel.for_record(simulated, dt=DT, period=1.25)
    assert record_model.upper[2] == pytest.approx(1.25 / 4)  # a quarter period
    # The samples a shift or scale within the bounds maps past either end are left out.
    inside = t[record_model.valid]
    assert inside[0] == pytest.approx(0.33)  # 0.95 t - 0.3125 >= 0
    assert inside[-1] <= (t[-1] - 0.3125) / 1.05
    exact = record_model.apply(simulated, np.array([1.0, 0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(exact, simulated)
    # A whole-sample shift lands on the samples; a sub-sample shift and a frequency scale
    # follow the wave itself between them (the spline's error, (2 pi f dt)^4, is tiny).
    moved = record_model.apply(simulated, np.array([1.1, 0.2, 0.05, 1.0]))
    np.testing.assert_allclose(moved[:-5], 1.1 * simulated[5:] + 0.2, atol=1e-12)
    scaled = record_model.apply(simulated, np.array([1.0, 0.0, 0.003, 1.02]))
    v = record_model.valid
    np.testing.assert_allclose(scaled[v], _wave(1.02 * t + 0.003)[v], atol=1e-7)
    # The start: the least-squares gain and offset from the simulation to the record.
    start = record_model.initial(simulated, 0.8 * simulated - 0.01)
    np.testing.assert_allclose(start, [0.8, -0.01, 0.0, 1.0], atol=1e-12)
    assert record_model.initial(simulated, 5 * simulated)[0] == 2.0  # clipped to its bound
    with pytest.raises(ValueError, match="100 samples is too short for a shift of 1.25 s"):
        RecordModel.for_record(simulated[:100], dt=DT, period=5.0)


def test_the_fitted_nuisances_have_a_band_inside_their_bounds():
    fitted = FittedNuisances(
        values=np.array([1.1, 0.0, 0.01, 1.0]),
        std=np.array([0.01, 0.1, 0.001, 0.5]),
        lower=np.array([0.5, -0.1, -0.3, 0.95]),
        upper=np.array([2.0, 0.1, 0.3, 1.05]),
    )
    low, high = fitted.band(0.9)
    np.testing.assert_allclose(low[:1], 1.1 - 1.6449 * 0.01, rtol=1e-4)
    assert low[1] == -0.1 and high[3] == 1.05  # clipped
    assert fitted["gain"] == 1.1
    encoded = json.loads(json.dumps(fitted.to_dict()))
    assert list(encoded) == list(NUISANCES) and encoded["shift"]["bounds"] == [-0.3, 0.3]
    with pytest.raises(ValueError, match="level must lie in"):
        fitted.band(1.0)


@pytest.fixture(scope="module", params=["station", "appendage"])
def model(request, tmp_path_factory):
    config = {request.param: {"duration": 8.0 if request.param == "station" else 10.0}}
    description = StructureDescription.from_config(config)
    directory = tmp_path_factory.mktemp(request.param)
    _, _, structure = write_model_dir(directory, description)
    # The same structure, a little longer, for a record that starts after the release.
    duration = config[request.param]["duration"] + 0.2
    longer = StructureDescription.from_config({request.param: {"duration": duration}})
    stiffer = description.perturbed(stiffness=1.02)
    return {
        "dir": directory,
        "loaded": load_model(directory),
        "structure": structure,
        "longer": longer.build(nthread=1),
        "stiffer": stiffer.build(nthread=1),
    }


def test_refine_fits_a_gain_an_offset_and_a_late_trigger(model):
    loaded, structure = model["loaded"], model["structure"]
    theta = loaded.partition.regions[1].centre
    clean = model["longer"].simulate(theta)
    late = round(0.05 / DT)
    signal = clean[late : late + structure.num_samples]
    rng = np.random.default_rng(4)
    std = signal.std() / 30
    offset = 0.1 * signal.std()
    record = 1.1 * signal + offset + std * rng.standard_normal(signal.size)
    plain = refine(record, loaded, structure=structure)
    assert plain.nuisance is None and plain.to_dict()["nuisance"] is None
    assert plain.misfit  # a sensor and a trigger the model does not hold
    fit = refine(record, loaded, structure=structure, nuisance=True)
    assert fit.converged and not fit.misfit and fit.misfit_ratio < 1.1
    low, high = fit.nuisance.band(0.99)
    truth = np.array([1.1, offset, 0.05, 1.0])
    assert np.all((low <= truth) & (truth <= high)), (low, fit.nuisance.values, high)
    assert fit.nuisance["shift"] == pytest.approx(0.05, abs=2e-3)
    assert fit.class_index == loaded.partition.classify(theta[None])[0]
    # The knot block of the whole vector's posterior: as wide as the knots' alone, or wider.
    assert fit.covariance.shape == (4, 4)
    encoded = json.loads(json.dumps(fit.to_dict()))
    assert encoded["nuisance"]["gain"]["estimate"] == pytest.approx(1.1, abs=0.01)


def test_a_frequency_scale_absorbs_a_stiffness_two_percent_off(model):
    loaded, structure = model["loaded"], model["structure"]
    theta = loaded.partition.regions[2].centre
    signal = model["stiffer"].simulate(theta)
    record = signal + signal.std() / 30 * np.random.default_rng(5).standard_normal(signal.size)
    assert refine(record, loaded, structure=structure).misfit_ratio > 2.0
    fit = refine(record, loaded, structure=structure, nuisance=True)
    assert not fit.misfit and fit.misfit_ratio < 1.1
    assert fit.nuisance["frequency"] == pytest.approx(np.sqrt(1.02), abs=2e-3)


def test_the_command_line_reports_the_nuisances(tmp_path_factory, tmp_path, capsys):
    # The command line's wiring, on one structure: the station the fixture above also builds
    # (its directory is copied from this process's first build, not built again).
    directory = tmp_path_factory.mktemp("cli")
    _, _, structure = write_model_dir(directory, StructureDescription.station(duration=8.0))
    loaded = load_model(directory)
    signal = 1.2 * structure.simulate(loaded.partition.regions[0].centre)
    path = tmp_path / "record.csv"
    np.savetxt(path, np.column_stack([structure.time, signal]), delimiter=",")
    argv = ["realize", "--model", str(directory), str(path), "--refine", "--nuisance"]
    assert cli([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["refined"]["nuisance"]["gain"]["estimate"] == pytest.approx(1.2, abs=0.01)
    assert cli([*argv, "--plot", str(tmp_path / "fit.png")]) == 0
    out = capsys.readouterr().out
    assert "nuisances fitted, 90 % band: gain 1.2" in out and (tmp_path / "fit.png").stat().st_size
    fitted = FittedNuisances(
        values=np.array([1.2, 0.0, 0.0, 1.0]), std=np.zeros(4), lower=np.zeros(4), upper=np.ones(4)
    )
    np.testing.assert_allclose(fitted.predict(signal / 1.2, DT), signal)
    assert fitted.summary() == "gain 1.2, offset 0, shift 0 s, frequency x 1"
