"""The emulated Bayes decision: against the exact posterior, on a structure not written by us."""

from importlib import resources

import numpy as np
import pytest

from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree
from torchreal.sim import StructureDescription

TIME = np.linspace(0.0, 4.0, 200)


def _quarters(lower=(0.0, 0.0), upper=(1.0, 1.0)):
    """The box cut at its middle on the first knot, each half at the middle of the second."""
    space = PiecewiseLinearSpace([1, 2], list(lower), list(upper))
    middle = [(lo + hi) / 2 for lo, hi in zip(lower, upper, strict=True)]
    tree = SplitTree()
    tree.split(0, 0, middle[0])
    tree.split(0, 1, middle[1])
    tree.split(1, 1, middle[1])
    return Partition(space, tree, np.zeros(4), 1.0)


def _decay(theta):
    """A decaying oscillation: the rate follows the first knot, rate and frequency the second."""
    theta = np.atleast_2d(theta)
    rate = 0.3 + 0.8 * theta[:, :1] + 0.3 * theta[:, 1:2] ** 2
    frequency = 1.0 + 0.1 * theta[:, 1:2]
    return np.exp(-rate * TIME) * np.sin(2 * np.pi * frequency * TIME)


def _exact_masses(record, std, partition, points=201):
    """The posterior's class masses by quadrature on a grid of the box (uniform prior)."""
    axis = np.linspace(0.0, 1.0, points)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    log_like = -np.sum((record - _decay(grid)) ** 2, axis=1) / (2 * std**2)
    weight = np.exp(log_like - log_like.max())
    masses = np.bincount(partition.classify(grid), weights=weight, minlength=4)
    return masses / masses.sum()


@pytest.fixture(scope="module")
def emulated():
    partition = _quarters()
    patterns = np.random.default_rng(0).random((400, 2))
    return EmulatedLikelihood.fit(partition, patterns, _decay(patterns), points=1 << 14)


def test_the_decision_and_masses_are_the_exact_posteriors(emulated):
    rng = np.random.default_rng(1)
    patterns = rng.random((24, 2))
    clean = _decay(patterns)
    std = 0.2 * float(np.sqrt(np.mean(clean**2)))  # SNR 5
    records = clean + std * rng.standard_normal(clean.shape)
    masses = np.exp(emulated.log_masses(records, noise_std=std))
    exact = np.stack([_exact_masses(r, std, emulated.partition) for r in records])
    assert np.allclose(masses.sum(axis=1), 1.0)
    assert np.mean(masses.argmax(axis=1) == exact.argmax(axis=1)) >= 0.95
    assert np.median(np.abs(masses - exact).max(axis=1)) < 0.03


def test_clean_records_away_from_the_faces_are_read_right(emulated):
    rng = np.random.default_rng(2)
    patterns = rng.random((100, 2))
    patterns = patterns[(np.abs(patterns - 0.5) > 0.03).all(axis=1)]
    predicted = emulated.predict(_decay(patterns))
    assert np.array_equal(predicted, emulated.partition.classify(patterns))


def test_the_noise_estimated_from_the_record_decides_as_the_true_one(emulated):
    rng = np.random.default_rng(3)
    clean = _decay(rng.random((40, 2)))
    std = 0.05 * float(np.sqrt(np.mean(clean**2)))
    records = clean + std * rng.standard_normal(clean.shape)
    known = emulated.predict(records, noise_std=std)
    assert np.mean(emulated.predict(records) == known) >= 0.95


def test_a_knot_of_zero_width_is_held_at_its_bound():
    space = PiecewiseLinearSpace([1, 2], [0.0, 0.5], [1.0, 0.5])
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    partition = Partition(space, tree, np.zeros(2), 1.0)
    rng = np.random.default_rng(4)
    patterns = np.column_stack([rng.random(100), np.full(100, 0.5)])
    emulated = EmulatedLikelihood.fit(partition, patterns, _decay(patterns), points=1 << 10)
    assert emulated.active.tolist() == [0] and emulated.points.shape == (1 << 10, 1)
    test = np.column_stack([[0.1, 0.4, 0.6, 0.9], np.full(4, 0.5)])
    assert emulated.predict(_decay(test)).tolist() == [0, 0, 1, 1]
    assert np.allclose(emulated.emulate(test), _decay(test), atol=1e-3)


def test_bad_arguments_are_refused(emulated):
    partition = emulated.partition
    patterns = np.random.default_rng(5).random((20, 2))
    responses = _decay(patterns)
    with pytest.raises(ValueError, match=r"patterns must have shape \(N, 2\)"):
        EmulatedLikelihood.fit(partition, patterns[:, :1], responses)
    with pytest.raises(ValueError, match=r"responses must have shape \(20, T\)"):
        EmulatedLikelihood.fit(partition, patterns, responses[:5])
    with pytest.raises(ValueError, match="must be finite"):
        EmulatedLikelihood.fit(partition, patterns, np.where(responses > 0.5, np.nan, responses))
    with pytest.raises(ValueError, match="at least 4 patterns"):
        EmulatedLikelihood.fit(partition, patterns[:3], responses[:3])
    with pytest.raises(ValueError, match="points must be an integer >= 2"):
        EmulatedLikelihood.fit(partition, patterns, responses, points=1)
    with pytest.raises(ValueError, match=r"energy must lie in \[0, 1\)"):
        EmulatedLikelihood.fit(partition, patterns, responses, energy=1.0)
    with pytest.raises(ValueError, match=r"records must have shape \(N, 200\)"):
        emulated.log_masses(responses[:, :50])
    with pytest.raises(ValueError, match="records must be finite"):
        emulated.log_masses(np.full((1, 200), np.inf))
    with pytest.raises(ValueError, match="noise_std must be finite and >= 0"):
        emulated.log_masses(responses, noise_std=-1.0)


def test_a_published_structure_is_read_from_its_simulations_alone():
    """Gymnasium's double pendulum, hung below its cart, the unknown at the lower hinge: the
    emulator of 96 simulations reads other patterns' records as the simulator's posterior
    would, right wherever they are not at a face."""
    gymnasium = pytest.importorskip("gymnasium", reason="the published models ship with gymnasium")
    mjcf = resources.files(gymnasium) / "envs" / "mujoco" / "assets"
    description = StructureDescription.from_config(
        {
            "mjcf": str(mjcf / "inverted_double_pendulum.xml"),
            "joints": ["hinge"],
            "sensors": ["qvel:hinge"],
            "initial": {"qpos": {"hinge": 2.94}},
            "knots": [0.25, 0.75],
            "upper": 2.0,
            "duration": 6.0,
        }
    )
    structure = description.build(nthread=1)
    space = structure.parameter_space
    partition = _quarters(space.lower, space.upper)
    rng = np.random.default_rng(6)
    width = space.upper - space.lower
    patterns = space.lower + width * rng.random((96, 2))
    emulated = EmulatedLikelihood.fit(
        partition, patterns, structure.simulate(patterns), points=1 << 12
    )
    unit = rng.random((24, 2))
    unit = unit[(np.abs(unit - 0.5) > 0.1).all(axis=1)]
    test = space.lower + width * unit
    clean = structure.simulate(test)
    truth = partition.classify(test)
    assert np.array_equal(emulated.predict(clean), truth)
    std = 0.1 * float(np.sqrt(np.mean(clean**2)))  # SNR 10
    noisy = clean + std * rng.standard_normal(clean.shape)
    assert np.mean(emulated.predict(noisy) == truth) >= 0.9


def test_the_arrays_a_model_directory_keeps_rebuild_the_same_decision():
    partition = _quarters()
    patterns = np.random.default_rng(7).random((120, 2))
    responses = _decay(patterns)
    fitted = EmulatedLikelihood.fit(partition, patterns, responses, points=1 << 10)
    arrays = EmulatedLikelihood.compress(partition, patterns, responses)
    assert sorted(arrays) == ["basis", "components", "mean", "patterns"]
    assert arrays["components"].shape == (120, fitted.num_components)
    rebuilt = EmulatedLikelihood.from_arrays(partition, arrays, points=1 << 10)
    records = _decay(np.random.default_rng(8).random((10, 2)))
    records += 0.02 * np.random.default_rng(9).standard_normal(records.shape)
    np.testing.assert_array_equal(rebuilt.log_masses(records), fitted.log_masses(records))
    with pytest.raises(ValueError, match="the emulator's arrays lack components"):
        EmulatedLikelihood.from_arrays(
            partition, {k: v for k, v in arrays.items() if k != "components"}
        )
    with pytest.raises(ValueError, match=r"the emulator's basis has shape \[3, 200\]"):
        EmulatedLikelihood.from_arrays(partition, {**arrays, "basis": arrays["basis"][:3]})
    with pytest.raises(ValueError, match="the emulator's arrays must be finite"):
        EmulatedLikelihood.from_arrays(partition, {**arrays, "mean": arrays["mean"] * np.nan})
