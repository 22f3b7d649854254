"""Every option of the training job is checked before anything is simulated: error:, exit 2."""

import logging
import re
import sys

import pytest

from torchreal.cli import main as cli

BAD = [
    ("--data.samples_per_region", "-4", "data.samples_per_region must be at least 2"),
    ("--data.relative_threshold", ".nan", "data.relative_threshold must be a finite number"),
    ("--data.relative_threshold", "0", "data.relative_threshold must be positive"),
    ("--data.max_regions", "0", "data.max_regions must be at least 1"),
    ("--data.num_test", "-1", "data.num_test must be at least 1"),
    ("--data.fine_knots", "0", "data.fine_knots must be at least 1"),
    ("--data.train_snr", "[-5]", r"data.train_snr\[0\] must be positive"),
    ("--data.batch_size", "0", "data.batch_size must be at least 1"),
    ("--data.seed", "-1", "data.seed must be at least 0"),
    ("--data.nthread", "0", "data.nthread must be in \\[1, 1024\\]"),
    ("--data.structure", "{station: {duration: 1e7}}", "does not fit in memory"),
    ("--data.structure", "{station: {duration: 1e5}}", "need 7.2 GiB for the training set"),
    ("--model.exemplars_per_class", "0", "model.exemplars_per_class must be at least 1"),
    ("--model.num_components", "0", "model.num_components must be at least 1"),
    ("--model.shrinkage", "{faithful: 2.0}", r"model.shrinkage.faithful must lie in \[0, 1\]"),
    ("--model.shrinkage", "{other: 0.1}", "model.shrinkage's keys must be one of"),
    ("--model.lr", ".nan", "model.lr must be a finite number"),
    ("--model.attract_epochs", "-1", "model.attract_epochs must be at least 0"),
    ("--model.lvq_mode", "bogus", "model.lvq_mode must be one of"),
    ("--model.train_snrs", "[-5]", r"model.train_snrs\[0\] must be positive"),
    ("--model.train_snrs", "[]", "model.train_snrs must not be empty"),
    ("--model.train_levels", "[.inf]", r"model.train_levels\[0\] must be a finite number"),
    ("--model.train_floor", "0", "model.train_floor must be positive"),
    ("--model.copies", "0", "model.copies must be at least 1"),
    ("--model.recommended", "best", "model.recommended must be one of"),
    ("--model.seed", "-1", "model.seed must be at least 0"),
    ("--model.fisher_cells", "0", "model.fisher_cells must be at least 1"),
    ("--model.waveform_components", "-1", "model.waveform_components must be at least 0"),
    ("--model.waveform_components", "2.5", "waveform_components"),  # the parser's type check
    ("--repeats", "-1", "repeats must be at least 1"),
    ("--data.num_test", "3.5", "num_test"),  # the parser's own type check
    # Lightning's -1 is an endless run; the job trains a fixed number of epochs
    ("--trainer.max_epochs", "-1", "trainer.max_epochs must be at least 1"),
    ("--trainer.max_epochs", "-5", "trainer.max_epochs must be at least 1"),
    ("--trainer.max_epochs", "ten", 'key "trainer.max_epochs"'),  # the parser's type check
    ("--trainer.min_epochs", "-2", "trainer.min_epochs must be at least 0"),
    ("--trainer.max_steps", "0", "trainer.max_steps must be at least 1"),
    ("--trainer.devices", "0", "trainer.devices must be at least 1"),
    ("--trainer.devices", "-3", "trainer.devices must be at least 1"),
    ("--trainer.log_every_n_steps", "-1", "trainer.log_every_n_steps must be at least 1"),
    ("--trainer.accumulate_grad_batches", "0", "trainer.accumulate_grad_batches must be at"),
    ("--trainer.num_nodes", "0", "trainer.num_nodes must be at least 1"),
    ("--trainer.gradient_clip_val", ".inf", "trainer.gradient_clip_val must be a finite"),
    ("--trainer.limit_train_batches", "-0.5", "trainer.limit_train_batches must be at least 0"),
    ("--trainer.precision", "7", "trainer"),  # Lightning's refusal, said in one line
]


@pytest.fixture(autouse=True)
def _lightning_logs_to_this_tests_stderr(monkeypatch):
    # Lightning's loggers keep the stream that was sys.stderr when they were made: under
    # capsys, an earlier test's, closed since ("--- Logging error ---" with a traceback).
    names = [n for n in logging.root.manager.loggerDict if n.startswith("lightning")]
    for name in names:
        for handler in logging.getLogger(name).handlers:
            if isinstance(handler, logging.StreamHandler):
                monkeypatch.setattr(handler, "stream", sys.stderr)


@pytest.mark.parametrize(("option", "value", "message"), BAD, ids=[f"{o}={v}" for o, v, _ in BAD])
def test_a_bad_option_is_refused_before_anything_is_simulated(
    tmp_path, capsys, option, value, message
):
    cache = tmp_path / "cache"
    status = cli(
        ["train", "--config", "quick", "--output-dir", str(tmp_path / "out")]
        + ["--data.cache_dir", str(cache), "--data.progress", "false", option, value]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert re.search(f"error: .*{message}", err), err[-1500:]
    assert "Traceback" not in err
    assert not cache.exists()  # nothing was designed, simulated or cached
