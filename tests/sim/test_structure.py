"""Structure: any MJCF with a named joint and sensors; input checks; determinism; batching."""

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from tests.sim.conftest import CANTILEVER, CANTILEVER_KNOTS, make_cantilever
from torchreal.sim import SimulationError, SpaceStation, Structure


def test_from_mjcf_file(tmp_path):
    path = tmp_path / "cantilever.xml"
    path.write_text(CANTILEVER)
    structure = Structure.from_mjcf(
        path,
        joint="root",
        sensors=["tip_angacc", "root_rate"],
        knots=CANTILEVER_KNOTS,
        keyframe="released",
        duration=2.0,
        upper=lambda x: 2 * x,
    )
    response = structure.simulate(structure.parameter_space.upper)
    assert response.shape == (200,) and np.abs(response).max() > 0
    with pytest.raises(FileNotFoundError, match="no MJCF file"):
        Structure.from_mjcf(
            tmp_path / "missing.xml", joint="root", sensors=["tip_angacc"], knots=[1.0]
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"joints": "nope"}, "no joint named 'nope'"),
        ({"sensors": ["nope"]}, "no sensor named 'nope'"),
        ({"integrator": "leapfrog"}, "integrator must be one of"),
        ({"unknown": "mass"}, "unknown must be"),
        ({"substeps": 0}, "substeps must be a positive integer"),
        ({"keyframe": "nope"}, "no keyframe named"),
        ({"prelude": np.zeros((3, 5))}, r"prelude must be \(n_prelude, 0\)"),
        ({"upper": [1.0, 2.0]}, r"upper must give one value per knot"),
        ({"dt": 0.0}, "dt must be positive, received 0.0"),
        ({"dt": float("inf")}, "dt must be a finite number"),
        ({"duration": float("nan")}, "duration must be a finite number"),
        ({"duration": 0.001}, "duration must be at least dt"),
        ({"max_step_ratio": float("nan")}, r"max_step_ratio must be a finite number or \+inf"),
        ({"max_step_ratio": 0.0}, "max_step_ratio must be positive"),
        ({"nthread": 0}, r"nthread must be an integer in \[1, 1024\] or None"),
        ({"nthread": 2**62}, r"nthread must be an integer in \[1, 1024\] or None"),
        ({"substeps": True}, "substeps must be a positive integer"),
    ],
)
def test_bad_construction_names_the_argument(kwargs, match):
    options = {
        "joints": "root",
        "sensors": ["tip_angacc"],
        "knots": CANTILEVER_KNOTS,
        "keyframe": "released",
        "upper": lambda x: 2 * x,
    }
    options.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Structure(CANTILEVER, **options)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"dt": 0}, ValueError, "dt must be positive"),  # not a ZeroDivisionError in the slew
        ({"dt": "0.01"}, TypeError, "dt must be a number, received '0.01'"),
        ({"slew_duration": float("inf")}, ValueError, "slew_duration must be a finite number"),
        ({"slew_duration": 0.001}, ValueError, "slew_duration must be at least dt"),
        ({"slew_angle": 0.0}, ValueError, "slew_angle must not be zero"),
        ({"damping_bounds": (1.0, float("nan"))}, ValueError, r"damping_bounds\[1\] must be"),
        ({"damping_bounds": (5.0, 1.0)}, ValueError, "0 <= low <= high"),
        ({"max_step_ratio": float("nan")}, ValueError, "max_step_ratio must be a finite"),
    ],
)
def test_bad_station_options_name_the_option(kwargs, error, match):
    with pytest.raises(error, match=match):
        SpaceStation(duration=1.0, nthread=1, **kwargs)


def test_a_ball_joint_cannot_carry_the_unknown():
    xml = CANTILEVER.replace('name="root" type="hinge"', 'name="root" type="ball"')
    xml = xml.replace('qpos="0.05 -0.02"', 'qpos="1 0 0 0 -0.02"')
    xml = xml.replace('<jointvel name="root_rate" joint="root"/>', "")
    with pytest.raises(ValueError, match="'root' must be a hinge or slide joint"):
        Structure(xml, joints="root", sensors=["tip_angacc"], knots=[1.0])


@pytest.mark.parametrize(
    ("torques", "match"),
    [
        (np.zeros(5), r"torques must be \(N, 4\) or \(4,\).*got shape \(5,\)"),
        (np.zeros((2, 2, 4)), r"got shape \(2, 2, 4\)"),
        (np.array([[1e-3, 1e-3, 1e-3, 1e-3], [np.nan, 1, 1, 1]]), "pattern 1 is not finite"),
        (np.array([-1.0, 1.0, 1.0, 1.0]), "pattern 0 is negative damping"),
        (np.array([1.0, 1.0, 1.0, 1e3]), "pattern 0 .* outside the parameter space"),
    ],
)
def test_bad_patterns_raise_value_error_naming_them(short_station, torques, match):
    with pytest.raises(ValueError, match=match):
        short_station.simulate(torques)


def test_too_steep_a_first_segment_is_refused():
    # An unbounded space, so only the integrator's limit can refuse it.
    station = SpaceStation(duration=1.0, damping_bounds=(0.0, 1e9), nthread=1)
    steep = np.array([2e6, 2e6, 2e6, 2e6]) * station.knots[0]
    with pytest.raises(ValueError, match="pattern 0 .* too steep"):
        station.simulate(steep)
    assert station.step_ratio(steep)[0] > 1.0
    assert station.step_ratio(station.parameter_space.upper * 0 + 2e4 * station.knots)[0] < 0.1


def test_divergence_is_reported_with_the_pattern(cantilever):
    reckless = make_cantilever(max_step_ratio=np.inf, upper=lambda x: 1e9 * x, nthread=1)
    fine = 0.5 * reckless.knots
    steep = 1e5 * reckless.knots
    with pytest.raises(SimulationError, match=r"pattern 1 .* diverged"):
        reckless.simulate(np.stack([fine, steep]))


def test_deterministic_and_batch_independent(short_station):
    theta = short_station.parameter_space.sample(5, np.random.default_rng(2))
    batch = short_station.simulate(theta)
    np.testing.assert_array_equal(batch, short_station.simulate(theta))
    np.testing.assert_array_equal(batch[3], short_station.simulate(theta[3]))
    np.testing.assert_array_equal(batch[[4, 0]], short_station.simulate(theta[[4, 0]]))


def test_threads_and_executor_give_the_same_responses(short_station):
    theta = short_station.parameter_space.sample(20, np.random.default_rng(4))
    one = short_station.simulate(theta)
    two = SpaceStation(duration=5.0, nthread=2).simulate(theta)
    np.testing.assert_array_equal(one, two)
    with ThreadPoolExecutor(2) as executor:
        np.testing.assert_array_equal(one, short_station.simulate(theta, executor=executor))


def test_pickles_without_its_thread_pool(short_station):
    theta = short_station.parameter_space.upper
    expected = short_station.simulate(theta)
    clone = pickle.loads(pickle.dumps(short_station))  # our own object, as executors ship it
    np.testing.assert_array_equal(clone.simulate(theta), expected)
    assert clone.fingerprint == short_station.fingerprint
    assert SpaceStation(duration=4.0, nthread=1).fingerprint != short_station.fingerprint


def test_progress_bar(short_station, capsys):
    short_station.simulate(short_station.parameter_space.sample(2, 0), progress=True)
    assert "2/2" in capsys.readouterr().err


def test_stiffness_unknown_changes_the_frequency():
    soft = make_cantilever(unknown="stiffness", upper=lambda x: 100 * x, nthread=1)
    low = soft.simulate(1.0 * soft.knots)
    high = soft.simulate(50.0 * soft.knots)

    def crossings(x):
        return np.count_nonzero(np.diff(np.sign(x)) != 0)

    assert crossings(high) > crossings(low)
