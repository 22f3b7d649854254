"""What :func:`torchreal.realize` needs to turn a fitted classifier's scores into an answer."""

from __future__ import annotations

import torch

from torchreal.nn import RealizationClassifier

__all__ = ["calibrate"]


def calibrate(
    classifier: RealizationClassifier, responses: torch.Tensor, labels: torch.Tensor
) -> dict[str, float]:
    """Reject threshold, posterior temperature and amplitude range from labelled responses.

    ``reject_distance``: 1.5 x the 99.9th percentile of the distance from a response's projected
    features to the nearest exemplar. ``temperature``: the mean squared distance per projected
    dimension to the nearest exemplar of the response's own class (the within-class variance
    that makes ``softmax(scores / temperature)`` a Gaussian posterior; see torchreal.realize).
    ``rms_range``: the smallest and largest rms of the responses, so that a record whose scale
    is far outside it (another unit, another sensor) is refused rather than classified.

    Args:
        classifier: the fitted classifier.
        responses: (N, T) labelled responses (clean and noisy copies).
        labels: (N,) their classes.

    Returns:
        ``{"reject_distance": r, "temperature": t, "rms_min": a, "rms_max": b}``.
    """
    with torch.no_grad():
        embedded = classifier.embed(responses).double()
        exemplars = classifier.similarity.exemplars.double()
        squared = torch.cdist(embedded, exemplars) ** 2
        own = classifier.similarity.exemplar_labels[None, :] == labels[:, None]
        nearest_own = squared.masked_fill(~own, torch.inf).min(dim=-1).values
        rms = responses.double().pow(2).mean(dim=-1).sqrt()
        return {
            "reject_distance": 1.5
            * float(torch.quantile(squared.min(dim=-1).values.sqrt(), 0.999)),
            "temperature": float(nearest_own.mean()) / embedded.shape[-1],
            "rms_min": float(rms.min()),
            "rms_max": float(rms.max()),
        }
