"""The dominant mode against amplitude of a realized curve, and the report of a measured record."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tests._models import STATION_SAMPLES, write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.cli import main as cli
from torchreal.evaluation import equivalent_stiffness
from torchreal.evaluation.hilbert import hilbert_damping
from torchreal.inference.amplitude import default_amplitudes, equivalent_mode
from torchreal.sim import StructureDescription, modal_analysis

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

SLIDER_XML = Path(__file__).parents[2] / "benchmarks" / "structures" / "slider.xml"


def _slider(unknown="damping", **options):
    """The benchmarks' mass on a spring, one slide joint (1.0 Hz), its speed or its position."""
    config = {
        "mjcf": str(SLIDER_XML),
        "joints": ["slide"],
        "sensors": ["qvel:slide" if unknown == "damping" else "qpos:slide"],
        "initial": {"qpos": {"slide": 0.1}},
        "knots": [0.15, 0.3, 0.45, 0.6] if unknown == "damping" else [0.03, 0.07, 0.14],
        "lower": 0.05 if unknown == "damping" else 0.0,
        "upper": 1.0 if unknown == "damping" else 200.0,
        "duration": 10.0,
        "dt": 0.01,
        "unknown": unknown,
        **options,
    }
    return StructureDescription.from_config(config)


def _structures():
    return {
        "station": StructureDescription.station(duration=STATION_SAMPLES * 0.01).build(nthread=1),
        "appendage": StructureDescription.from_config(
            {"appendage": {"duration": 20.0, "sensors": ["qvel:root"]}}
        ).build(nthread=1),
        "slider": _slider().build(nthread=1),
    }


def test_the_units_follow_the_joint_and_the_unknown():
    structures = _structures()
    assert structures["slider"].units() == ("m/s", "N")
    assert structures["slider"].axis_labels() == ("slide rate (m/s)", 1.0, "damping force (N)")
    spring = _slider("stiffness").build(nthread=1)
    assert spring.units() == ("m", "N")
    assert spring.axis_labels() == ("slide deflection (m)", 1.0, "stiffness force (N)")
    assert structures["appendage"].units() == ("rad/s", "N m")
    assert structures["appendage"].axis_labels()[2] == "damping torque (N m)"
    # The station draws its gimbal in mrad/s; its knots are still rad/s.
    assert structures["station"].units() == ("rad/s", "N m")
    assert structures["station"].axis_labels()[:2] == ("gimbal rate (mrad/s)", 1e3)


@pytest.mark.parametrize("name", ["station", "appendage", "slider"])
def test_a_linear_damper_gives_the_modes_own_ratio_at_every_amplitude(name):
    structure = _structures()[name]
    space = structure.parameter_space
    knots = space.knots
    slope = float(np.mean(0.5 * (space.lower + space.upper) / knots))
    rng = np.random.default_rng(0)
    spread = 1 + 0.05 * rng.standard_normal((4000, 1))  # linear curves of spread slopes
    found = equivalent_mode(structure, knots, slope * knots, spread * slope * knots)
    # The reference: MuJoCo's damping matrix with the linear law configured, by finite
    # differences of its accelerations (zeta_0 + c p / (2 omega) exactly, for f = c w).
    reference = modal_analysis(structure, slope)
    expected = reference.damping_ratios[found.mode]
    np.testing.assert_allclose(found.damping_ratio, expected, rtol=1e-6)
    np.testing.assert_allclose(found.frequency, reference.frequencies[found.mode], rtol=1e-9)
    assert found.unit == structure.units()[0] and found.unknown == "damping"
    np.testing.assert_allclose(found.amplitude, default_amplitudes(knots))
    assert found.amplitude[0] == pytest.approx(0.05 * knots[0])
    assert found.amplitude[-1] == pytest.approx(knots[-1])
    # The band: zeta is affine in the slope, so its 90 % band is that of the slopes, about
    # +-1.645 x 5 % of the linear part.
    assert np.all(found.damping_ratio_lower < found.damping_ratio)
    assert np.all(found.damping_ratio < found.damping_ratio_upper)
    own = modal_analysis(structure).damping_ratios[found.mode]
    half = 0.5 * (found.damping_ratio_upper - found.damping_ratio_lower) / (expected - own)
    np.testing.assert_allclose(half, 1.645 * 0.05, rtol=0.08)
    # The dominant mode is the one the structure's response rings at.
    assert reference.frequencies[found.mode] > 0 and found.mode_frequency > 0


def test_a_nonlinear_damper_is_banded_and_its_ratio_follows_the_curve():
    structure = _structures()["appendage"]
    space = structure.parameter_space
    # A softening curve: the slope past the knots falls, and so does the ratio with amplitude.
    values = space.lower + np.array([0.8, 0.5, 0.3, 0.2]) * (space.upper - space.lower)
    rng = np.random.default_rng(1)
    samples = values * (1 + 0.02 * rng.standard_normal((4000, values.size)))
    found = equivalent_mode(structure, space.knots, values, samples, level=0.8)
    assert found.damping_ratio[0] > 1.2 * found.damping_ratio[-1]
    assert np.all(found.damping_ratio_lower <= found.damping_ratio)
    assert np.all(found.damping_ratio <= found.damping_ratio_upper)
    assert found.to_dict()["damping_ratio"]["level"] == 0.8
    with pytest.raises(ValueError, match="must agree"):
        equivalent_mode(structure, space.knots, values, samples[:, :2])
    with pytest.raises(ValueError, match="level must lie"):
        equivalent_mode(structure, space.knots, values, samples, level=1.0)
    with pytest.raises(ValueError, match="amplitudes must be"):
        equivalent_mode(structure, space.knots, values, samples, amplitudes=[0.0, 1.0])


def test_the_secant_stiffness_of_a_saturating_spring():
    # Linear of slope k to the knot a, flat past it: for X > a, with r = a / X, harmonic
    # balance gives k_eq = (2 k / pi) (asin r + r sqrt(1 - r^2)).
    k, a = 3.0, 0.2
    x = np.array([0.1, 0.25, 0.5, 2.0])
    r = np.minimum(a / x, 1.0)
    exact = 2 * k / np.pi * (np.arcsin(r) + r * np.sqrt(1 - r**2))
    np.testing.assert_allclose(equivalent_stiffness([a], [k * a], x, points=1 << 14), exact, 1e-6)


def test_a_spring_moves_the_frequency_as_the_modal_analysis_and_the_simulation_do():
    structure = _slider("stiffness").build(nthread=1)
    knots = structure.knots
    values = np.array([40.0, 100.0, 80.0]) * knots  # hardening past 0.03 m, softening past 0.07
    samples = values * (1 + 0.01 * np.random.default_rng(2).standard_normal((2000, 1)))
    found = equivalent_mode(structure, knots, values, samples)
    assert found.unknown == "stiffness" and found.unit == "m"
    assert found.to_dict()["frequency"]["unit"] == "m"
    np.testing.assert_allclose(found.to_dict()["frequency"]["estimate"], found.frequency)
    # One degree of freedom: the frequency with the secant spring is the linear structure's
    # with that spring, exactly, as is its damping ratio.
    for i in (0, 10, 23):
        secant = float(equivalent_stiffness(knots, values, found.amplitude[i : i + 1])[0])
        reference = modal_analysis(structure, secant)
        assert found.frequency[i] == pytest.approx(reference.frequencies[0], rel=1e-6)
        assert found.damping_ratio[i] == pytest.approx(reference.damping_ratios[0], rel=1e-6)
    assert found.frequency[-1] > 1.2 * found.frequency[0]  # 1.77 Hz against 1.42 Hz
    assert np.all(found.frequency_lower < found.frequency)
    assert np.all(found.frequency < found.frequency_upper)
    # An estimate on a bound (no spring below the first knot), its samples piled against it:
    # the bands still hold the estimate (one-sided), the frequency's and the ratio's, to the
    # sample nearest the bound (measured: 4e-6 of it). (On a refined curve whose first knot
    # sat on its bound, a band taken of the frequency's own samples started 15 % above it.)
    on_bound = values * np.array([0.0, 1.0, 1.0])
    rng = np.random.default_rng(3)
    piled = on_bound + np.abs(rng.normal(0.0, 0.5, (4000, 3))) * np.array([1.0, 0.0, 0.0])
    banded = equivalent_mode(structure, knots, on_bound, piled)
    slack = 1 + 1e-4
    assert np.all(banded.frequency_lower <= slack * banded.frequency)
    assert np.all(banded.frequency <= banded.frequency_upper)
    assert np.all(banded.damping_ratio_lower <= banded.damping_ratio)
    assert np.all(banded.damping_ratio <= slack * banded.damping_ratio_upper)
    assert banded.frequency_upper[0] > 1.01 * banded.frequency[0]  # a band, not a point
    # Against the simulated decays, released from three deflections (the structure's own
    # damping is light: each decays little): the Hilbert frequency at the amplitude each rings
    # at is harmonic balance's (measured: 0.1 % at most).
    for release in (0.02, 0.05, 0.1):
        released = _slider("stiffness", initial={"qpos": {"slide": release}}).build(nthread=1)
        decay = hilbert_damping(released.simulate(values), released.dt)
        amplitude = np.median(decay.amplitude)
        assert amplitude == pytest.approx(release, rel=0.05)
        undamped = np.median(decay.frequency / np.sqrt(1 - decay.damping_ratio**2))
        balanced = equivalent_mode(structure, knots, values, samples, amplitudes=[amplitude])
        assert undamped == pytest.approx(balanced.frequency[0], rel=0.005)


@pytest.fixture(scope="module")
def slider_model(tmp_path_factory):
    torch.set_num_threads(1)
    directory = tmp_path_factory.mktemp("slider")
    _, _, structure = write_model_dir(directory, _slider(), regions=2, samples=8)
    return {"dir": directory, "structure": structure}


def test_the_cli_reports_a_slide_joints_damping_ratio_in_its_units(slider_model, tmp_path, capsys):
    structure = slider_model["structure"]
    slope = 0.5  # N s/m: f = c v, inside the bounds 0.05 |v| .. 1.0 |v|
    clean = structure.simulate(slope * structure.knots)
    record = clean + 1e-4 * np.random.default_rng(0).standard_normal(clean.size)
    # 0.5 s of rest on an offset before the release: the text states both.
    measured = np.r_[np.zeros(50), record] + 0.02
    np.save(tmp_path / "record.npy", measured)
    argv = ["realize", str(tmp_path / "record.npy"), "--model", str(slider_model["dir"])]
    argv += ["--refine", "--detrend", "offset"]
    assert cli([*argv, "--json"]) == 0
    refined = json.loads(capsys.readouterr().out)["refined"]
    ratio = refined["damping_ratio"]
    assert ratio["unit"] == "m/s" and ratio["level"] == 0.9 and ratio["unknown"] == "damping"
    expected = modal_analysis(structure, slope).damping_ratios[ratio["mode"]]
    np.testing.assert_allclose(ratio["estimate"], expected, rtol=0.01)
    assert np.all(np.array(ratio["lower"]) <= np.array(ratio["estimate"]))
    assert np.all(np.array(ratio["estimate"]) <= np.array(ratio["upper"]))
    assert ratio["mode_frequency_hz"] == pytest.approx(np.sqrt(40.0) / (2 * np.pi), rel=1e-3)
    assert refined["frequency"]["estimate"] == [ratio["mode_frequency_hz"]] * 24
    # Many records: each JSON line carries the same fields.
    copy = tmp_path / "copy.npy"
    copy.write_bytes((tmp_path / "record.npy").read_bytes())
    assert cli([*argv[:2], str(copy), *argv[2:], "--json", "--quiet"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(lines) == 2
    for line in lines:
        np.testing.assert_allclose(line["refined"]["damping_ratio"]["estimate"], ratio["estimate"])
    png = tmp_path / "report.png"
    assert cli([*argv, "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "slide rate (m/s)" in out and "estimate (N)" in out and "lower (N)" in out
    assert "rad/s" not in out and "N m" not in out
    assert "equivalent damping ratio of mode 0 (1.007 Hz at every amplitude), 90 % band" in out
    assert "slide rate amplitude (m/s)" in out and "ratio (%)" in out
    assert "release at 0.5 s" in out and "offset removed 0.02" in out
    assert "converged, residual" in out
    assert png.stat().st_size > 30_000  # four panels


def test_the_cli_reports_a_springs_frequency_against_its_deflection(tmp_path, capsys):
    directory = tmp_path / "spring"
    _, _, structure = write_model_dir(directory, _slider("stiffness"), regions=2, samples=8)
    values = np.array([40.0, 100.0, 80.0]) * structure.knots
    np.save(tmp_path / "record.npy", structure.simulate(values))
    png = tmp_path / "spring.png"
    argv = ["realize", str(tmp_path / "record.npy"), "--model", str(directory), "--refine"]
    assert cli([*argv, "--max-simulations", "12", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "stiffness band at the knots" in out and "slide deflection (m)" in out
    assert "estimate (N)" in out and "N m" not in out and "rad" not in out
    assert "at the reference stiffness" in out and "frequency (Hz)" in out
    # The report is the fitted curve's, whatever the fit found (from a small model's class
    # centre, within 12 simulations, on this light, long ring-down).
    fitted_rows = out.split("fitted curve at the knots")[1].splitlines()[2:5]
    fitted = np.array([float(row.split()[1]) for row in fitted_rows])
    expected = equivalent_mode(structure, structure.knots, fitted, fitted[None])
    rows = out.split("slide deflection amplitude (m)")[1].splitlines()[1:7]
    # Each row: the amplitude, the ratio's three columns (%), the frequency's three (Hz).
    table = np.array([[float(v) for v in row.split()] for row in rows])
    assert table[0, 0] == pytest.approx(0.05 * structure.knots[0], rel=1e-3)
    assert table[-1, 0] == pytest.approx(structure.knots[-1], rel=1e-3)
    picked = np.searchsorted(expected.amplitude, 0.999 * table[:, 0])
    np.testing.assert_allclose(table[:, 4], expected.frequency[picked], rtol=2e-3)
    np.testing.assert_allclose(table[:, 1], 100 * expected.damping_ratio[picked], rtol=2e-3)
    assert png.stat().st_size > 30_000
