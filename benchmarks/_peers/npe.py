r"""Neural posterior estimation (sbi's NPE, a masked autoregressive flow) as a classifier.

The flow learns the posterior of the knot values given the 256 log-power features, in the
box's logit space,

.. math::
    \eta = \operatorname{logit}\frac{\theta - l}{u - l}, \qquad
    \theta = l + (u - l)\,\sigma(\eta),

so that every sample it draws maps back inside the box. A class's probability is the share of
posterior samples that fall in its region (``partition.classify``). The training pairs are the
peers' noisy copies of the dichotomy's simulations, which put p simulations in every class: the
posterior it learns is the one under that design's prior (equal class masses), not under the
uniform prior of the ``uniform`` test set. sbi's prior here is the logit image of the uniform
box, a standard logistic per knot; with simulations given, single-round NPE uses it only for
its support (all of :math:`\mathbb{R}^K`, so nothing is rejected).
"""

from __future__ import annotations

import contextlib
import io
import time
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from sbi.inference import NPE
from sbi.neural_nets import posterior_nn
from torch.distributions import Independent, SigmoidTransform, TransformedDistribution, Uniform

from torchreal.patterns import Partition

__all__ = ["PosteriorClasses"]

# sbi's notes on choices made here on purpose: the prior (a logistic per knot) has no mean
# attribute, and the sampling batch is capped for memory.
_EXPECTED = ("The passed discrete prior has no mean", "Capping max_sampling_batch_size")

# Training patterns strictly inside the box; a logit of 0 or 1 would be infinite.
_EDGE = 1e-6


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Hide the expected warnings and sbi's own prints (the epoch count is kept)."""
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        for message in _EXPECTED:
            warnings.filterwarnings("ignore", message=message)
        yield


class _NoTracker:
    """sbi's tracker protocol, logging nothing (the default writes ``sbi-logs/`` into the cwd)."""

    log_dir = None

    def log_metric(self, name: str, value: float, step: int | None = None) -> None:
        pass

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        pass

    def log_params(self, params: dict[str, Any]) -> None:
        pass

    def add_figure(self, name: str, figure: Any, step: int | None = None) -> None:
        pass

    def flush(self) -> None:
        pass


class PosteriorClasses:
    """NPE (MAF) in logit space; class probabilities from posterior samples.

    Args:
        partition: the pattern classes (and, through ``partition.space``, the box).
        max_epochs: the most training epochs (None: until validation stops improving for
            ``stop_after_epochs``).
        stop_after_epochs: sbi's early-stopping patience.
        samples: posterior samples per record for the class probabilities.
        hidden_features: MAF hidden units.
        num_transforms: MAF layers.
        seed: torch seed of the training and of the sampling.
    """

    def __init__(
        self,
        partition: Partition,
        *,
        max_epochs: int | None = None,
        stop_after_epochs: int = 20,
        samples: int = 1000,
        hidden_features: int = 50,
        num_transforms: int = 5,
        seed: int = 0,
    ) -> None:
        self.partition = partition
        self.lower = np.asarray(partition.space.lower, dtype=np.float64)
        self.width = np.asarray(partition.space.upper, dtype=np.float64) - self.lower
        self.max_epochs, self.stop_after_epochs = max_epochs, stop_after_epochs
        self.samples, self.seed = samples, seed
        self.builder = posterior_nn(
            model="maf", hidden_features=hidden_features, num_transforms=num_transforms
        )
        self.posterior = None
        self.epochs = 0
        self.seconds = 0.0

    def logit(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, K) knot values -> (N, K) logits of their place in the box."""
        z = np.clip((np.asarray(theta) - self.lower) / self.width, _EDGE, 1 - _EDGE)
        return np.log(z) - np.log1p(-z)

    def theta(self, eta: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., K) logits -> (..., K) knot values inside the box."""
        return self.lower + self.width / (1.0 + np.exp(-eta))

    def fit(self, features: NDArray[np.float64], theta: NDArray[np.float64]) -> PosteriorClasses:
        """Train on features (N, 256) of simulations of patterns ``theta`` (N, K)."""
        start = time.perf_counter()
        torch.manual_seed(self.seed)
        k = self.lower.size
        prior = Independent(
            TransformedDistribution(Uniform(torch.zeros(k), torch.ones(k)), SigmoidTransform().inv),
            1,
        )
        inference = NPE(
            prior=prior,
            density_estimator=self.builder,
            tracker=_NoTracker(),
            show_progress_bars=False,
        )
        inference.append_simulations(
            torch.as_tensor(self.logit(theta), dtype=torch.float32),
            torch.as_tensor(features, dtype=torch.float32),
        )
        with _quiet():
            estimator = inference.train(
                training_batch_size=256,
                stop_after_epochs=self.stop_after_epochs,
                max_num_epochs=2**31 - 1 if self.max_epochs is None else self.max_epochs,
            )
            self.posterior = inference.build_posterior(estimator)
        self.epochs = int(inference.summary["epochs_trained"][-1])
        self.seconds = time.perf_counter() - start
        return self

    def _knot_samples(self, features: NDArray[np.float64], purpose: str) -> NDArray[np.float64]:
        """(N, 256) features -> (S, N, K) posterior samples of the knot values (in the box)."""
        if self.posterior is None:
            raise ValueError(f"fit the estimator before asking it for {purpose}")
        torch.manual_seed(self.seed)
        x = torch.as_tensor(features, dtype=torch.float32)
        with torch.no_grad(), _quiet():
            eta = self.posterior.sample_batched(
                (self.samples,), x=x, show_progress_bars=False
            ).numpy()  # (S, N, K)
        return self.theta(eta.astype(np.float64))

    def posterior_mean(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 256) features -> (N, K) posterior mean of the knot values (in the box)."""
        return self._knot_samples(features, "a posterior mean").mean(axis=0)

    def predict_proba(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 256) features -> (N, C) posterior mass of each class."""
        theta = self._knot_samples(features, "probabilities")
        labels = self.partition.classify(theta.reshape(-1, theta.shape[-1]))
        labels = labels.reshape(self.samples, -1)
        c = self.partition.num_classes
        counts = np.stack([np.bincount(row[row >= 0], minlength=c) for row in labels.T])
        return counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
