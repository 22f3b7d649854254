"""Every benchmark of a trained model takes ``--model DIR`` and says plainly when it is missing."""

import importlib
from pathlib import Path

import pytest

# The benchmarks that load a trained model directory.
MODEL_BENCHMARKS = ("accuracy", "bayes_check", "curves", "refinement")
# The benchmarks that train their own model directories (checked below, not with --model).
TRAINING_BENCHMARKS = ("robustness", "softening", "structures")
# The benchmarks that read the suite's model directories (benchmarks/structures.py's).
SUITE_BENCHMARKS = ("first_stage", "refine_regulariser")


@pytest.mark.parametrize("name", MODEL_BENCHMARKS)
@pytest.mark.parametrize("kind", ["missing", "empty", "damaged"])
def test_a_benchmark_without_a_model_directory_exits_2(name, kind, tmp_path, capsys):
    directory = tmp_path / "model"
    if kind != "missing":
        directory.mkdir()
    if kind == "damaged":  # a manifest that is not one
        (directory / "manifest.json").write_text("{}")
    benchmark = importlib.import_module(f"benchmarks.{name}")
    with pytest.raises(SystemExit) as stopped:
        benchmark.main(["--model", str(directory), "--cache-dir", str(tmp_path / "cache")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: no model directory at {directory}"), err
    assert f"train one with torchreal train --output-dir {directory}" in err
    assert not (tmp_path / "cache").exists()  # stopped before simulating anything
    # SystemExit(2) is all Python shows of it when run as a script: no traceback.


def test_every_benchmark_that_loads_a_model_is_checked_here():
    root = Path(__file__).resolve().parents[1] / "benchmarks"
    loading = {
        path.stem
        for path in root.glob("*.py")
        if any(
            call in path.read_text() for call in ("load_model(", "model_or_exit(", "load_problem(")
        )
    }
    assert loading == set(MODEL_BENCHMARKS) | set(TRAINING_BENCHMARKS) | set(SUITE_BENCHMARKS)


@pytest.mark.parametrize("name", SUITE_BENCHMARKS)
def test_the_benchmarks_of_the_suites_models_need_them(name, tmp_path, capsys):
    main = importlib.import_module(f"benchmarks.{name}").main
    (tmp_path / "station").mkdir()  # a directory without a model
    with pytest.raises(SystemExit) as stopped:
        main(["--models", str(tmp_path), "--structures", "station", "slider"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: no suite model of station, slider under {tmp_path}"), err
    assert "python benchmarks/structures.py --output-dir" in err


def test_the_first_stages_levers_render_as_a_table():
    from benchmarks._tables import first_stage_markdown as markdown

    row = {"training_patterns": 512, "uniform": {"inf": 0.96875, "30": 0.9}}
    table = markdown({"snrs": ["inf", "30"], "structures": {"slider": {"regression": row}}})
    assert table.splitlines()[2] == "| slider | regression | 512 | 96.9 | 90.0 |"


def test_the_regulariser_benchmark_renders_as_a_table():
    from benchmarks._tables import refine_regulariser_markdown as markdown

    row = {
        "correct": 0.979,
        "converged": 0.948,
        "mean_simulations": 22.12,
        "most_simulations": 60,
        "mean_seconds": 1.9,
    }
    table = markdown({"structures": {"beam": {"mujoco default 10^0.1": row}}})
    assert (
        table.splitlines()[2] == "| beam | mujoco default 10^0.1 | 97.9 | 94.8 | 22.1 | 60 | 1.90 |"
    )


@pytest.mark.parametrize("reads", ["features", "waveform"])
def test_the_first_stage_probe_reads_the_class_of_records_it_was_not_trained_on(reads):
    import types

    import numpy as np
    import torch

    from benchmarks.first_stage import COMMON, mlp_probe
    from torchreal.features import LogPowerDecay
    from torchreal.training.fitting import TrainingOptions

    # Two classes of a decaying 2 Hz mode: slow decay (class 0) and fast (class 1).
    t = np.arange(1000) * 0.01
    rng = np.random.default_rng(0)

    def responses(rates):
        return np.exp(-np.outer(rates, t)) * np.sin(2 * np.pi * 2.0 * t)

    rates = np.concatenate([rng.uniform(0.1, 0.3, 40), rng.uniform(0.6, 0.9, 40)])
    labels = np.repeat([0, 1], 40)
    train = types.SimpleNamespace(
        clean=torch.from_numpy(responses(rates)).float(), labels=torch.from_numpy(labels)
    )
    features = LogPowerDecay(dt=0.01, window=1.0, num_points=64)
    rms = float(train.clean.pow(2).mean().sqrt())
    read = mlp_probe(train, rms, features, TrainingOptions(**COMMON), reads)
    test = responses(np.array([0.15, 0.25, 0.7, 0.85])).astype(np.float32)
    assert read(test).tolist() == [0, 0, 1, 1]
    again = mlp_probe(train, rms, features, TrainingOptions(**COMMON), reads)  # seeded: the same
    assert np.array_equal(again(test + 1e-3), read(test + 1e-3))


# -- benchmarks/structures.py: the suite of structures ---------------------------------------

SUITE_CONFIGS = Path(__file__).resolve().parents[1] / "benchmarks" / "structures"


@pytest.mark.parametrize("name", ["station", "appendage", "slider", "pendulum", "beam"])
def test_each_config_of_the_suite_builds_its_structure_and_classes(name, tmp_path):
    import yaml

    from benchmarks.structures import SUITE
    from torchreal.lightning import RealizationModule, ResponseDataModule

    assert name in SUITE
    config = yaml.safe_load((SUITE_CONFIGS / f"{name}.yaml").read_text())
    assert set(config) <= {"output_dir", "repeats", "trainer", "data", "model"}
    assert config["trainer"]["logger"] is False  # config.yaml beside the model, for load_problem
    structure = config["data"]["structure"]
    (kind,) = set(structure) & {"station", "appendage"} or {None}
    if kind is None:  # an MJCF written for the suite, used as published: no sensor, no keyframe
        text = (SUITE_CONFIGS / structure["mjcf"]).read_text()
        assert "<sensor" not in text and "<keyframe" not in text
    elif kind == "station":  # its 12 s slew and 30 s records take long; 5 s hold the window
        structure = {kind: {**structure[kind], "duration": 5.0, "slew_duration": 3.0}}
    tiny = {"samples_per_region": 4, "max_regions": 2, "num_test": 1, "fine_knots": 4}
    options = {**config["data"], **tiny, "structure": structure, "cache_dir": str(tmp_path)}
    data = ResponseDataModule(**options, config_dir=str(SUITE_CONFIGS), progress=False, nthread=1)
    data.setup()
    assert data.partition is not None and len(data.partition.regions) == 2
    RealizationModule(**config["model"])


def test_the_suite_is_of_different_character():
    import yaml

    from benchmarks.structures import SUITE

    kinds = {}
    for name in SUITE:
        structure = yaml.safe_load((SUITE_CONFIGS / f"{name}.yaml").read_text())["data"][
            "structure"
        ]
        if "mjcf" in structure:
            text = (SUITE_CONFIGS / structure["mjcf"]).read_text()
            kinds[name] = (text, structure["joints"])
    assert len(kinds) >= 3
    assert any('type="slide"' in text for text, _ in kinds.values())
    assert any('gravity="0 0 -9.81"' in text for text, _ in kinds.values())
    assert any(len(joints) >= 2 for _, joints in kinds.values())  # one unknown, two joints


def test_the_suite_benchmark_has_help_and_refuses_bad_options(capsys):
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "structures.py"
    done = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert "--quick" in done.stdout and "--json" in done.stdout and "--set" in done.stdout
    from benchmarks.structures import parse_args

    with pytest.raises(SystemExit) as stopped:
        parse_args(["--draws", "0"])
    assert stopped.value.code == 2
    assert "--draws must be at least 1, received 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--set", "no-equals-sign"])
    args = parse_args(["--quick", "--set", "model.train_snrs=[.inf, 300, 100]"])
    assert args.set == {"model.train_snrs": "[.inf, 300, 100]"}  # the job parses the value
    assert args.draws == 2 and args.refine_records == 2


def _entry(first, refine, bayes, coverage):
    from benchmarks.structures import SNRS, aims

    rows = {
        "first-stage": dict(zip(SNRS, first, strict=True)),
        "refine": dict(zip(SNRS, refine, strict=True)),
        "bayes-estimate": dict(zip(SNRS, bayes, strict=True)),
    }
    return {
        "num_classes": 8,
        "accuracy": rows,
        "records": {"first-stage": 416, "refine": 40},
        "first_stage_on_refine_records": rows["first-stage"],
        "refine": {"knot_coverage_per_knot": coverage, "converged": 0.75, "mean_simulations": 31},
        "aims": aims(rows, coverage),
        "notes": {"sbi-npe": "sbi not installed"},
    }


def test_refine_is_judged_against_the_bayes_decision_on_its_own_records():
    from benchmarks.structures import SNRS, aims

    rows = {
        "first-stage": dict.fromkeys(SNRS, 1.0),
        "refine": dict.fromkeys(SNRS, 0.96875),  # one record of 32 on a class's face
        "bayes-estimate": dict.fromkeys(SNRS, 0.995),
    }
    assert not aims(rows, [0.9] * 4)["refine_within_1_of_bayes"]
    paired = dict.fromkeys(SNRS, 0.96875)  # the Bayes decision misses that record too
    judged = aims(rows, [0.9] * 4, paired)
    assert judged["refine_within_1_of_bayes"]
    assert judged["refine_minus_bayes"] == dict.fromkeys(SNRS, 0.0)


def test_the_suite_aims_are_judged_on_the_numbers():
    held = _entry([1.0, 0.99, 0.98, 0.95, 0.9], [1.0] * 5, [1.0, 1.0, 1.0, 0.97, 0.92], [0.9] * 4)
    assert held["aims"]["first_stage_within_3_of_bayes"]
    assert held["aims"]["never_2_worse_on_cleaner"] and held["aims"]["refine_within_1_of_bayes"]
    assert held["aims"]["coverage_85_95_at_every_knot"]
    # Worse on cleaner records (SNR 100 below SNR 15 by 5 points), a knot covered too rarely.
    missed = _entry([0.9, 0.85, 0.88, 0.9, 0.8], [0.95] * 5, [1.0] * 5, [0.9, 0.5, 0.9, 0.9])
    assert missed["aims"]["cleaner_worse_by_at_most"] == pytest.approx(0.05)
    assert not missed["aims"]["never_2_worse_on_cleaner"]
    assert not missed["aims"]["first_stage_within_3_of_bayes"]
    assert not missed["aims"]["refine_within_1_of_bayes"]
    assert not missed["aims"]["coverage_85_95_at_every_knot"]


def test_the_suite_json_renders_as_its_tables():
    from benchmarks._tables import structures_detail_markdown, structures_markdown
    from benchmarks.structures import ROWS, SNRS

    entry = _entry([1.0, 0.875, 0.9, 0.85, 0.8], [1.0] * 5, [1.0] * 5, [0.9, 0.5, 0.95, 1.0])
    results = {"structures": {"slider": entry}, "snrs": list(SNRS), "rows": list(ROWS)}
    results["band_level"] = 0.9
    compact = structures_markdown(results)
    assert "| slider | 8 | 100 / 100 / 100 | 88 / 100 / 100 |" in compact
    assert compact.splitlines()[2].endswith("| 90, 50, 95, 100 |")
    assert "`sbi-npe` is absent: sbi not installed." in compact
    detail = structures_detail_markdown(results)
    assert "| slider, first-stage | 416 | 100.0 | 87.5 | 90.0 | 85.0 | 80.0 |" in detail
    assert "| slider | -20.0 (missed) | 2.5 (missed) | 0.0 | 90, 50, 95, 100 (missed) |" in detail
    assert "sbi-npe," not in detail  # an absent row is not rendered
    assert "bayes-estimate on refine's records" not in detail  # none in this JSON
    entry["bayes_on_refine_records"] = dict.fromkeys(SNRS, 0.975)
    detail = structures_detail_markdown(results)
    assert "| slider, bayes-estimate on refine's records | 40 | 97.5 | 97.5 |" in detail


def test_the_suites_smooth_curves_render_as_their_table():
    from benchmarks._tables import structures_smooth_markdown
    from benchmarks.structures import ROWS, SNRS

    smooth = {
        "accuracy": {
            "first-stage": dict(zip(SNRS, [0.75, 0.7, 0.7, 0.65, 0.6], strict=True)),
            "refine": dict.fromkeys(SNRS, 0.8125),
        },
        "records": {"first-stage": 416, "refine": 40},
    }
    results = {"structures": {"beam": {"smooth": smooth}}, "snrs": list(SNRS), "rows": list(ROWS)}
    table = structures_smooth_markdown(results).splitlines()
    assert (
        table[0] == "| structure, row | records | SNR inf | SNR 100 | SNR 30 | SNR 15 | SNR 7.5 |"
    )
    assert table[2] == "| beam, first-stage | 416 | 75.0 | 70.0 | 70.0 | 65.0 | 60.0 |"
    assert table[3] == "| beam, refine | 40 | 81.2 | 81.2 | 81.2 | 81.2 | 81.2 |"
    assert len(table) == 4  # no row for a reader that did not run, none for the Bayes estimate


def test_a_gap_of_one_sign_on_every_structure_is_judged_on_their_mean():
    from benchmarks.structures import SNRS, pooled_sampling

    def entry(difference):
        gap = dict.fromkeys(SNRS, {"difference": difference, "se": 0.015})
        return {"sampling": {"first_stage_minus_bayes": gap, "refine_minus_bayes": gap}}

    # Each structure 4.5 points below the Bayes estimate: within its error (1.96 * 1.5 points).
    structures = {name: entry(-0.045) for name in ("a", "b", "c", "d")}
    pooled = pooled_sampling(structures)
    mean = pooled["first_stage_minus_bayes"]["7.5"]
    assert mean["difference"] == pytest.approx(-0.045)
    assert mean["se"] == pytest.approx(0.0075)  # sqrt(4 * 0.015^2) / 4
    assert pooled["verdicts"]["first_stage_minus_bayes"]["7.5"] == "missed"
    assert "emulated_minus_bayes" not in pooled  # no structure has it
    structures = {name: entry(-0.02) for name in ("a", "b")}
    assert pooled_sampling(structures)["verdicts"]["first_stage_minus_bayes"]["inf"] == "met"


def test_a_paired_difference_takes_the_test_cases_as_its_sampling_units():
    import numpy as np

    from benchmarks.structures import paired_difference

    # Four cases, two records each: case means 1, 0.5, 0, 1 against 1, 1, 0, 0.
    first = np.array([[1, 1], [1, 0], [0, 0], [1, 1]], dtype=bool)
    second = np.array([[1, 1], [1, 1], [0, 0], [0, 0]], dtype=bool)
    per_case = np.array([0.0, -0.5, 0.0, 1.0])
    got = paired_difference(first, second)
    assert got["difference"] == pytest.approx(per_case.mean())
    assert got["se"] == pytest.approx(per_case.std(ddof=1) / 2)
    # Other records of the same cases (the Bayes estimate's own draws): one record a case.
    assert paired_difference(first, second[:, :1])["difference"] == pytest.approx(0.125)
    assert paired_difference(first, first)["se"] == 0.0  # every case alike: no error
    with pytest.raises(ValueError, match="the same cases"):
        paired_difference(first, second[:3])


def test_an_aim_missed_by_less_than_its_sampling_error_is_told_apart():
    from benchmarks.structures import SAMPLING_Z, verdict

    assert verdict(-0.02, 0.01, -0.03) == "met"
    assert verdict(-0.04, 0.01, -0.03) == "within sampling error"  # 1 se short
    assert verdict(-0.03 - 1.01 * SAMPLING_Z * 0.01, 0.01, -0.03) == "missed"
    assert verdict(-0.04, 0.0, -0.03) == "missed"  # no spread: a miss is a miss
    assert verdict(0.96, 0.02, 0.85, 0.95) == "within sampling error"  # above the range
    assert verdict(0.99, 0.01, 0.85, 0.95) == "missed"
    assert verdict(0.82, 0.02, 0.85, 0.95) == "within sampling error"  # below it


def _sampled_entry(gap=0.0, spread=False, seed=0):
    """A suite entry's ``sampling`` from 128 cases: the first stage about ``gap`` below Bayes."""
    import numpy as np

    from benchmarks.structures import SNRS, sampling

    rng = np.random.default_rng(seed)
    cases = 128
    bayes = {s: np.ones((cases, 3), dtype=bool) for s in SNRS}
    # Spread: each case right with probability 1 - gap, its three records alike. Else the
    # first of every case's three records wrong: all cases alike.
    first = {}
    for s in SNRS:
        if spread:
            first[s] = np.repeat(rng.random((cases, 1)) >= gap, 3, axis=1)
        else:
            first[s] = np.tile([False, True, True], (cases, 1))
    refine = {s: np.ones(32, dtype=bool) for s in SNRS}
    inside = np.ones((32, len(SNRS), 2), dtype=bool)
    inside[:3, :, 1] = False  # knot 2 covered 90.6 %, knot 1 always
    return sampling({"first-stage": first, "bayes-estimate": bayes}, refine, refine, inside)


def test_the_suite_judges_each_aim_against_its_sampling_error():
    from benchmarks.structures import SNRS

    spread = _sampled_entry(0.04, spread=True)  # whole cases wrong: a wide interval
    assert spread["cases"] == 128 and spread["refine_cases"] == 32
    gaps = spread["first_stage_minus_bayes"]
    assert all(gaps[s]["se"] > 0.01 for s in SNRS)
    # 4 points below on average: a 3-point aim missed by less than its error somewhere.
    assert "within sampling error" in spread["verdicts"]["first_stage_minus_bayes"].values()
    even = _sampled_entry()  # one record in three wrong in every case alike
    gap = even["first_stage_minus_bayes"]["inf"]
    assert gap["difference"] == pytest.approx(-1 / 3) and gap["se"] == pytest.approx(0.0, abs=1e-12)
    assert set(even["verdicts"]["first_stage_minus_bayes"].values()) == {"missed"}
    assert even["verdicts"]["refine_minus_bayes"] == dict.fromkeys(SNRS, "met")
    assert "first_stage_minus_sbi" not in even  # sbi did not run
    coverage = even["coverage_per_knot"]
    assert coverage[0] == {"share": 1.0, "se": 0.0}
    assert coverage[1]["share"] == pytest.approx(29 / 32)
    assert even["verdicts"]["coverage_per_knot"] == ["missed", "met"]  # 100 % with no spread


def test_refines_bands_are_read_back_by_test_case():
    import numpy as np

    from benchmarks.accuracy import Outcome
    from benchmarks.structures import SNRS, _band_hits

    patterns = np.arange(6.0).reshape(3, 2)
    outcome = Outcome()
    for key in SNRS:
        outcome.extras.setdefault("patterns", []).append(patterns[:2])
        outcome.extras.setdefault("setting", []).append(np.array([key, key]))
        outcome.extras.setdefault("band_lower", []).append(patterns[:2] - 0.5)
        outcome.extras.setdefault("band_upper", []).append(patterns[:2] + [[0.5, -0.1], [1, 1]])

    def concatenated():
        return {k: np.concatenate(v) for k, v in outcome.extras.items()}

    hits = _band_hits(concatenated(), patterns, 2)
    assert hits.shape == (2, len(SNRS), 2)
    assert hits[0, :, 1].sum() == 0 and hits[1].all() and hits[0, :, 0].all()
    outcome.extras["patterns"][2] = patterns[1:]  # another case's record at SNR 30
    with pytest.raises(ValueError, match="SNR 30 are not the first 2 cases"):
        _band_hits(concatenated(), patterns, 2)


def test_the_suite_renders_its_aims_with_their_sampling_error():
    from benchmarks._tables import structures_sampling_markdown
    from benchmarks.structures import SNRS

    results = {
        "snrs": list(SNRS),
        "structures": {"pendulum": {"sampling": _sampled_entry()}},
    }
    table = structures_sampling_markdown(results).splitlines()
    assert table[0] == "| structure, aim | SNR inf | SNR 100 | SNR 30 | SNR 15 | SNR 7.5 |"
    gap = "| pendulum, first stage - Bayes estimate (aim >= -3) |" + " -33.3 ± 0.0 (missed) |" * 5
    assert table[2] == gap
    assert (
        table[3] == "| pendulum, refine - Bayes on its records (aim >= -1) |" + " 0.0 ± 0.0 |" * 5
    )
    assert "sbi-npe" not in "\n".join(table)  # no sbi row where sbi did not run
    assert table[-3:-1] == ["| structure | knot 1 | knot 2 |", "| --- | --- | --- |"]
    assert table[-1].startswith("| pendulum | 100 ± 0 (missed) | 91 ± ")
    assert not any(line.startswith("| mean of") for line in table)  # a JSON without "pooled"
    from benchmarks.structures import pooled_sampling

    results["structures"]["beam"] = {"sampling": _sampled_entry()}
    results["pooled"] = pooled_sampling(results["structures"])
    table = structures_sampling_markdown(results).splitlines()
    mean = "| mean of 2, first stage - Bayes estimate (aim >= -3) |" + " -33.3 ± 0.0 (missed) |" * 5
    assert mean in table
    assert table.index(mean) < table.index("| structure | knot 1 | knot 2 |")


def test_the_suite_runs_with_other_training_options_render_side_by_side():
    from benchmarks._tables import structures_options_markdown
    from benchmarks.structures import SNRS

    one = _entry([1.0, 0.875, 0.9, 0.85, 0.8], [1.0] * 5, [1.0] * 5, [0.9] * 4)
    two = _entry([0.5, 0.75, 0.9, 0.85, 0.8], [1.0] * 5, [1.0] * 5, [0.9] * 4)
    runs = {
        label: {"structures": {"slider": entry}, "snrs": list(SNRS)}
        for label, entry in (("default", one), ("wider", two))
    }
    table = structures_options_markdown(runs).splitlines()
    assert table[2] == "| slider | default | 100.0 | 87.5 | 90.0 | 85.0 | 80.0 | 2.5 |"
    assert table[3] == "| slider | wider | 50.0 | 75.0 | 90.0 | 85.0 | 80.0 | 40.0 |"


# -- benchmarks/robustness.py: records from imperfect tests -----------------------------------


def _conditions(**accuracies):
    base = {"first_stage": 0.5, "refine": 0.9, "refine_nuisance": 1.0}
    names = {"well": "well-specified, SNR 30", "stiff": "stiffness +2 %", "gain": "gain +10 %"}
    return {names[k]: base | {"refine_nuisance": v} for k, v in accuracies.items()}


def test_the_robustness_aims_are_judged_on_the_numbers():
    from benchmarks.robustness import judge

    detected = {"refine_nuisance": {"detection_at_calibrated": 0.96}}
    held = judge(_conditions(well=0.8, stiff=0.76, gain=0.8), detected)
    assert held["keeps_95_percent"] and held["detects_95_percent_at_1_percent"]
    assert held["refine_nuisance_kept"]["stiffness +2 %"] == pytest.approx(0.95)
    missed = judge(
        _conditions(well=0.8, stiff=0.75, gain=0.8),
        {"refine_nuisance": {"detection_at_calibrated": 0.9}},
    )
    assert not missed["keeps_95_percent"] and not missed["detects_95_percent_at_1_percent"]


def test_the_robustness_results_render_with_their_aims():
    import json

    from benchmarks._tables import ROBUSTNESS_HEADLINE, robustness_markdown
    from benchmarks.robustness import judge

    results = json.loads(
        (Path(__file__).resolve().parents[1] / "results/robustness.json").read_text()
    )
    assert set(results["structures"]) == {"station", "appendage"}
    for entry in results["structures"].values():
        # The aims are judged on their own, larger set of records under their conditions.
        assert entry["aim_records"] > entry["records"]
        assert entry["aims"] == judge(entry["aim_conditions"], entry["misfit"])
    table = robustness_markdown(results, conditions=ROBUSTNESS_HEADLINE)
    assert len(table.splitlines()) == 2 + len(ROBUSTNESS_HEADLINE) + 1
    station = results["structures"]["station"]["conditions"]["stiffness +2 %"]
    keys = ("first_stage", "emulated", "refine", "refine_nuisance", "refine_frequency")
    cells = " / ".join(f"{100 * station[k]:.0f}" for k in keys)
    assert f"| stiffness +2 % | {cells} |" in table


@pytest.mark.slow
def test_the_robustness_benchmark_runs_end_to_end(tmp_path):
    from benchmarks import robustness

    output, plot = tmp_path / "robustness.json", tmp_path / "robustness.png"
    argv = ["--records", "1", "--structures", "station", "--json", str(output)]
    assert robustness.main([*argv, "--plot", str(plot)]) == 0
    results = __import__("json").loads(output.read_text())["structures"]["station"]
    assert set(results["conditions"]) >= {"stiffness +2 %", "trigger +0.1 s", "pink noise, SNR 15"}
    assert 0.0 <= results["conditions"]["stiffness +2 %"]["emulated"] <= 1.0
    assert results["misfit"]["refine_nuisance"]["curve"]["threshold"][0] == 0.9
    assert plot.stat().st_size > 0


@pytest.mark.slow
def test_the_suite_runs_end_to_end_quick(tmp_path):
    # --quick: 8 samples per region, 16 cases, refine on 2 records (its small polynomial
    # once magnified float32 rounding past the batched path's check: an AssertionError).
    import importlib.util
    import json

    from benchmarks import structures

    output = tmp_path / "structures.json"
    argv = ["--quick", "--structures", "slider", "--output-dir", str(tmp_path / "models")]
    structures.main([*argv, "--cache-dir", str(tmp_path / "cache"), "--json", str(output)])
    entry = json.loads(output.read_text())["structures"]["slider"]
    sampled = entry["sampling"]
    assert sampled["cases"] == 16 and sampled["refine_cases"] == 2
    has_sbi = importlib.util.find_spec("sbi") is not None
    assert ("first_stage_minus_sbi" in sampled) == has_sbi
    for snr, accuracy in entry["accuracy"]["first-stage"].items():  # the same records
        gap = sampled["first_stage_minus_bayes"][snr]["difference"]
        assert gap == pytest.approx(accuracy - entry["accuracy"]["bayes-estimate"][snr])
    for snr, accuracy in entry["accuracy"]["emulated"].items():  # every record, one gap each
        gap = sampled["emulated_minus_bayes"][snr]["difference"]
        assert gap == pytest.approx(accuracy - entry["accuracy"]["bayes-estimate"][snr])
        assert entry["aims"]["emulated_minus_bayes"][snr] == pytest.approx(gap)
    assert entry["records"]["emulated"] == entry["records"]["first-stage"]
    assert ("emulated_minus_sbi" in sampled) == has_sbi
    shares = [c["share"] for c in sampled["coverage_per_knot"]]
    assert shares == pytest.approx(entry["refine"]["knot_coverage_per_knot"])
    assert set(sampled["verdicts"]["refine_minus_bayes"].values()) <= {
        "met",
        "within sampling error",
        "missed",
    }
    smooth = entry["smooth"]  # the smooth curves: every reader, as many records as on uniform
    assert set(smooth["accuracy"]) == set(entry["accuracy"]) - {"bayes-estimate"}
    assert smooth["records"] == entry["records"]
    assert all(0.0 <= a <= 1.0 for row in smooth["accuracy"].values() for a in row.values())
    pooled = json.loads(output.read_text())["pooled"]
    assert pooled["structures"] == ["slider"]  # one structure: its own differences
    for snr, gap in sampled["first_stage_minus_bayes"].items():
        assert pooled["first_stage_minus_bayes"][snr] == pytest.approx(gap)


def test_the_suites_stamp_names_its_config_inside_the_checkout():
    # A copy of the checkout elsewhere (a snapshot a long run reads) resumes its models.
    from benchmarks.structures import CONFIGS, _stamp

    stamp = _stamp(CONFIGS / "slider.yaml", {"data.max_regions": 4})
    assert stamp["config"] == "benchmarks/structures/slider.yaml"
    assert stamp["data.max_regions"] == 4 and len(stamp["sha256"]) == 64


def test_the_suites_figure_is_drawn_from_its_json(tmp_path, capsys):
    from benchmarks import structures

    committed = Path(__file__).resolve().parents[1] / "results" / "structures.json"
    result = structures.main(["--replot", str(committed), "--plot", str(tmp_path / "s.png")])
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(result["structures"]) == set(structures.SUITE)
    with pytest.raises(SystemExit) as exit_info:
        structures.main(["--replot", str(committed)])
    assert exit_info.value.code == 2
    assert "--replot draws --plot" in capsys.readouterr().err
