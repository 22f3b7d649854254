"""refine: the simulator-in-the-loop fit, its Laplace band and class probabilities; the rounds."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy import stats

from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.data import ProportionalNoise
from torchreal.inference import TruncatedGaussian, laplace_covariance, refine, refine_rounds
from torchreal.inference.refinement import (
    _settled,
    calibrated_threshold,
    default_budget,
    envelope_window,
)
from torchreal.model import load_model
from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree
from torchreal.sim import SpaceStation, StructureDescription, default_window

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")
NUM_SAMPLES = 800


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    torch.set_num_threads(1)
    directory = tmp_path_factory.mktemp("model")
    designed, _, structure = write_model_dir(
        directory, StructureDescription.station(duration=NUM_SAMPLES * 0.01)
    )
    return {"dir": directory, "loaded": load_model(directory), "structure": structure}


@pytest.fixture(scope="module")
def patterns(model):
    space = model["loaded"].partition.space
    return space.sample(6, np.random.default_rng(11))


def _box_masses(partition, mean, std):
    """(C,) each class's mass under independent N(mean_k, std_k^2) truncated to the space.

    A class is a box, so its mass is a product over the knots of normal CDF differences.
    """
    space = partition.space

    def mass(lower, upper):
        return np.prod(stats.norm.cdf((upper - mean) / std) - stats.norm.cdf((lower - mean) / std))

    return np.array([mass(r.lower, r.upper) for r in partition.regions]) / mass(
        space.lower, space.upper
    )


def test_a_noiseless_record_is_recovered_within_the_budget(model, patterns):
    partition = model["loaded"].partition
    space = partition.space
    width = space.upper - space.lower
    # Three patterns, and the first moved to one posterior width inside a cut of its class,
    # where the class probabilities split between the two sides.
    region = partition.regions[partition.classify(patterns[0])[0]]
    axis = int(np.argmax(region.lower > space.lower + 1e-9 * width))
    assert region.lower[axis] > space.lower[axis]  # a cut, not the space's bound
    near_cut = patterns[0].copy()
    near_cut[axis] = region.lower[axis] + 1e-3 * width[axis]
    for n, theta in enumerate([*patterns[:3], near_cut]):
        record = model["structure"].simulate(theta)
        result = refine(record, model["loaded"], structure=model["structure"])
        assert result.simulations <= 60
        np.testing.assert_allclose(result.values, theta, atol=1e-4 * space.upper.max())
        if n < 3:
            assert result.class_index == partition.classify(theta)[0]
        # Without noise the posterior is the fit's resolution, 1e-3 of each range (the
        # Laplace part is rounding): its class masses by the normal CDF, against the 8000
        # samples' class frequencies.
        std = np.sqrt(np.diag(result.covariance) + (1e-3 * width) ** 2)
        exact = _box_masses(partition, result.values, std)
        error = np.abs(result.class_probabilities - exact)
        np.testing.assert_array_less(error, 4 * np.sqrt(exact * (1 - exact) / 8000) + 1e-3)
        assert result.converged and not result.misfit
    assert 0.1 < exact.max() < 0.95  # the near-cut pattern's mass did split


def test_under_noise_the_band_and_the_noise_level_are_honest(model, patterns):
    std = 2e-5  # about SNR 50 on this short station
    space = model["loaded"].partition.space
    rng = np.random.default_rng(3)
    inside, estimates = [], []
    for theta in patterns:
        clean = model["structure"].simulate(theta)
        record = clean + std * rng.standard_normal(clean.size)
        result = refine(record, model["loaded"], structure=model["structure"])
        lower, upper = result.band(0.9)
        # The band holds the estimate, also when it sits on a bound (a one-sided band).
        slack = 1e-3 * (space.upper - space.lower)
        assert np.all(np.isfinite(lower)) and np.all(lower <= result.values + slack)
        assert np.all(result.values <= upper + slack)
        inside.append((lower <= theta) & (theta <= upper))
        estimates.append(result.noise_std)
        assert 0.5 < result.misfit_ratio < 2.0 and not result.misfit
    # 24 knot values are too few for the band's coverage: the slow test below counts 256.
    assert np.mean(inside) >= 20 / 24
    assert np.median(estimates) == pytest.approx(std, rel=0.1)


@pytest.mark.slow
def test_the_band_holds_94_percent_of_the_true_knot_values(model):
    """The README's figure for refine's 90 % band, 94 % (aim 85-95 %), on 64 records here.

    Measured 240 of 256 knot values, 93.75 %: within the README's rounding to the per cent.
    """
    std = 2e-5
    rng = np.random.default_rng(3)
    inside = []
    for theta in model["loaded"].partition.space.sample(64, np.random.default_rng(11)):
        clean = model["structure"].simulate(theta)
        record = clean + std * rng.standard_normal(clean.size)
        lower, upper = refine(record, model["loaded"], structure=model["structure"]).band(0.9)
        inside.append((lower <= theta) & (theta <= upper))
    assert 0.935 <= np.mean(inside) <= 0.95


def test_a_record_the_model_cannot_explain_is_flagged(model, patterns):
    clean = model["structure"].simulate(patterns[0])
    clipped = np.clip(clean, -0.4 * np.abs(clean).max(), 0.4 * np.abs(clean).max())
    assert refine(clipped, model["loaded"], structure=model["structure"]).misfit
    other = SpaceStation(duration=NUM_SAMPLES * 0.01, slew_duration=9.0, nthread=1)
    result = refine(other.simulate(patterns[0]), model["loaded"], structure=model["structure"])
    assert result.converged and result.misfit and result.misfit_ratio > 3.0


def test_the_misfit_threshold_is_the_models_calibrated_one(model, patterns):
    loaded, structure = model["loaded"], model["structure"]
    recorded = loaded.calibration.misfit_threshold
    assert recorded is not None and 1.0 < recorded < 1.2
    assert loaded.calibration.misfit_false_alarm == 0.01
    clean = structure.simulate(patterns[2])
    record = clean + 2e-5 * np.random.default_rng(8).standard_normal(clean.size)
    result = refine(record, loaded, structure=structure)
    assert result.misfit_threshold == recorded
    assert result.to_dict()["misfit_threshold"] == recorded
    # A directory written before the calibration recorded one: measured on the class centres,
    # as the training job measures it on its responses.
    old = dataclasses.replace(
        loaded,
        calibration=dataclasses.replace(
            loaded.calibration, misfit_threshold=None, misfit_false_alarm=None
        ),
    )
    measured = calibrated_threshold(old, structure)
    assert measured == pytest.approx(recorded, abs=0.05)
    assert refine(record, old, structure=structure).misfit_threshold == measured
    # A record in another unit is refused before any simulation.
    with pytest.raises(ValueError, match="more than a factor 10 away"):
        refine(1000 * record, loaded, structure=structure)


def test_the_budget_is_kept(model, patterns):
    record = model["structure"].simulate(patterns[1])
    result = refine(record, model["loaded"], structure=model["structure"], max_simulations=7)
    assert result.simulations <= 7
    # Out of budget is said as such, not as a misfit, however large the residual so far.
    assert not result.converged and not result.misfit
    strict = refine(
        record,
        model["loaded"],
        structure=model["structure"],
        max_simulations=7,
        misfit_threshold=0.5 * result.misfit_ratio,
    )
    assert not strict.converged and not strict.misfit
    assert result.to_dict()["converged"] is False
    assert default_budget(4) == 60 and default_budget(7) == 96  # 12 (K + 1)
    # Settled only when a small step or gradient stopped the solver, not when it gave up.
    for reason, settled in [
        ("norm(dx) < tol.", True),
        ("norm(gradient) < tol.", True),
        ("insufficient reduction.", False),
        ("factorization failed.", False),
        ("maximum iterations reached.", False),
    ]:
        assert _settled(f"Terminated after 3 iterations: {reason} y: 0.1") is settled
    assert not _settled("")  # the budget ran out: no report
    with pytest.raises(ValueError, match="max_simulations must be an integer >= 2"):
        refine(record, model["loaded"], max_simulations=1)
    with pytest.raises(ValueError, match="noise must be 'white' or 'proportional'"):
        refine(record, model["loaded"], noise="pink")


def test_the_fit_raises_its_regulariser_by_torchreals_factor(model, patterns, monkeypatch):
    # A rejected trial step costs a simulation: the regulariser climbs by 10**0.5 per step,
    # not mujoco.minimize's 10**0.1 (benchmarks/refine_regulariser.py measures the two).
    from torchreal.inference import refinement

    seen = []
    solve = refinement.minimize.least_squares

    def spy(*args, **kwargs):
        seen.append(kwargs.get("mu_factor"))
        return solve(*args, **kwargs)

    monkeypatch.setattr(refinement.minimize, "least_squares", spy)
    record = model["structure"].simulate(patterns[2])
    refine(record, model["loaded"], structure=model["structure"])
    assert seen and set(seen) == {refinement.MU_FACTOR} and refinement.MU_FACTOR == 10**0.5


def test_an_executor_runs_the_fits_batches_with_the_same_result(model, patterns):
    from concurrent.futures import ThreadPoolExecutor

    class Counting(ThreadPoolExecutor):
        tasks = 0

        def submit(self, *args, **kwargs):
            Counting.tasks += 1
            return super().submit(*args, **kwargs)

    record = model["structure"].simulate(patterns[2])
    here = refine(record, model["loaded"], structure=model["structure"], max_simulations=12)
    with Counting(2) as pool:
        there = refine(
            record, model["loaded"], structure=model["structure"], max_simulations=12, executor=pool
        )
    assert Counting.tasks > 0  # the batches went to the executor
    np.testing.assert_array_equal(there.values, here.values)
    assert there.simulations == here.simulations and there.class_index == here.class_index


def test_proportional_noise_estimates_the_level(model, patterns):
    window = envelope_window(model["loaded"], model["structure"])
    clean = torch.from_numpy(model["structure"].simulate(patterns[2]))
    noisy = ProportionalNoise(0.1, floor=1e-9, window_samples=window)(
        clean, torch.Generator().manual_seed(0)
    )
    result = refine(
        noisy.numpy(), model["loaded"], structure=model["structure"], noise="proportional"
    )
    assert result.noise_std == pytest.approx(0.1, rel=0.15)


def test_the_envelope_window_is_the_one_the_manifest_records(model, patterns):
    loaded, structure = model["loaded"], model["structure"]
    recorded = loaded.feature_options["window"]
    assert envelope_window(loaded, structure) == round(recorded / loaded.dt) == 136
    # A directory from before the manifest kept the features: the structure's own window.
    older = dataclasses.replace(
        loaded, manifest={k: v for k, v in loaded.manifest.items() if k != "features"}
    )
    assert envelope_window(older, structure) == round(default_window(structure) / loaded.dt)
    # The window the manifest records is the one the fit weighs the record with.
    shorter = dataclasses.replace(
        loaded, manifest={**loaded.manifest, "features": {**loaded.feature_options, "window": 0.2}}
    )
    assert envelope_window(shorter, structure) == 20
    clean = torch.from_numpy(structure.simulate(patterns[2]))
    noisy = ProportionalNoise(0.1, 1e-9, 136)(clean, torch.Generator().manual_seed(0)).numpy()
    options = {"structure": structure, "noise": "proportional", "max_simulations": 12}
    assert refine(noisy, loaded, **options).noise_std != refine(noisy, shorter, **options).noise_std


def test_laplace_covariance_is_the_exact_posterior_of_a_linear_model():
    rng = np.random.default_rng(0)
    jacobian = rng.standard_normal((200, 3))
    scale = np.array([2.0, 0.5, 4.0])
    covariance = laplace_covariance(jacobian, 0.3, scale)
    # In theta = scale * z, a linear model's posterior covariance is s^2 (J_theta^T J_theta)^-1.
    j_theta = jacobian / scale
    np.testing.assert_allclose(covariance, 0.3 * np.linalg.inv(j_theta.T @ j_theta), rtol=1e-10)
    unseen = laplace_covariance(np.c_[jacobian[:, :2], np.zeros(200)], 0.3, scale)
    assert unseen[2, 2] > 1e5 * scale[2] ** 2  # a knot the response does not see: no information


def test_truncated_bands_match_the_truncated_normal_and_stay_finite_at_a_bound():
    lower, upper = np.zeros(2), np.ones(2)
    mean, std = np.array([0.0, 0.4]), np.array([0.2, 0.1])
    posterior = TruncatedGaussian.draw(mean, np.diag(std**2), lower, upper, samples=40000)
    low, high = posterior.band(0.9)
    # The estimate on a bound: the band runs from the bound to the 90 % quantile.
    at_bound = stats.truncnorm(0.0, 5.0, loc=0.0, scale=0.2)
    np.testing.assert_allclose([low[0], high[0]], [0.0, at_bound.ppf(0.9)], atol=0.01)
    # Well inside: the central interval.
    inside = stats.truncnorm(-4.0, 6.0, loc=0.4, scale=0.1)
    np.testing.assert_allclose([low[1], high[1]], inside.ppf([0.05, 0.95]), atol=0.01)
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    partition = Partition(PiecewiseLinearSpace([1.0, 2.0], lower, upper), tree, np.zeros(2), 1.0)
    probabilities = posterior.class_probabilities(partition)
    exact = stats.truncnorm(0, 5, loc=0, scale=0.2).cdf(0.5)
    assert probabilities[0] == pytest.approx(exact, abs=0.01)


def test_the_cli_adds_the_refined_fields(model, patterns, tmp_path, capsys):
    record = model["structure"].simulate(patterns[3])
    np.save(tmp_path / "record.npy", record)
    argv = ["realize", str(tmp_path / "record.npy"), "--model", str(model["dir"]), "--refine"]
    assert cli([*argv, "--json", "--level", "0.8"]) == 0
    refined = json.loads(capsys.readouterr().out)["refined"]
    keys = {"class_index", "class_lower", "class_upper", "probabilities", "knots", "estimate"}
    keys |= {"lower", "upper", "level", "simulations", "seconds", "converged", "misfit"}
    assert keys <= set(refined) and refined["level"] == 0.8 and refined["converged"] is True
    np.testing.assert_allclose(refined["estimate"], patterns[3], rtol=1e-3)
    # The dominant mode's damping ratio against the gimbal's rate amplitude, in rad/s.
    ratio = refined["damping_ratio"]
    assert ratio["unit"] == "rad/s" and ratio["level"] == 0.8 and len(ratio["amplitude"]) == 24
    assert ratio["amplitude"][-1] == pytest.approx(refined["knots"][-1])
    assert np.all(np.array(ratio["lower"]) <= np.array(ratio["upper"]))
    assert cli([*argv, "--plot", str(tmp_path / "refined.png")]) == 0
    out = capsys.readouterr().out
    assert "fitted curve at the knots, 90 % band" in out and "converged, residual" in out
    # The station's labels: the gimbal rate in mrad/s, the torque in N m.
    assert "gimbal rate (mrad/s)" in out and "estimate (N m)" in out and "m/s)" not in out
    table = out.split("gimbal rate amplitude (mrad/s)")[1].splitlines()[1:7]
    amplitudes = [float(line.split()[0]) for line in table]
    assert amplitudes[0] == pytest.approx(1e3 * 0.05 * refined["knots"][0], rel=1e-3)
    assert amplitudes[-1] == pytest.approx(1e3 * refined["knots"][-1], rel=1e-3)
    assert cli([*argv, "--max-simulations", "5"]) == 0  # one Jacobian, then no step
    assert "NOT CONVERGED - the budget of 5 simulations ran out" in capsys.readouterr().out
    assert (tmp_path / "refined.png").stat().st_size > 10_000
    assert cli([*argv, "--level", "1.5"]) == 2


def test_the_papers_rounds_narrow_the_band(model, patterns):
    record = model["structure"].simulate(patterns[4])
    result = refine_rounds(
        record,
        model["loaded"],
        rounds=2,
        samples_per_region=6,
        max_regions=4,
        structure=model["structure"],
    )
    widths = [entry["width"] for entry in result.history]
    assert len(widths) == 3 and widths[2] < widths[1] < widths[0]
    assert result.simulations == result.history[-1]["simulations"] <= 2 * 6 * 4
    assert np.all(result.lower <= result.upper)


def test_a_measured_record_is_refined_from_its_release(model, patterns):
    # 1.2 s of rest on an offset before the release, 2 s after the window: refined as the
    # model's own record once the release is given, the offset removed and the tail trimmed.
    theta = patterns[1]
    longer = SpaceStation(duration=NUM_SAMPLES * 0.01 + 2.0, nthread=2).simulate(theta)
    measured = np.r_[np.zeros(120), longer] + 0.1 * np.abs(longer).max()
    options = dict(structure=model["structure"], max_simulations=24)
    own = refine(longer[:NUM_SAMPLES], model["loaded"], **options)
    found = refine(measured, model["loaded"], detrend="offset", **options)
    assert found.initial.record.start == pytest.approx(1.2)
    np.testing.assert_allclose(found.values, own.values, rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match=r"expected a record of 800 samples .* from the release"):
        refine(measured, model["loaded"], start=4.0, **options)
    # The paper's rounds take the record as measured the same way.
    rounds = dict(rounds=1, samples_per_region=4, max_regions=2, structure=model["structure"])
    found = refine_rounds(measured, model["loaded"], detrend="offset", **rounds)
    own = refine_rounds(longer[:NUM_SAMPLES], model["loaded"], **rounds)
    assert found.initial.record.start == pytest.approx(1.2)
    np.testing.assert_allclose(found.lower, own.lower) and np.testing.assert_allclose(
        found.upper, own.upper
    )
