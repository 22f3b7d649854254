"""Classifier layers: Fisher projection, Hamming similarity, maxnet (paper sections II.B-C)."""

from torchreal.nn.classifier import RealizationClassifier
from torchreal.nn.exemplars import init_exemplars
from torchreal.nn.fisher import FisherProjection, fisher_directions, scatter_matrices
from torchreal.nn.fit import fit_classifier
from torchreal.nn.hamming import HammingSimilarity, class_scores, hamming_similarity
from torchreal.nn.maxnet import MaxNet, MaxNetResult, maxnet
from torchreal.nn.regression import FeatureCentring, PatternRegression

__all__ = [
    "FeatureCentring",
    "FisherProjection",
    "HammingSimilarity",
    "MaxNet",
    "MaxNetResult",
    "PatternRegression",
    "RealizationClassifier",
    "class_scores",
    "fisher_directions",
    "fit_classifier",
    "hamming_similarity",
    "init_exemplars",
    "maxnet",
    "scatter_matrices",
]
