"""One spelling per idea: results written by 0.2 read back under 0.3's names."""

import json
from pathlib import Path

import pytest

from torchreal.evaluation import bayes_estimate

ROOT = Path(__file__).resolve().parents[1]


def test_the_bayes_estimate_reads_under_either_key():
    rows = [{"snr": 30.0, "accuracy": 0.9}]
    assert bayes_estimate({"bayes_estimate": {"uniform": rows}}) == {"uniform": rows}
    assert bayes_estimate({"bayes_limit": {"uniform": rows}}) == {"uniform": rows}  # 0.2
    with pytest.raises(KeyError, match="no 'bayes_estimate'"):
        bayes_estimate({})


def test_the_committed_results_use_one_spelling():
    for path in sorted((ROOT / "results").glob("*.json")):
        text = path.read_text()
        assert '"bayes_limit"' not in text, path.name
        if path.name.startswith(("paper", "appendage")):
            assert set(bayes_estimate(json.loads(text))) == {"uniform", "centre"}
