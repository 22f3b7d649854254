"""benchmarks/accuracy.py: its metrics against hand-computed values, its records, the harness
(on synthetic predictors, and end to end on a model the test trains)."""

import json
import math

import numpy as np
import pytest
import yaml

from benchmarks._peers.metrics import expected_calibration_error, reliability_bins, smallest_sets
from benchmarks._peers.records import (
    MORE_SNRS,
    SETTINGS,
    NoisyRecords,
    Setting,
    draw_records,
    stream,
)
from tests.lightning.test_training import TINY
from torchreal.evaluation import STATION_REFERENCE_RMS, proportional_floors

SETTING = {s.key: s for s in SETTINGS}


# -- metrics (fast) ---------------------------------------------------------------------------


def test_ece_by_hand():
    # Confidences 0.95, 0.95, 0.65, 0.75; correct 1, 0, 1, 1. Bins (0.9, 1]: 2 records,
    # accuracy 0.5 against 0.95; (0.6, 0.7]: 1 against 0.65; (0.7, 0.8]: 1 against 0.75.
    p = [[0.95, 0.05], [0.95, 0.05], [0.65, 0.35], [0.25, 0.75]]
    y = [0, 1, 0, 1]
    expected = (2 * 0.45 + 0.35 + 0.25) / 4
    assert expected_calibration_error(p, y) == pytest.approx(expected, abs=1e-12)
    bins = reliability_bins(p, y)
    assert bins["count"].tolist() == [0, 0, 0, 0, 0, 0, 1, 1, 0, 2]
    assert bins["accuracy"][9] == 0.5 and bins["confidence"][9] == pytest.approx(0.95)
    assert np.isnan(bins["accuracy"][0])


def test_ece_bins_are_closed_on_the_right():
    # 0.5 belongs to (0.4, 0.5], 1.0 to (0.9, 1.0]; a perfect predictor at 1.0 has ECE 0.
    bins = reliability_bins([[0.5, 0.5], [1.0, 0.0]], [0, 0])
    assert bins["count"][4] == 1 and bins["count"][9] == 1
    assert expected_calibration_error([[1.0, 0.0], [0.0, 1.0]], [0, 1]) == 0.0


def test_smallest_sets_by_hand():
    p = [
        [0.5, 0.3, 0.15, 0.05],  # 0.5, 0.8, 0.95: {0, 1, 2}, holds 2
        [0.25, 0.25, 0.25, 0.25],  # ties by index: every class, holds 3
        [0.9, 0.05, 0.05, 0.0],  # 0.9 alone reaches 0.9: {0}, misses 1
        [0.1, 0.2, 0.3, 0.4],  # 0.4, 0.7, 0.9 (to rounding): {3, 2, 1}, misses 0
    ]
    size, hit = smallest_sets(p, [2, 3, 1, 0], 0.9)
    assert size.tolist() == [3, 4, 1, 3]
    assert hit.tolist() == [True, True, False, False]
    size, hit = smallest_sets(p, [0, 0, 0, 3], 0.5)
    assert size.tolist() == [1, 2, 1, 2] and hit.tolist() == [True, True, True, True]


def test_metrics_refuse_bad_shapes():
    with pytest.raises(ValueError, match="labels must be"):
        expected_calibration_error([[0.5, 0.5]], [0, 1])
    with pytest.raises(ValueError, match=r"probabilities must be \(N, C\)"):
        smallest_sets([0.5, 0.5], [0])
    with pytest.raises(ValueError, match="labels must lie"):
        reliability_bins([[0.5, 0.5]], [2])
    with pytest.raises(ValueError, match="level"):
        smallest_sets([[0.5, 0.5]], [0], level=0.0)


# -- the shared records (fast) ----------------------------------------------------------------


def _clean(n=3, length=600):
    t = np.arange(length) * 0.01
    rates = 0.05 * (1 + np.arange(n))[:, None]
    return 1e-3 * np.exp(-rates * t) * np.sin(2 * np.pi * 1.47 * t)


def _records(keys, draws, n=3):
    clean = _clean(n)
    return draw_records(
        "uniform",
        np.zeros((n, 4)),
        np.arange(n),
        clean,
        tuple(SETTING[k] for k in keys),
        draws=draws,
        reference_rms=1e-3,
        window_samples=136,  # two periods of the records' 1.47 Hz
    )


def test_a_smaller_run_draws_the_first_records_of_a_larger_one():
    small = _records(["15"], draws=2)
    large = _records(["inf", "30", "15", "10%/1e-04"], draws=4)
    np.testing.assert_array_equal(small.records["15"], large.records["15"][:2])
    assert large.records["inf"].shape == (1, 3, 600)  # no noise: one draw
    np.testing.assert_array_equal(large.records["inf"][0], _clean().astype(np.float32))
    again = _records(["15"], draws=2)
    np.testing.assert_array_equal(small.records["15"], again.records["15"])
    fewer = _records(["10%/1e-04"], draws=4, n=2)  # fewer cases: the first rows
    np.testing.assert_array_equal(fewer.records["10%/1e-04"], large.records["10%/1e-04"][:, :2])


def test_every_protocol_setting_and_draw_has_its_own_stream():
    first = [stream(p, s, d).standard_normal(4) for p in (0, 1) for s in (1, 2) for d in (0, 1)]
    first.append(stream(2).standard_normal(4))
    flat = np.stack(first)
    assert len({tuple(row) for row in flat}) == flat.shape[0]
    noise = _records(["15"], draws=3).records["15"] - _clean().astype(np.float32)
    assert not np.allclose(noise[0], noise[1])


def test_noise_levels_follow_the_tables():
    clean = _clean(n=2, length=20000)
    white = draw_records(
        "centre",
        np.zeros((2, 4)),
        np.arange(2),
        clean,
        (SETTING["10"],),
        draws=1,
        reference_rms=1e-3,
        window_samples=136,  # two periods of the records' 1.47 Hz
    )
    assert np.std(white.records["10"][0] - clean) == pytest.approx(1e-4, rel=0.03)
    proportional = draw_records(
        "centre",
        np.zeros((2, 4)),
        np.arange(2),
        clean,
        (SETTING["20%/1e-04"],),
        draws=1,
        reference_rms=1e-3,
        window_samples=136,  # two periods of the records' 1.47 Hz
    )
    late = (proportional.records["20%/1e-04"][0] - clean)[:, -5000:]
    assert np.std(late) == pytest.approx(1e-4, rel=0.05)  # the floor, once the signal decays


def test_cleaner_records_come_after_the_tables_and_leave_their_streams():
    clean = _clean(n=2, length=20000)
    options = {"draws": 2, "reference_rms": 1e-3, "window_samples": 136}  # 1.47 Hz records
    patterns, labels = np.zeros((2, 4)), np.arange(2)
    tables = draw_records("uniform", patterns, labels, clean, (SETTING["15"],), **options)
    both = draw_records("uniform", patterns, labels, clean, (*MORE_SNRS, SETTING["15"]), **options)
    np.testing.assert_array_equal(tables.records["15"], both.records["15"])
    assert [s.key for s in MORE_SNRS] == ["100", "300"]
    assert np.std(both.records["100"][0] - clean) == pytest.approx(1e-5, rel=0.03)
    noise_100 = both.records["100"] - clean.astype(np.float32)
    noise_300 = both.records["300"] - clean.astype(np.float32)
    assert not np.allclose(noise_100 / noise_100.std(), noise_300 / noise_300.std())
    with pytest.raises(ValueError, match=r"SETTINGS or MORE_SNRS, received \['50'\]"):
        draw_records("uniform", patterns, labels, clean, (Setting("50", snr=50.0),), **options)


def test_another_structures_floor_is_as_far_below_its_rms():
    # The same records 1000 times larger, not the station's: Table 2's floor scales with the
    # rms (the station's 1e-4 at the ratio to its training rms), so the noise scales with them.
    clean = 1e3 * _clean(n=2, length=20000)
    reference_rms = 1.0
    scaled = draw_records(
        "centre",
        np.zeros((2, 4)),
        np.arange(2),
        clean,
        (SETTING["20%/1e-04"],),
        draws=1,
        reference_rms=reference_rms,
        window_samples=136,  # two periods of the records' 1.47 Hz
        station=False,
    )
    late = (scaled.records["20%/1e-04"][0] - clean)[:, -5000:]
    (floor,) = proportional_floors(reference_rms, station=False, floors=(1e-4,))
    assert floor == pytest.approx(1e-4 * reference_rms / STATION_REFERENCE_RMS)
    assert np.std(late) == pytest.approx(floor, rel=0.05)


def test_the_smooth_curves_draw_from_a_stream_of_their_own():
    clean = _clean()
    options = {"draws": 2, "reference_rms": 1e-3, "window_samples": 136}  # 1.47 Hz records
    patterns, labels = np.zeros((3, 4)), np.arange(3)
    setting = (SETTING["15"],)
    drawn = {
        protocol: draw_records(protocol, patterns, labels, clean, setting, **options).records["15"]
        for protocol in ("uniform", "centre", "smooth")
    }
    # The stream after the training copies' (child 2): the others' draws are as they were.
    s = SETTINGS.index(SETTING["15"])
    expected = clean + 1e-3 / 15 * stream(3, s, 0).standard_normal(clean.shape)
    np.testing.assert_allclose(drawn["smooth"][0], expected.astype(np.float32), rtol=1e-6)
    np.testing.assert_array_equal(drawn["uniform"], _records(["15"], draws=2).records["15"])
    assert not np.allclose(drawn["smooth"], drawn["uniform"])
    assert not np.allclose(drawn["smooth"], drawn["centre"])


def test_test_records_refuse_an_unknown_protocol():
    with pytest.raises(ValueError, match="protocol"):
        draw_records(
            "diagonal",
            np.zeros((1, 4)),
            np.arange(1),
            _clean(1),
            (SETTINGS[0],),
            draws=1,
            reference_rms=1.0,
            window_samples=136,
        )


# -- the harness (slow) -----------------------------------------------------------------------


def _calibrated_problem(cases, classes=4, seed=0):
    """Probabilities per case and labels drawn from them: a perfectly calibrated predictor."""
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.full(classes, 0.6), size=cases)
    labels = (rng.random(cases)[:, None] > np.cumsum(p, axis=1)).sum(axis=1)
    sharp = p**4 / (p**4).sum(axis=1, keepdims=True)
    return p, np.minimum(labels, classes - 1), sharp


@pytest.mark.slow
def test_harness_on_synthetic_predictors(tmp_path):
    from benchmarks import accuracy
    from benchmarks._peers import report

    cases, settings = 2000, (SETTING["inf"], SETTING["15"])
    p, labels, sharp = _calibrated_problem(2 * cases)
    tests = {}
    for k, protocol in enumerate(("uniform", "centre")):
        index = np.arange(k * cases, (k + 1) * cases, dtype=np.float32)
        records = {
            s.key: np.stack([np.stack([index, index], axis=1)] * (1 if s.clean else 2))
            for s in settings
        }
        tests[protocol] = NoisyRecords(
            np.zeros((cases, 4)), labels[k * cases : (k + 1) * cases], records, settings
        )

    def table(q, extras=False):
        def predict(records, setting):
            rows = records[:, 0].astype(int)
            more = {}
            if extras:  # a refinement's diagnostics
                more = {
                    "band_lower": np.full((rows.size, 4), -1.0),
                    "band_upper": np.full((rows.size, 4), 1.0),
                    "estimate": np.zeros((rows.size, 4)),
                    "simulations": np.full(rows.size, 20.0),
                    "seconds": np.full(rows.size, 0.5),
                }
            return q[rows].argmax(axis=1), q[rows], more

        return predict

    methods = {
        "calibrated": accuracy.Method("calibrated", table(p), 1.0),
        "overconfident": accuracy.Method("overconfident", table(sharp), 2.0),
        "classes-only": accuracy.Method(
            "classes-only", lambda r, s: (np.zeros(len(r), dtype=int), None, {}), None
        ),
        "slow": accuracy.Method("slow", table(p, extras=True), None, cases=10, draws=1, band="box"),
    }
    outcomes = {name: accuracy.run_method(m, tests) for name, m in methods.items()}
    run = {
        "num_classes": 4,
        "num_test": cases,
        "settings": [s.key for s in settings],
        "noise_draws": 2,
        "refine_draws": 1,
        "wall_seconds": 0.0,
    }
    result = accuracy.summarise(outcomes, methods, None, run, np.full(4, 2.0))
    result = json.loads(json.dumps(result))  # JSON-ready: no NumPy scalars

    for protocol in ("uniform", "centre"):
        assert set(result[protocol]) == set(methods)
        for row in result[protocol].values():
            assert set(row) == {"inf", "15"} and all(0 <= a <= 1 for a in row.values())
    assert result["num_classes"] == 4 and result["num_test"] == cases
    assert set(result["calibration"]) == {"calibrated", "overconfident", "slow"}
    assert result["calibration"]["calibrated"] < 0.03
    assert result["calibration"]["overconfident"] > 0.1
    assert result["sets"]["calibrated"]["hit_rate"] >= 0.88
    assert result["sets"]["overconfident"]["hit_rate"] < result["sets"]["calibrated"]["hit_rate"]
    assert result["records"]["calibrated"] == {
        "uniform": 3 * cases,
        "centre": 3 * cases,
        "total": 6 * cases,
    }
    assert result["records"]["slow"]["total"] == 2 * 2 * 10
    assert set(result["seconds"]["calibrated"]) == {"fit", "per_response"}
    assert result["seconds"]["overconfident"]["fit"] == 2.0
    # Same predictor, same records: the matched table equals the slow row's own.
    matched = result["matched"]["slow"]
    assert matched["uniform"]["calibrated"] == result["uniform"]["slow"]
    assert result["refinement"]["slow"]["all_knots_coverage"] == 1.0
    assert result["refinement"]["slow"]["band_width"] == 1.0
    assert "calibrated" in report.format_tables(result)
    written = report.plot(result, tmp_path / "accuracy.png")
    assert [w.name for w in written] == ["accuracy.png", "accuracy_reliability.png"]
    assert all(w.stat().st_size > 10_000 for w in written)


@pytest.fixture(scope="module")
def tiny_job(tmp_path_factory):
    """The training job on tests/lightning's tiny station: a model directory of 3 classes."""
    from torchreal.lightning.job import main

    root = tmp_path_factory.mktemp("accuracy")
    (root / "tiny.yaml").write_text(TINY)
    out, cache = root / "out", root / "cache"
    main(
        [
            "--config",
            str(root / "tiny.yaml"),
            "--output-dir",
            str(out),
            "--data.cache_dir",
            str(cache),
        ]
    )
    return out, cache


@pytest.mark.slow
def test_harness_on_a_model_it_trains(tiny_job, tmp_path):
    pytest.importorskip("sklearn", reason="the peers need scikit-learn (the dev extra)")
    import torch

    from benchmarks import accuracy
    from torchreal.lightning import ResponseDataModule

    out, cache = tiny_job
    result = accuracy.main(
        [
            "--model",
            str(out),
            "--cache-dir",
            str(cache),
            "--resume",
            str(tmp_path / "resume"),
            "--quick",
            "--cases",
            "2",
            "--draws",
            "1",
            "--refine-cases",
            "1",
            "--methods",
            "torchreal-faithful",
            "torchreal-noise-aware",
            "torchreal-refine",
            "lda-nearest-centroid",
            "knn",
            "mlp",
            "bayes-estimate",
            "--json",
            str(tmp_path / "a.json"),
        ]
    )
    saved = json.loads((tmp_path / "a.json").read_text())
    job = json.loads((out / "results.json").read_text())
    assert saved["num_classes"] == job["num_classes"] == 3 and saved["num_test"] == 2
    for protocol in ("uniform", "centre"):
        assert set(saved[protocol]) >= {"torchreal-noise-aware", "knn", "bayes-estimate"}
        assert set(saved[protocol]["knn"]) == set(accuracy.QUICK_SETTINGS)
        assert "10%/1e-04" not in saved[protocol]["bayes-estimate"]
    # Without noise each row is what the shipped program makes of the job's own test records.
    data = ResponseDataModule(**yaml.safe_load(TINY)["data"], cache_dir=str(cache))
    data.setup()
    for protocol in ("uniform", "centre"):
        clean = data.datasets[protocol].clean[:2].to(torch.float32)
        labels = data.datasets[protocol].labels[:2]
        for name, program in (
            ("torchreal-noise-aware", "model.pt"),
            ("torchreal-faithful", "model_faithful.pt"),
        ):
            hits = (torch.jit.load(str(out / program))(clean) == labels).double().mean()
            assert saved[protocol][name]["inf"] == float(hits), (protocol, name)
    assert saved["records"]["torchreal-refine"]["total"] == 2 * len(accuracy.QUICK_SETTINGS)
    assert saved["records"]["knn"]["total"] == 2 * 2 * (1 + 3)
    assert set(saved["calibration"]) >= {"torchreal-noise-aware", "torchreal-refine", "mlp"}
    assert "torchreal-faithful" not in saved["calibration"]
    assert math.isfinite(saved["seconds"]["mlp"]["fit"])
    assert saved["seconds"]["torchreal-noise-aware"]["fit"] == job["fit_seconds"]
    assert 0 < saved["refinement"]["torchreal-refine"]["mean_simulations"] <= 60
    assert result["settings"] == list(accuracy.QUICK_SETTINGS)


@pytest.mark.slow
def test_sbi_peer_learns_a_synthetic_posterior():
    pytest.importorskip("sbi", reason="sbi is optional: pip install -e '.[bench]'")
    from benchmarks._peers.npe import PosteriorClasses
    from torchreal.patterns import PiecewiseLinearSpace, dichotomy

    space = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [1.0, 1.0])
    designed = dichotomy(
        space,
        lambda theta: np.atleast_2d(theta),
        features=lambda x: x,
        samples_per_region=8,
        max_regions=4,
    )
    rng = np.random.default_rng(0)
    theta = space.sample(2000, rng)
    x = np.concatenate([theta, theta**2], axis=1) + 0.02 * rng.standard_normal((2000, 4))
    npe = PosteriorClasses(designed.partition, max_epochs=40, samples=200).fit(x, theta)
    p = npe.predict_proba(x[:200])
    assert p.shape == (200, designed.partition.num_classes)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    truth = designed.partition.classify(theta[:200])
    assert np.mean(p.argmax(axis=1) == truth) > 0.8
    np.testing.assert_array_equal(npe.predict_proba(x[:200]), p)  # seeded sampling


def test_a_slow_rows_predictions_resume_unless_the_code_or_the_file_changed(tmp_path, monkeypatch):
    from benchmarks import accuracy

    model_dir = tmp_path / "model"
    model_dir.mkdir()
    (model_dir / "manifest.json").write_text('{"digest": "one"}')
    calls = []

    def predict(records, setting):
        calls.append(len(records))
        return np.arange(len(records)), None, {"simulations": np.full(len(records), 7.0)}

    method = accuracy.Method("slow", predict, None, cases=3, draws=1)
    records = np.ones((3, 8), dtype=np.float32)

    def run():
        parts, _ = accuracy._cached_predict(
            method, "uniform", SETTING["15"], records, tmp_path / "cache", model_dir
        )
        return parts[0][0].tolist(), parts[0][2]["simulations"].tolist()

    assert run() == ([0, 1, 2], [7.0] * 3) and len(calls) == 1
    assert run() == ([0, 1, 2], [7.0] * 3) and len(calls) == 1  # read back, not computed
    monkeypatch.setattr(accuracy, "code_digest", lambda: "another version")
    assert run() == ([0, 1, 2], [7.0] * 3) and len(calls) == 2  # a code change misses
    monkeypatch.undo()
    (model_dir / "manifest.json").write_text('{"digest": "two"}')  # a retrained model misses
    run()
    assert len(calls) == 3
    for path in (tmp_path / "cache").glob("*.npz"):
        path.write_bytes(path.read_bytes()[:40])  # every file cut short: computed again
    run()
    assert len(calls) == 4


def test_the_code_digest_changes_with_any_source_file(tmp_path):
    from benchmarks import accuracy

    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "a.py").write_text("x = 1\n")
    (package / "sub" / "b.py").write_text("y = 2\n")
    first = accuracy.sources_digest(package)
    (package / "notes.txt").write_text("not code")
    assert accuracy.sources_digest(package) == first
    (package / "sub" / "b.py").write_text("y = 3\n")
    changed = accuracy.sources_digest(package)
    assert changed != first
    (package / "sub" / "b.py").rename(package / "b.py")  # the same bytes elsewhere
    assert accuracy.sources_digest(package) not in (first, changed)
    roots = accuracy.code_roots()
    assert [r.name for r in roots] == ["torchreal", "benchmarks"]
    assert (roots[0] / "inference" / "refinement.py").is_file()  # refine's code among them
    assert accuracy.code_digest() == accuracy.sources_digest(*roots)
