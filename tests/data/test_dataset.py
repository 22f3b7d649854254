"""SimulatedResponses: items, labels, per-epoch noise; the cache; the test-pattern sources."""

import functools
import warnings

import numpy as np
import pytest
import torch

from torchreal.data import (
    CacheWarning,
    GaussianNoise,
    RandomPatterns,
    ResponseCache,
    SimulatedResponses,
    SmoothCurves,
    cache_key,
)
from torchreal.features import log_power_features
from torchreal.patterns import dichotomy, piecewise_linear
from torchreal.sim import SpaceStation, default_window


@pytest.fixture(scope="module")
def station():
    return SpaceStation(duration=6.0, nthread=1)


@pytest.fixture(scope="module")
def partition(station):
    return dichotomy(
        station.parameter_space,
        station.simulate,
        features=functools.partial(
            log_power_features, dt=station.dt, window=default_window(station)
        ),
        samples_per_region=6,
        max_regions=3,
        seed=1,
    )


class Counting:
    """Wraps ``structure.simulate``, counting the patterns simulated; can fail on a chunk."""

    def __init__(self, structure, fail_on=None):
        self.structure, self.fail_on, self.calls, self.patterns = structure, fail_on, 0, 0
        self.chunks = 0
        self.original = structure.simulate

    def __call__(self, torques, on_chunk=None, **kwargs):
        self.calls += 1
        self.patterns += np.atleast_2d(torques).shape[0]

        def counted(offset, block):
            self.chunks += 1
            if self.chunks == self.fail_on:
                raise KeyboardInterrupt("interrupted")
            if on_chunk is not None:
                on_chunk(offset, block)

        return self.original(torques, on_chunk=counted, **kwargs)


def test_items_over_a_partition(station, partition):
    data = SimulatedResponses(station, partition, noise=GaussianNoise(std=1e-4), seed=3)
    assert len(data) == 18
    response, label = data[4]
    assert response.dtype == torch.float32 and response.shape == (600,)
    assert label.dtype == torch.int64 and label.item() == partition.labels[4]
    clean = torch.from_numpy(partition.responses[4]).float()
    assert (response - clean).std().item() == pytest.approx(1e-4, rel=0.2)
    torch.testing.assert_close(data[4][0], response, rtol=0, atol=0)  # same epoch, same noise
    data.set_epoch(1)
    assert not torch.equal(data[4][0], response)  # fresh noise
    frozen = SimulatedResponses(station, partition, noise=GaussianNoise(std=1e-4), frozen=True)
    first = frozen[2][0]
    frozen.set_epoch(7)
    torch.testing.assert_close(frozen[2][0], first, rtol=0, atol=0)
    with pytest.raises(IndexError):
        data[18]


def test_random_patterns_are_labelled_by_the_partition(station, partition):
    source = RandomPatterns(station.parameter_space, 5, seed=2)
    np.testing.assert_array_equal(
        source.patterns, RandomPatterns(station.parameter_space, 5, seed=2).patterns
    )
    data = SimulatedResponses(station, source, partition=partition)
    np.testing.assert_array_equal(data.labels.numpy(), partition.classify(source.patterns))
    torch.testing.assert_close(
        data.clean, torch.from_numpy(station.simulate(source.patterns)).float()
    )
    unlabelled = SimulatedResponses(station, source.patterns)
    assert (unlabelled.labels == -1).all()


def test_smooth_curves_are_inside_the_bounds_and_not_piecewise_linear(station):
    fine = SpaceStation(knots=np.linspace(0, 6e-4, 25)[1:], duration=6.0, nthread=1)
    curves = SmoothCurves(fine.parameter_space, station.parameter_space, 8, seed=0)
    assert curves.patterns.shape == (8, 24) and curves.label_patterns.shape == (8, 4)
    assert fine.parameter_space.contains(curves.patterns).all()
    np.testing.assert_array_equal(curves.label_patterns, curves.patterns[:, 5::6])
    # Between the coarse knots they leave the piecewise-linear interpolant of their knot values.
    coarse = piecewise_linear(station.knots, curves.label_patterns, fine.knots)
    assert np.abs(coarse - curves.patterns).max() > 0.05 * curves.patterns.max()
    assert SimulatedResponses(fine, curves).clean.shape == (8, 600)
    with pytest.raises(ValueError, match="must all be on the fine grid"):
        SmoothCurves(
            SpaceStation(knots=[1e-4, 6e-4], duration=1.0).parameter_space,
            station.parameter_space,
            2,
        )


def test_partition_of_another_structure_is_refused(partition):
    with pytest.raises(ValueError, match="another structure"):
        SimulatedResponses(SpaceStation(duration=6.0, slew_duration=5.0, nthread=1), partition)


def test_cache_reuses_resumes_and_rebuilds(station, tmp_path, monkeypatch):
    patterns = station.parameter_space.sample(10, np.random.default_rng(4))
    expected = station.simulate(patterns)
    cache = ResponseCache(tmp_path, block=4)

    # An interrupted first run (killed in its second chunk of 8) leaves the first behind...
    interrupted = Counting(station, fail_on=2)
    monkeypatch.setattr(station, "simulate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cache.simulate(station, patterns)
    final, partial = cache.paths(cache_key(station, patterns))
    assert partial.exists() and not final.exists()
    # ...and the next run simulates only the rest.
    resumed = Counting(station)
    monkeypatch.setattr(station, "simulate", resumed)
    np.testing.assert_array_equal(cache.simulate(station, patterns), expected)
    assert resumed.patterns == 2 and final.exists() and not partial.exists()

    # A finished cache is read, not simulated.
    again = Counting(station)
    monkeypatch.setattr(station, "simulate", again)
    data = SimulatedResponses(station, patterns, cache=tmp_path)
    assert again.calls == 0
    torch.testing.assert_close(data.clean, torch.from_numpy(expected).float())

    # Tampered: values changed, checksum kept. Rejected with a warning, then rebuilt.
    with np.load(final, allow_pickle=False) as file:
        arrays = {k: file[k] for k in file.files}
    arrays["responses"][3, 10] += 1.0
    np.savez(final, **arrays)
    with pytest.warns(CacheWarning, match="checksum"):
        np.testing.assert_array_equal(cache.simulate(station, patterns), expected)
    assert again.patterns == 10

    # Truncated: unreadable, rebuilt.
    final.write_bytes(final.read_bytes()[:100])
    with pytest.warns(CacheWarning, match="unreadable"):
        np.testing.assert_array_equal(cache.simulate(station, patterns), expected)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cache.simulate(station, patterns)  # healthy again: no warning
