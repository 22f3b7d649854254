"""The result tables of the README and the docs pages are the committed results, rendered.

Their code blocks run in tests/test_docs.py.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks._tables import markdown_tables, replace_block

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
REPRODUCTION = (ROOT / "docs" / "reproduction.md").read_text()
GENERATED = re.compile(r"^<!-- generated: ([\w-]+) -->$", re.MULTILINE)


def test_readme_tables_agree_with_the_committed_results():
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "readme_tables.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_a_changed_number_is_caught():
    results = json.loads((ROOT / "results" / "paper.json").read_text())
    results["noise_aware"]["uniform"]["fixed_noise"][2]["accuracy"] += 0.01
    assert replace_block(REPRODUCTION, "paper", markdown_tables(results)) != REPRODUCTION
    with pytest.raises(ValueError, match="no block"):
        replace_block(README, "absent", "")


def test_the_rendered_rows_are_the_results():
    results = json.loads((ROOT / "results" / "paper.json").read_text())
    table = markdown_tables(results)
    row = next(line for line in table.splitlines() if line.startswith("| uniform, noise_aware"))
    expected = [
        f"{100 * r['accuracy']:.1f}" for r in results["noise_aware"]["uniform"]["fixed_noise"]
    ]
    assert re.findall(r"\d+\.\d", row) == expected


def test_the_quick_start_has_the_two_commands_ci_runs():
    assert README.startswith("# torchreal\n\n## Quick start\n\n```bash\n")
    block = README.split("## Quick start", 1)[1].split("```")[1]
    lines = [line for line in block.splitlines()[1:] if line.strip()]
    assert lines[0] == "pip install torch==2.13.0 && pip install . && torchreal train"
    assert lines[1].startswith("pip install torch==2.13.0") and "pytest" in lines[1]
    assert "lint-imports" in (ROOT / ".ci" / "run").read_text()


def test_the_readme_is_a_front_page():
    assert len(README.splitlines()) <= 180
    for page in re.findall(r"\]\((docs/[\w.-]+\.md)", README):
        assert (ROOT / page).is_file(), page


def test_every_generated_block_is_rendered_from_its_results():
    from scripts.readme_tables import BLOCKS

    pages = ["README.md", *(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]
    for page in pages:
        found = GENERATED.findall((ROOT / page).read_text())
        assert len(found) == len(set(found)), f"{page}: a block twice"
        assert set(found) == set(BLOCKS.get(page, {})), f"{page}: {found} against the script"


def test_the_headline_rows_are_the_accuracy_results():
    from benchmarks._tables import headline_markdown

    results = json.loads((ROOT / "results" / "accuracy.json").read_text())
    table = headline_markdown(results)
    for method in ("torchreal-refine", "sbi-npe", "bayes-estimate"):
        row = next(line for line in table.splitlines() if line.startswith(f"| {method} |"))
        expected = [f"{100 * results['uniform'][method][s]:.1f}" for s in ("inf", "30", "15")]
        assert re.findall(r"\d+\.\d", row)[:3] == expected
    assert "5%/5e-05" not in table  # Table 1's settings only
    assert table.splitlines()[2].startswith("| paper, Table 1 | 100.00 |")


def test_accuracy_tables_render_every_method_and_skip_rows_short_of_the_subset():
    from benchmarks._tables import accuracy_markdown, costs_markdown

    results = {
        "settings": ["inf", "15"],
        "uniform": {"a": {"inf": 1.0, "15": 0.5}, "slow": {"inf": 1.0, "15": 0.75}},
        "centre": {"a": {"inf": 1.0, "15": 1.0}, "slow": {"inf": 1.0, "15": 1.0}},
        "records": {"a": {"total": 40}, "slow": {"total": 4}, "rare": {"total": 1}},
        "calibration": {"a": 0.0312},
        "sets": {"a": {"size": 1.25, "hit_rate": 0.9}},
        "seconds": {"a": {"fit": 2.0, "per_response": 0.001}, "slow": {"per_response": 1.5}},
        "matched": {
            "slow": {
                "uniform": {"a": {"inf": 1.0, "15": 0.25}, "slow": {}, "rare": {}},
                "centre": {"a": {}, "slow": {}, "rare": {}},
            }
        },
    }
    table = accuracy_markdown(results)
    assert "| a | 100.0 | 50.0 |" in table and "| slow | 100.0 | 75.0 |" in table
    costs = costs_markdown(results)
    assert "| a | 0.031 | 1.25 | 90.0 | 2.0 | 0.001 | 40 |" in costs
    assert "| slow | - | - | - | - | 1.5 | 4 |" in costs
    subset = accuracy_markdown(results, matched="slow")
    assert "| a | 100.0 | 25.0 |" in subset and "rare" not in subset and "ECE" not in subset
    assert "ECE" in costs  # the calibration columns are the costs table's, not the accuracy's


def test_protocol_and_knot_rows_are_their_runs():
    from benchmarks._tables import knots_markdown, protocols_markdown

    def run(value, snrs):
        def rows(key, **extra):
            return [{key: k, "accuracy": value, **extra} for k in ("inf", 30.0)]

        tables = {
            "fixed_noise": rows("snr"),
            "absolute_noise": [{"std": 5e-5, "snr": 21.5, "accuracy": value}],
            "proportional_noise": [{"level": 0.05, "floor": 5e-5, "accuracy": value}],
        }
        return {
            "num_classes": 16,
            "training_noise": {"snrs": snrs, "levels": [], "floor": None},
            "noise_aware": {"uniform": tables, "centre": tables, "smooth": tables},
        }

    table = protocols_markdown({"a": run(0.5, ["inf", 30.0]), "b": run(0.25, ["inf", 8.0])})
    assert "| a: SNR inf, 30 | 50.0 | 50.0 | 50.0 |" in table
    assert "| b: SNR inf, 8 | 25.0 | 25.0 | 25.0 |" in table
    assert "| paper, Table 1 | 100.00 | 100.00 | 100.00 |" in table  # 5e-5 is the paper's SNR 30
    knots = {
        "knots": {"current": [1.0, 2.0], "proposed": [0.5, 1.5]},
        "segment_times": {
            "current": {"mean": [0.9, 0.1, 0.0]},
            "proposed": {"mean": [0.5, 0.4, 0.1]},
        },
    }
    table = knots_markdown(knots, {"current": run(0.5, []), "proposed": run(0.75, [])})
    assert "| proposed | 0.5, 1.5 | 50.0 | 40.0 | 10.0 |" in table
    assert "| proposed | 16 | 75.0 | - | - | 75.0 |" in table  # this run has no SNR 15 or 7.5
