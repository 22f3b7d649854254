"""The top-down dichotomy on an analytic response model, and once on the station."""

import functools

import numpy as np
import pytest

from torchreal.features import log_power_features
from torchreal.patterns import Dichotomy, Partition, PiecewiseLinearSpace, dichotomy, variation
from torchreal.sim import SpaceStation

SPACE = PiecewiseLinearSpace([1.0, 2.0, 3.0], [0.1, 0.1, 0.1], [1.0, 2.0, 3.0])
TIME = 0.01 * np.arange(600)
F = functools.partial(log_power_features, dt=0.01, window=1.36)  # two periods of 1.47 Hz


class CountingModel:
    """Damped 1.47 Hz responses whose decay rate depends on the knot values; counts its calls."""

    def __init__(self):
        self.calls, self.seen = 0, []

    def __call__(self, theta):
        theta = np.atleast_2d(theta)
        self.calls += 1
        self.seen.append(theta.copy())
        rate = 0.05 + 0.2 * theta[:, :1] + 0.05 * theta[:, 1:2] ** 2 + 0.01 * theta[:, 2:]
        return np.exp(-rate * TIME) * np.sin(2 * np.pi * 1.47 * TIME)


@pytest.fixture(scope="module")
def result():
    model = CountingModel()
    partition = dichotomy(
        SPACE, model, features=F, samples_per_region=12, relative_threshold=0.05, seed=3
    )
    return model, partition


def test_regions_are_disjoint_and_cover_the_space(result):
    _, partition = result
    theta = SPACE.sample(20000, np.random.default_rng(0))
    labels = partition.classify(theta)
    assert labels.min() >= 0 and labels.max() == partition.num_classes - 1
    for r, region in enumerate(partition.regions):
        mine = theta[labels == r]
        assert np.all(mine >= region.lower) and np.all(mine <= region.upper)
    volumes = [np.prod(r.upper - r.lower) for r in partition.regions]
    assert sum(volumes) == pytest.approx(np.prod(SPACE.upper - SPACE.lower), rel=1e-12)
    assert np.all(partition.classify(np.array([[5.0, 1.0, 1.0], [0.0, 1.0, 1.0]])) == -1)


def test_every_region_is_under_the_threshold(result):
    _, partition = result
    assert partition.num_classes > 3 and partition.info["converged"]
    for r in range(partition.num_classes):
        mine = partition.features[partition.labels == r]
        assert variation(mine) == pytest.approx(partition.variations[r])
        assert partition.variations[r] <= partition.threshold


def test_samples_are_reused_never_simulated_twice(result):
    model, partition = result
    simulated = np.concatenate(model.seen)
    assert simulated.shape[0] == partition.samples.shape[0] == 12 * partition.num_classes
    assert np.unique(simulated, axis=0).shape[0] == simulated.shape[0]
    np.testing.assert_array_equal(simulated, partition.samples)
    assert model.calls == partition.info["simulate_calls"]
    np.testing.assert_array_equal(partition.classify(partition.samples), partition.labels)
    assert np.all(np.bincount(partition.labels) == 12)


def test_deterministic_for_a_seed():
    one = dichotomy(
        SPACE, CountingModel(), features=F, samples_per_region=8, relative_threshold=0.1, seed=5
    )
    two = dichotomy(
        SPACE, CountingModel(), features=F, samples_per_region=8, relative_threshold=0.1, seed=5
    )
    other = dichotomy(
        SPACE, CountingModel(), features=F, samples_per_region=8, relative_threshold=0.1, seed=6
    )
    np.testing.assert_array_equal(one.samples, two.samples)
    assert one.tree.to_dict() == two.tree.to_dict()
    assert not np.array_equal(one.samples, other.samples)
    # The saved partition is the same bytes: its wall time is the dichotomy's, not the file's.
    assert one.partition.to_json() == two.partition.to_json()
    assert "seconds" not in one.info and one.seconds is not None and one.seconds >= 0


def test_max_regions_bounds_the_cost():
    partition = dichotomy(
        SPACE,
        CountingModel(),
        features=F,
        samples_per_region=8,
        relative_threshold=0.01,
        max_regions=5,
    )
    assert partition.num_classes == 5 and not partition.info["converged"]
    assert partition.samples.shape[0] == 40


def test_absolute_threshold_and_midpoint_split():
    partition = dichotomy(
        SPACE, CountingModel(), features=F, samples_per_region=8, threshold=1.0, split="midpoint"
    )
    assert partition.threshold == 1.0
    assert np.all(partition.variations <= 1.0)


def test_scatter_matrices_match_numpy(result):
    _, partition = result
    x, y = partition.features, partition.labels
    mean = x.mean(0)
    within = np.zeros((x.shape[1],) * 2)
    between = np.zeros_like(within)
    for c in range(partition.num_classes):
        xc = x[y == c]
        mc = xc.mean(0)
        within += (xc - mc).T @ (xc - mc)
        between += len(xc) * np.outer(mc - mean, mc - mean)
    np.testing.assert_allclose(
        partition.within_class_scatter, within / len(x), rtol=1e-10, atol=1e-12
    )
    np.testing.assert_allclose(
        partition.between_class_scatter, between / len(x), rtol=1e-10, atol=1e-12
    )


def test_save_and_load_round_trip_and_reject_tampering(result, tmp_path):
    _, designed = result
    path = designed.save(tmp_path / "partition.json")
    loaded = Dichotomy.load(path)
    for name in ("samples", "responses", "features", "labels"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(designed, name))
    assert loaded.seconds == designed.seconds  # kept beside, in the .npz
    theta = SPACE.sample(500, 1)
    np.testing.assert_array_equal(loaded.classify(theta), designed.classify(theta))
    for a, b in zip(loaded.regions, designed.regions, strict=True):
        np.testing.assert_array_equal(a.lower, b.lower)
    # The JSON beside the arrays is the partition alone, loadable as such.
    assert Partition.load(path).to_dict() == designed.partition.to_dict()
    with pytest.raises(ValueError, match="must end in .json"):
        designed.save(tmp_path / "partition.pkl")
    # Altered arrays: the checksum catches them.
    with np.load(tmp_path / "partition.npz", allow_pickle=False) as file:
        arrays = {k: file[k] for k in file.files}
    np.savez(tmp_path / "partition.npz", **{**arrays, "labels": np.zeros_like(arrays["labels"])})
    with pytest.raises(ValueError, match="do not match their SHA-256"):
        Dichotomy.load(path)
    # Arrays of another partition: refused, though each file is intact.
    other = dichotomy(SPACE, CountingModel(), features=F, samples_per_region=8, seed=9)
    other.save(tmp_path / "other.json")
    (tmp_path / "partition.npz").write_bytes((tmp_path / "other.npz").read_bytes())
    with pytest.raises(ValueError, match="belong to another partition"):
        Dichotomy.load(path)
    (tmp_path / "partition.npz").write_bytes(b"truncated")
    with pytest.raises(ValueError, match="cannot read"):
        Dichotomy.load(path)


def test_bad_arguments():
    with pytest.raises(ValueError, match="not both"):
        dichotomy(SPACE, CountingModel(), features=F, threshold=1.0, relative_threshold=0.1)
    with pytest.raises(ValueError, match="samples_per_region"):
        dichotomy(SPACE, CountingModel(), features=F, samples_per_region=2)
    with pytest.raises(ValueError, match="split must be"):
        dichotomy(SPACE, CountingModel(), features=F, split="random")


def test_dichotomy_of_the_station_records_its_fingerprint():
    station = SpaceStation(duration=6.0, nthread=1)
    partition = dichotomy(
        station.parameter_space, station.simulate, features=F, samples_per_region=6, max_regions=3
    )
    assert partition.num_classes == 3
    assert isinstance(partition, Dichotomy) and isinstance(partition.partition, Partition)
    assert partition.responses.shape == (18, 600)
    assert partition.features.shape == (18, 256)
    assert partition.info["structure"] == station.fingerprint


def test_figures(tmp_path):
    from torchreal.patterns.plots import plot_class_bands, plot_class_boxes

    partition = dichotomy(
        SPACE, CountingModel(), features=F, samples_per_region=12, relative_threshold=0.3
    )
    assert 3 <= partition.num_classes <= 12
    for plot in (plot_class_bands, plot_class_boxes):
        path = plot(partition, tmp_path / f"{plot.__name__}.png")
        assert path.stat().st_size > 10_000
