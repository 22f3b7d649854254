"""Simulating on a real Dask cluster (two worker processes on the loopback) and on executors."""

import functools
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from tests.sim.conftest import make_cantilever
from torchreal.data import ResponseCache, cache_key
from torchreal.features import log_power_features
from torchreal.patterns import dichotomy
from torchreal.sim import SimulationError, close_client, connect_scheduler, default_window


@pytest.fixture(scope="module")
def client():
    client = connect_scheduler("local:2")  # two single-threaded worker processes, loopback
    yield client
    close_client(client)


@pytest.fixture(scope="module")
def patterns(short_station):
    return short_station.parameter_space.sample(24, np.random.default_rng(11))


@pytest.fixture(scope="module")
def local(short_station, patterns):
    return short_station.simulate(patterns)


@pytest.mark.slow  # a cluster of two worker processes: seconds to start
@pytest.mark.parametrize("chunk_size", [None, 1, 7, 24])
def test_the_cluster_gives_the_local_responses_bit_for_bit(
    client, short_station, patterns, local, chunk_size
):
    for executor in (client, client.get_executor()):
        got = short_station.simulate(patterns, executor=executor, chunk_size=chunk_size)
        np.testing.assert_array_equal(got, local)


@pytest.mark.slow  # a cluster of two worker processes: seconds to start
def test_chunks_come_back_in_place_and_errors_name_the_pattern(client, short_station, patterns):
    seen = []
    short_station.simulate(
        patterns, executor=client, chunk_size=5, on_chunk=lambda o, b: seen.append((o, len(b)))
    )
    assert sorted(seen) == [(0, 5), (5, 5), (10, 5), (15, 5), (20, 4)]
    steep = short_station.parameter_space.upper.copy()
    with pytest.raises(ValueError, match="pattern 2"):  # validated before anything is sent
        short_station.simulate(np.stack([steep, steep, -steep]), executor=client)
    with pytest.raises(ValueError, match="chunk_size"):
        short_station.simulate(patterns, executor=client, chunk_size=0)


@pytest.mark.slow  # a cluster of two worker processes: seconds to start
def test_a_worker_killed_mid_run_costs_no_result(client, short_station, local):
    many = np.concatenate([short_station.parameter_space.sample(24, np.random.default_rng(11))] * 2)
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(offset, block):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys] or list(pids)
        killed.append(pids[busy[0]])
        os.kill(pids[busy[0]], signal.SIGKILL)

    got = short_station.simulate(many, executor=client, chunk_size=2, on_chunk=kill_a_busy_worker)
    np.testing.assert_array_equal(got, np.concatenate([local, local]))
    assert killed
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed one
    deadline = time.monotonic() + 60
    while killed[0] in client.run(os.getpid).values() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert killed[0] not in client.run(os.getpid).values()


@pytest.mark.slow  # a cluster of two worker processes: seconds to start
def test_a_diverged_simulation_on_a_worker_is_raised_here(client):
    # Unchecked steepness: the last pattern drives RK4 far past its stability limit.
    reckless = make_cantilever(max_step_ratio=np.inf, upper=lambda x: 1e9 * x, nthread=1)
    torques = np.stack([0.5 * reckless.knots] * 3 + [1e5 * reckless.knots])
    with ThreadPoolExecutor(1) as pool:
        for executor in (client, pool):
            with pytest.raises(SimulationError, match=r"pattern 3 .* diverged"):
                reckless.simulate(torques, executor=executor, chunk_size=1)


@pytest.mark.slow  # a cluster of two worker processes: seconds to start
def test_the_dichotomy_on_the_cluster_is_the_local_one(client, short_station):
    features = functools.partial(
        log_power_features, dt=short_station.dt, window=default_window(short_station)
    )
    options = dict(samples_per_region=8, max_regions=3, features=features, seed=3)
    here = dichotomy(short_station.parameter_space, short_station.simulate, **options)
    there = dichotomy(
        short_station.parameter_space,
        functools.partial(short_station.simulate, executor=client),
        **options,
    )
    np.testing.assert_array_equal(there.responses, here.responses)
    assert there.partition.to_dict()["tree"] == here.partition.to_dict()["tree"]
    assert there.info["structure"] == short_station.fingerprint


def test_a_stopped_cached_run_keeps_the_chunks_done_in_any_order(
    tmp_path, short_station, patterns, local
):
    cache = ResponseCache(tmp_path, block=1)
    original = short_station.simulate

    def out_of_order(torques, on_chunk=None, **kwargs):
        # As a cluster may: the chunks at 18 and 6 finish, then the run is lost.
        responses = original(torques)
        for offset in (18, 6):
            on_chunk(offset, responses[offset : offset + 6])
        raise KeyboardInterrupt("the cluster went away")

    short_station.simulate = out_of_order
    try:
        with pytest.raises(KeyboardInterrupt):
            cache.simulate(short_station, patterns)
    finally:
        del short_station.simulate
    _, partial = cache.paths(cache_key(short_station, patterns))
    with np.load(partial, allow_pickle=False) as file:
        rows = file["rows"]
        np.testing.assert_array_equal(file["responses"], local[rows])
    np.testing.assert_array_equal(rows, [*range(6, 12), *range(18, 24)])
    # The rerun simulates the two gaps only, on two threads, and puts every row in its place.
    asked = []

    def counted(torques, **kwargs):
        asked.append(np.asarray(torques).copy())
        return original(torques, **kwargs)

    short_station.simulate = counted
    try:
        with ThreadPoolExecutor(2) as pool:
            got = cache.simulate(short_station, patterns, executor=pool)
    finally:
        del short_station.simulate
    np.testing.assert_array_equal(got, local)
    assert len(asked) == 1
    np.testing.assert_array_equal(asked[0], patterns[[*range(6), *range(12, 18)]])
    assert not partial.exists()


def test_connect_scheduler(monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    assert connect_scheduler(None) is None
    with pytest.raises(ValueError, match="local:N"):
        connect_scheduler("local:zero")
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:9")
    with pytest.raises(OSError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        connect_scheduler(None, timeout=0.5)
