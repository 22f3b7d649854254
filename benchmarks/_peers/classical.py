r"""Classical peers on the 256 log-power features: LDA + nearest centroid, k-NN and an MLP.

Each is fit on features (N, 256) with labels (N,) and answers class probabilities (N, C):

- ``LdaNearestCentroid``: scikit-learn's LDA (eigen solver, Ledoit-Wolf shrinkage) to C - 1
  dimensions, then the nearest class centroid there. Its probabilities are a softmax of the
  negative squared distances, :math:`p_c \propto \exp(-|z - \mu_c|^2 / 2 s^2)`, with
  :math:`s^2` the training set's within-class variance per projected dimension: the posterior
  of equal-prior isotropic Gaussians about the centroids, the analogue of torchreal's
  calibrated temperature.
- ``NearestNeighbours``: standardised features, k-NN; probabilities are the vote fractions.
- ``Perceptron``: standardised features, scikit-learn's ``MLPClassifier`` (early stopping).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import softmax
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.neighbors import KNeighborsClassifier, NearestCentroid
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

__all__ = ["LdaNearestCentroid", "NearestNeighbours", "Perceptron"]


def _all_classes(
    probabilities: NDArray[np.float64], classes: NDArray[np.int64], num_classes: int
) -> NDArray[np.float64]:
    """Columns of ``classes`` spread onto all ``num_classes`` (a class unseen in training: 0)."""
    full = np.zeros((probabilities.shape[0], num_classes))
    full[:, classes] = probabilities
    return full


class LdaNearestCentroid:
    """Fisher projection (LDA, eigen) and the nearest class centroid, with Gaussian posteriors."""

    def __init__(self, num_classes: int) -> None:
        self.num_classes = num_classes
        self.lda = LinearDiscriminantAnalysis(
            solver="eigen", shrinkage="auto", n_components=num_classes - 1
        )
        self.centroids = NearestCentroid()
        self.variance = 1.0

    def fit(self, features: NDArray[np.float64], labels: NDArray[np.int64]) -> LdaNearestCentroid:
        z = self.lda.fit(features, labels).transform(features)
        self.centroids.fit(z, labels)
        mean = self.centroids.centroids_[np.searchsorted(self.centroids.classes_, labels)]
        self.variance = float(np.mean((z - mean) ** 2))
        return self

    def predict_proba(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        z = self.lda.transform(features)
        squared = ((z[:, None, :] - self.centroids.centroids_[None]) ** 2).sum(-1)
        p = softmax(-squared / (2.0 * self.variance), axis=1)
        return _all_classes(p, self.centroids.classes_, self.num_classes)


class _Pipeline:
    """A scikit-learn pipeline whose probabilities cover all C classes."""

    pipeline: Pipeline

    def __init__(self, num_classes: int) -> None:
        self.num_classes = num_classes

    def fit(self, features: NDArray[np.float64], labels: NDArray[np.int64]) -> _Pipeline:
        self.pipeline.fit(features, labels)
        return self

    def predict_proba(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        p = self.pipeline.predict_proba(features)
        return _all_classes(p, self.pipeline.classes_, self.num_classes)


class NearestNeighbours(_Pipeline):
    """k nearest neighbours of the standardised features; vote fractions as probabilities."""

    def __init__(self, num_classes: int, k: int = 25) -> None:
        super().__init__(num_classes)
        self.pipeline = make_pipeline(StandardScaler(), KNeighborsClassifier(n_neighbors=k))


class Perceptron(_Pipeline):
    """A two-hidden-layer MLP on the standardised features (fixed seed, early stopping)."""

    def __init__(self, num_classes: int, hidden: tuple[int, ...] = (128, 64), seed: int = 0):
        super().__init__(num_classes)
        self.pipeline = make_pipeline(
            StandardScaler(),
            MLPClassifier(
                hidden_layer_sizes=hidden,
                alpha=1e-3,
                early_stopping=True,
                max_iter=500,
                random_state=seed,
            ),
        )
