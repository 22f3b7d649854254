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


def test_a_count_of_samples_is_window_samples_and_a_window_is_seconds():
    import inspect

    import torch

    from torchreal.data import ProportionalNoise
    from torchreal.features import LogPowerDecay

    assert LogPowerDecay(window=1.36).window_samples == 136  # window in seconds
    x = torch.sin(torch.linspace(0.0, 60.0, 1000))[None]
    new = ProportionalNoise(0.1, 1e-4, window_samples=50)
    with pytest.warns(DeprecationWarning, match="spelled window_samples"):
        old = ProportionalNoise(0.1, 1e-4, window=50)
    assert old.window_samples == new.window_samples == 50
    assert torch.equal(
        old(x, torch.Generator().manual_seed(0)), new(x, torch.Generator().manual_seed(0))
    )
    # No public signature of the noise models names a count of samples plain "window".
    for name in ("local_rms",):
        from torchreal.data import noise

        assert "window" not in inspect.signature(getattr(noise, name)).parameters
