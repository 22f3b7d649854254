"""The training module's noise streams: each batch, rank and the monitor draw their own."""

import torch

from torchreal.lightning import RealizationModule


def _first_draws(generator):
    return torch.randn(16, generator=generator)


def test_the_monitor_noise_is_no_training_batch_stream():
    module = RealizationModule(seed=0)
    monitor = _first_draws(module._monitor_generator(0))
    batches = [_first_draws(module._generator(b)) for b in range(256)]
    assert all(not torch.equal(monitor, b) for b in batches)
    assert not torch.equal(monitor, _first_draws(module._monitor_generator(1)))
    # ...and the batches' streams are distinct from one another.
    assert len({tuple(b.tolist()) for b in batches}) == len(batches)
    # The shipped models' stream on rank 0 (a single process) is kept as trained.
    expected = torch.Generator().manual_seed((0 * 1_000_003 + 0) * 1_000_003 + 5)
    assert torch.equal(_first_draws(module._generator(5)), _first_draws(expected))
