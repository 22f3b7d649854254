"""Records as measured: the release found, the window trimmed, offset and drift, sensor columns."""

import numpy as np
import pytest

from torchreal.inference import find_release, load_record, load_response, prepare_record
from torchreal.sim import SpaceStation, StructureDescription
from torchreal.sim.station import ACCELEROMETERS

DT = 0.01
NUM_SAMPLES = 600


def _centre(structure):
    space = structure.parameter_space
    return (space.lower + space.upper) / 2


@pytest.fixture(scope="module", params=["station", "appendage"])
def ring_down(request):
    """A model's own record, (NUM_SAMPLES,), and the same experiment run 3 s longer."""
    duration = NUM_SAMPLES * DT
    if request.param == "station":
        short, long = (SpaceStation(duration=d, nthread=1) for d in (duration, duration + 3))
    else:
        short, long = (
            StructureDescription.from_config({"appendage": {"duration": d}}).build(nthread=1)
            for d in (duration, duration + 3)
        )
    theta = _centre(short)
    return short.simulate(theta), long.simulate(theta)


def _measured(long, *, pre, offset=0.0, drift=0.0, noise=0.0, seed=0):
    """``pre`` quiet samples, then the ring-down; an offset, a drift (per s) and white noise."""
    x = np.concatenate([np.zeros(pre), long])
    t = DT * np.arange(x.size)
    rng = np.random.default_rng(seed)
    return x + offset + drift * t + noise * np.abs(long).max() * rng.standard_normal(x.size)


@pytest.mark.parametrize("noise", [0.0, 0.005])
def test_the_release_is_found_after_pretrigger_samples(ring_down, noise):
    own, long = ring_down
    record = _measured(long, pre=137, offset=0.3 * np.abs(own).max(), noise=noise)
    found = find_release(record)
    # Exact without noise. With noise of 1/200 of the peak, late by the rise through the
    # 4-sigma band of a response that starts from zero: measured 6 samples on the station's
    # slew, none on the appendage, released from a deflection at its largest acceleration.
    assert 137 <= found <= 137 + (7 if noise else 0)
    prepared = prepare_record(record, dt=DT, num_samples=NUM_SAMPLES, detrend="offset")
    assert prepared.release == "found" and prepared.trimmed
    assert prepared.trimmed_before == pytest.approx(found * DT)
    assert prepared.trimmed_after == pytest.approx((record.size - found - NUM_SAMPLES) * DT)
    peak = np.abs(own).max()
    if noise == 0.0:
        kept = prepare_record(record, dt=DT, num_samples=NUM_SAMPLES)
        np.testing.assert_allclose(kept.values - 0.3 * peak, own, atol=1e-9 * peak)
        # The offset is the mean of the rest before the release, which holds no ring-down.
        assert prepared.detrended_over == "before the release"
        assert prepared.offset_removed == pytest.approx(0.3 * peak, rel=1e-12)
        np.testing.assert_allclose(prepared.values, own, atol=1e-9 * peak)


def test_a_record_starting_at_its_release_is_not_moved(ring_down):
    _, long = ring_down
    assert find_release(long) == 0  # no pre-trigger samples: the record starts at the release


def test_start_in_the_records_time_base_and_stop(ring_down, tmp_path):
    own, long = ring_down
    record = _measured(long, pre=50)
    times = 12.3 + DT * np.arange(record.size)  # the acquisition's clock, a trigger offset
    path = tmp_path / "stamped.csv"
    np.savetxt(path, np.c_[times, record], delimiter=",", header="t,a")
    prepared = load_record(path, dt=DT, num_samples=NUM_SAMPLES, start=12.8)
    assert prepared.release == "given" and prepared.start == pytest.approx(12.8)
    np.testing.assert_allclose(prepared.values, own, atol=1e-8 * np.abs(own).max())
    assert prepared.source == str(path)
    # stop cuts the record: a window shorter than the model's is refused with both lengths.
    with pytest.raises(ValueError, match=r"stamped.csv: expected a record of 600 samples .*6 s"):
        load_record(path, dt=DT, num_samples=NUM_SAMPLES, start=12.8, stop=17.0)
    with pytest.raises(ValueError, match=r"start=1.0 s lies outside the record"):
        load_record(path, dt=DT, num_samples=NUM_SAMPLES, start=1.0)


def test_a_linear_drift_is_removed(ring_down):
    own, long = ring_down
    peak = np.abs(long).max()
    record = _measured(long, pre=200, offset=0.2 * peak, drift=0.05 * peak)
    prepared = prepare_record(record, dt=DT, num_samples=NUM_SAMPLES, detrend="linear")
    # Fitted over the 2 s of rest before the release, the ring-down not in it (the station's
    # release, found on the drifting record, may take in its first few tiny samples: 0.15 %).
    assert prepared.drift_removed == pytest.approx(0.05 * peak, rel=0.005)
    assert prepared.offset_removed == pytest.approx(0.2 * peak + 0.05 * peak * 2.0, rel=0.005)
    np.testing.assert_allclose(prepared.values, own, atol=0.005 * peak)
    # Without rest before the release the window is fitted, and the ring-down biases the
    # slope (the early cycles are the large ones): measured 31 % of this drift on the station,
    # under 20 % on the appendage.
    inside = prepare_record(
        record[200:], dt=DT, num_samples=NUM_SAMPLES, release="first", detrend="linear"
    )
    assert inside.detrended_over == "the window"
    assert inside.drift_removed == pytest.approx(0.05 * peak, rel=0.35)
    left = prepare_record(record, dt=DT, num_samples=NUM_SAMPLES, release="first")
    assert left.release == "first sample" and left.offset_removed is None


def test_a_resampled_longer_record_is_trimmed(ring_down):
    own, _ = ring_down
    fine = np.interp(0.005 * np.arange(2 * NUM_SAMPLES + 400), DT * np.arange(own.size), own)
    prepared = prepare_record(
        fine, dt=DT, num_samples=NUM_SAMPLES, source_dt=0.005, release="first"
    )
    assert prepared.values.shape == (NUM_SAMPLES,) and prepared.trimmed
    # Past the filter's start transient the resampled window is the record's.
    scale = np.abs(own).max()
    assert np.abs(prepared.values - own)[30:-30].max() < 0.02 * scale


def test_a_record_of_the_models_length_is_read_as_load_response_reads_it(ring_down, tmp_path):
    own, _ = ring_down
    path = tmp_path / "exact.csv"
    np.savetxt(path, np.c_[DT * np.arange(own.size), own], delimiter=",")
    prepared = load_record(path, dt=DT, num_samples=NUM_SAMPLES)
    np.testing.assert_array_equal(
        prepared.values, load_response(path, dt=DT, num_samples=NUM_SAMPLES)
    )
    assert not prepared.trimmed and prepared.release == "first sample"
    short = tmp_path / "short.npy"
    np.save(short, own[:-1])
    with pytest.raises(ValueError, match=r"short.npy: expected a record of 600 samples at 0.01 s"):
        load_record(short, dt=DT, num_samples=NUM_SAMPLES)


def test_one_column_per_sensor_is_averaged(tmp_path):
    stations = [
        SpaceStation(duration=NUM_SAMPLES * DT, nthread=1, sensors=(s,)) for s in ACCELEROMETERS
    ]
    theta = _centre(stations[0])
    columns = np.column_stack([s.simulate(theta) for s in stations])
    mean = SpaceStation(duration=NUM_SAMPLES * DT, nthread=1).simulate(theta)
    path = tmp_path / "sensors.csv"
    np.savetxt(path, np.c_[DT * np.arange(NUM_SAMPLES), columns], delimiter=",")
    prepared = load_record(path, dt=DT, num_samples=NUM_SAMPLES, sensors=4)
    assert prepared.columns == 4
    np.testing.assert_allclose(prepared.values, mean, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match=r"expected 1 value column .* or 4 \(one per sensor\)"):
        prepare_record(columns[:, :3], dt=DT, num_samples=NUM_SAMPLES, sensors=4)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"release": "peak"}, "release must be one of"),
        ({"detrend": "quadratic"}, "detrend must be one of"),
        ({"start": float("nan")}, "start must be a finite number"),
        ({"start": 2.0, "stop": 1.0}, "stop must be after start"),
    ],
)
def test_bad_options_are_named(options, message):
    with pytest.raises(ValueError, match=message):
        prepare_record(np.ones(NUM_SAMPLES), dt=DT, num_samples=NUM_SAMPLES, **options)


def test_a_long_constant_record_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"^flat\.csv: the record is constant: no release"):
        prepare_record(np.full(300, 0.5), dt=0.01, num_samples=100, source="flat.csv")
