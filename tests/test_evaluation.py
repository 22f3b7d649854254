"""Accuracy tables and the plug-in Bayes classifier against brute-force references."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from torchreal.data import GaussianNoise
from torchreal.evaluation import (
    PAPER_TABLE1,
    PROPORTIONAL_FLOORS,
    STATION_REFERENCE_RMS,
    accuracy,
    evaluate,
    format_tables,
    linearized_bayes_accuracy,
    noise_tables,
    print_tables,
    proportional_floors,
)
from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree


def _data():
    g = torch.Generator().manual_seed(0)
    centres = torch.randn(3, 50, generator=g, dtype=torch.float64)
    labels = torch.arange(3).repeat_interleave(5)
    train = centres[labels] + 0.3 * torch.randn(15, 50, generator=g, dtype=torch.float64)
    test_labels = torch.tensor([0, 1, 2, 1, 0, 2])
    test = centres[test_labels] + 0.3 * torch.randn(6, 50, generator=g, dtype=torch.float64)
    return train, labels, test, test_labels, centres


def nearest_centre(centres):
    return lambda x: torch.cdist(x.to(centres.dtype), centres).argmin(-1)


def test_accuracy_counts_every_draw():
    train, labels, test, test_labels, centres = _data()
    assert accuracy(nearest_centre(centres), test, test_labels) == 1.0
    always_zero = lambda x: torch.zeros(x.shape[0], dtype=torch.int64)  # noqa: E731
    assert accuracy(always_zero, test, test_labels, GaussianNoise(std=1.0), repeats=3) == 2 / 6


def test_linearized_bayes_accuracy_on_a_linear_model():
    """x(theta) = a theta, one cut at 0.5: the Bayes decision is right with Phi(0.1 / s)."""
    from scipy import stats

    space = PiecewiseLinearSpace([1.0], [0.0], [1.0])
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    partition = Partition(space, tree, np.zeros(2), 1.0)
    a = np.linspace(1.0, 2.0, 8)
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * a  # noqa: E731
    std = 0.1 * np.linalg.norm(a)  # posterior std of theta: 0.1
    acc = linearized_bayes_accuracy(
        simulate, partition, np.array([[0.4]]), [0.0, std], draws=2000, samples=400, seed=0
    )
    assert acc[0] == 1.0
    assert acc[1] == pytest.approx(stats.norm.cdf(0.1 / 0.1), abs=0.03)


def test_noise_tables_and_their_text():
    train, labels, test, test_labels, centres = _data()
    classify = nearest_centre(centres)
    tables = noise_tables(
        classify, test.abs(), test_labels, reference_rms=1.0, repeats=2, window_samples=5
    )
    assert [row["snr"] for row in tables["fixed_noise"]] == ["inf", 30.0, 15.0, 10.0, 7.5]
    assert tables["fixed_noise"][1]["std"] == pytest.approx(1 / 30)
    assert len(tables["proportional_noise"]) == 8
    text = format_tables(tables, "toy")
    assert f"{PAPER_TABLE1[15.0]:8.2f}" in text and "MNL 1e-04" in text
    assert math.isinf(next(iter(PAPER_TABLE1)))
    # The paper's columns are the station's: another structure's tables stand alone.
    alone = format_tables(tables, "toy", paper=False)
    assert "paper" not in alone and f"{PAPER_TABLE1[15.0]:8.2f}" not in alone
    assert alone.count("\n") == text.count("\n")
    with pytest.raises(ValueError, match="need window_samples"):
        noise_tables(classify, test, test_labels, reference_rms=1.0, repeats=1)


def test_the_station_keeps_the_papers_floors_and_another_structure_scales_them():
    # The station's floors are the paper's, exactly (its committed results stand).
    assert proportional_floors(1.0, station=True) == PROPORTIONAL_FLOORS == (5e-5, 1e-4)
    # Another structure's sit as far below its own rms as the paper's below the station's.
    for rms in (1.0746e-3, 0.75, 42.0):
        floors = proportional_floors(rms, station=False)
        ratios = [f / rms for f in floors]
        expected = [f / STATION_REFERENCE_RMS for f in PROPORTIONAL_FLOORS]
        assert ratios == pytest.approx(expected, rel=1e-12)
    assert proportional_floors(0.75, station=False) == pytest.approx((0.0348967, 0.0697934))
    assert proportional_floors(2.0, station=False, floors=(1e-4,)) == pytest.approx(
        (2.0e-4 / STATION_REFERENCE_RMS,)
    )
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="reference_rms must be positive"):
            proportional_floors(bad, station=False)


def test_the_station_scale_is_the_paper_runs_training_rms():
    results = Path(__file__).resolve().parents[1] / "results" / "paper.json"
    rms = json.loads(results.read_text())["reference_rms"]
    assert pytest.approx(rms, rel=1e-4) == STATION_REFERENCE_RMS


def test_evaluate_draws_table_2_at_the_floors_given():
    train, labels, test, test_labels, centres = _data()
    sets = {"uniform": (test, test_labels)}
    floors = proportional_floors(0.3, station=False)
    options = {"reference_rms": 0.3, "repeats": 1, "window_samples": 5}
    tables = evaluate({"a": nearest_centre(centres)}, sets, **options, floors=floors)
    rows = tables["a"]["uniform"]["proportional_noise"]
    assert {row["floor"] for row in rows} == set(floors)
    default = evaluate({"a": nearest_centre(centres)}, sets, **options)
    assert {row["floor"] for row in default["a"]["uniform"]["proportional_noise"]} == {5e-5, 1e-4}


@pytest.mark.parametrize("station", [True, False])
def test_fig_10s_floor_is_the_stations_or_as_far_below_the_rms(station, tmp_path, monkeypatch):
    from torchreal.data import ProportionalNoise
    from torchreal.evaluation import figures
    from torchreal.features import LogPowerDecay

    drawn = []

    def recording(level, floor, window_samples):
        drawn.append((level, floor, window_samples))
        return ProportionalNoise(level, floor, window_samples)

    monkeypatch.setattr(figures, "ProportionalNoise", recording)
    t = 0.01 * np.arange(600)
    clean = torch.from_numpy(np.exp(-0.1 * t) * np.sin(2 * np.pi * 1.47 * t)).float()
    structure = type("Timed", (), {"time": t, "response_label": "tip rate (rad/s)"})()
    features = LogPowerDecay(window=1.36, num_samples=600)
    rms = 0.5
    figures._plot_responses(structure, features, clean, rms, tmp_path, paper=station)
    floor = 1e-4 if station else 1e-4 * rms / STATION_REFERENCE_RMS
    assert [(level, pytest.approx(f), w) for level, f, w in drawn] == [
        (0.1, floor, 136),
        (0.2, floor, 136),
    ]
    assert (tmp_path / "response.png").stat().st_size > 0


def test_the_console_shows_the_papers_columns_for_the_station_only():
    train, labels, test, test_labels, centres = _data()
    tables = noise_tables(
        nearest_centre(centres), test, test_labels, reference_rms=1.0, repeats=1, window_samples=5
    )
    results = {"num_classes": 3, "num_test": 6, "repeats": 1, "variant": "noise_aware"}
    results |= {"noise_aware": {"uniform": tables}, "bayes_estimate": {}}
    before_0_3 = print_tables(results)  # no structure named: the station's results
    assert "paper" in before_0_3
    assert print_tables({**results, "structure": "station"}) == before_0_3
    assert "paper" not in print_tables({**results, "structure": "mjcf"})


def test_every_set_setting_and_draw_has_its_own_noise_and_every_classifier_the_same():
    """The draws come from streams spawned from one root: no two settings or draws share noise,
    two classifiers see identical records, and the root alone fixes them."""
    seen: dict[str, list[bytes]] = {"a": [], "b": []}

    def recorder(name):
        def classify(x):
            seen[name].append(x.numpy().tobytes())
            return (x[:, 0] > 1.0).long()  # right when the noise pushes the first sample down

        return classify

    x = torch.ones(2, 6, dtype=torch.float64)
    y = torch.zeros(2, dtype=torch.int64)
    sets = {"uniform": (x, y), "centre": (x.clone(), y)}
    options = {"reference_rms": 1.0, "repeats": 3, "window_samples": 3}
    first = evaluate({"a": recorder("a"), "b": recorder("b")}, sets, **options, seed=5)
    noisy = [r for r in seen["a"] if r != x.numpy().tobytes()]  # SNR inf passes the record
    assert len(noisy) == 2 * (4 + 8 + 4) * 3 and len(set(noisy)) == len(noisy)
    assert seen["a"] == seen["b"]
    assert first["a"] == first["b"]
    accuracies = [r["accuracy"] for r in first["a"]["uniform"]["fixed_noise"][1:]]
    assert all(0 < a < 1 for a in accuracies)  # the tables depend on the noise drawn
    again = list(seen["a"])
    seen["a"].clear()
    evaluate({"a": recorder("a")}, sets, **options, seed=5)
    assert seen["a"] == again
    seen["a"].clear()
    evaluate({"a": recorder("a")}, sets, **options, seed=6)
    assert not set(seen["a"]) & set(noisy)
