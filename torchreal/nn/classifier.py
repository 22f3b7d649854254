"""The whole realization classifier: features -> Fisher projection -> Hamming layer -> maxnet.

With a :class:`~torchreal.nn.PatternRegression` between the projection and the Hamming layer,
the exemplars sit in the space of the knot values it reads (issue 16).
"""

import torch
from torch import Tensor, nn

from torchreal._checks import _check_dtype
from torchreal.features.log_power_decay import LogPowerDecay
from torchreal.features.waveform import NoWaveform, WaveformComponents
from torchreal.nn.fisher import FisherProjection
from torchreal.nn.hamming import HammingSimilarity
from torchreal.nn.maxnet import MaxNet
from torchreal.nn.regression import FeatureCentring, PatternRegression

__all__ = ["RealizationClassifier"]


class RealizationClassifier(nn.Module):
    """Classify vibration responses into the pattern classes of damping-torque curves (Fig. 3).

    The stages are the paper's: log-power decay features (eqs. 15-16), the frozen Fisher
    projection (eq. 5), the Hamming similarity to every exemplar (eq. 8) and the maxnet
    winner-take-all (eqs. 9-11); the class is the winning exemplar's label. The forward pass
    answers with class indices; :meth:`scores` gives differentiable per-class scores for use
    inside a larger model. Both TorchScript (``torch.jit.script``, with :meth:`scores` exported)
    and ``torch.export`` compile it.

    The maxnet returns exactly ``argmax`` of the exemplar similarities (lowest exemplar index on
    ties), so ``forward(x)`` equals ``scores(x).argmax(-1)`` except when two classes tie exactly
    (then the class of the lower-indexed exemplar wins, not the lower class index).

    Args:
        features: the feature extractor, ``(..., T)`` -> ``(..., d)``.
        projection: a fitted Fisher projection, ``(..., d)`` -> ``(..., m)``.
        similarity: the Hamming layer over ``m``-dimensional exemplars.
        maxnet: the winner-take-all layer. With ``strict=False`` rows whose maxnet does not
            converge are labelled ``-1``.
        regression: optional, the knot values read off the projection, ``(..., m)`` ->
            ``(..., K)``; the exemplars are then K-dimensional, in the space's unit
            coordinates. ``None`` (the paper's form): the exemplars are in the Fisher space.
        centring: with ``regression``, the features' training mean taken off ahead of the
            projection (float32 rounding; :class:`~torchreal.nn.FeatureCentring`); default none.
        waveform: optional, the record's leading waveform components appended to its
            log-power features ahead of the projection
            (:class:`~torchreal.features.WaveformComponents`); ``None``: the paper's features.

    The input contract: responses in the dtype of the weights, of ``features.num_samples``
    samples every ``features.dt`` seconds (the record the model was fitted on;
    :func:`~torchreal.nn.fit_classifier` sets it), finite. Anything else raises a ``TypeError``
    or ``ValueError`` naming what is wrong, in eager mode and TorchScript alike; an exported
    program refuses it with its shape guard, its dtype assertion and the finiteness check.

    Shape:
        - Input: ``(..., T)`` responses, e.g. ``(B, 5000)``.
        - Output: ``(...)`` int64 class indices.

    Raises:
        ValueError: if the stages' dimensions do not chain.
    """

    def __init__(
        self,
        features: LogPowerDecay,
        projection: FisherProjection,
        similarity: HammingSimilarity,
        maxnet: MaxNet,
        regression: PatternRegression | None = None,
        centring: FeatureCentring | None = None,
        waveform: WaveformComponents | None = None,
    ) -> None:
        super().__init__()
        width, source = features.num_points, "features.num_points"
        if waveform is not None:
            if features.num_samples is not None and waveform.mean.shape[0] != features.num_samples:
                raise ValueError(
                    f"waveform components must be of records of features.num_samples = "
                    f"{features.num_samples} samples, received {waveform.mean.shape[0]}"
                )
            width += waveform.num_components
            source = "features.num_points + waveform.num_components"
        if projection.in_features != width:
            raise ValueError(
                f"projection.in_features must equal {source} = {width}, "
                f"received {projection.in_features} (is the projection fitted?)"
            )
        embedded, stage = projection.num_components, "projection.num_components"
        if regression is not None:
            if regression.in_features != projection.num_components:
                raise ValueError(
                    f"regression.in_features must equal projection.num_components = "
                    f"{projection.num_components}, received {regression.in_features}"
                )
            embedded, stage = regression.out_features, "regression.out_features"
        if similarity.exemplars.shape[1] != embedded:
            raise ValueError(
                f"similarity exemplars must have {stage} = {embedded} columns, received shape "
                f"{list(similarity.exemplars.shape)}"
            )
        self.features = features
        self.projection = projection
        if centring is not None and (regression is None or centring.mean.shape[0] != width):
            raise ValueError(
                f"centring goes with a regression, and its mean must have {source} = {width} values"
            )
        # nn.Identity without one: the same code path scripts and exports either way.
        self.centring: nn.Module = nn.Identity() if centring is None else centring
        self.regression: nn.Module = nn.Identity() if regression is None else regression
        self.waveform: nn.Module = NoWaveform() if waveform is None else waveform
        self.similarity = similarity
        self.maxnet = maxnet
        self.num_classes = similarity.num_classes

    @torch.jit.export
    def embed(self, responses: Tensor) -> Tensor:
        """The Hamming layer's input ``(..., m)`` of ``responses`` ``(..., T)``.

        The projected features Y, or with a regression the knot values it reads from them.

        Raises:
            TypeError: ``responses`` is not in the dtype of the model's weights.
            ValueError: a record length other than ``features.num_samples`` (when set), or
                non-finite values.
        """
        _check_dtype(responses, self.projection.weight.dtype, "responses")
        extracted = self.waveform(responses, self.features(responses))
        return self.regression(self.projection(self.centring(extracted)))

    @torch.jit.export
    def exemplar_similarities(self, responses: Tensor) -> Tensor:
        """Similarity u ``(..., n)`` of ``responses`` ``(..., T)`` to every exemplar (eq. 8)."""
        return self.similarity(self.embed(responses))

    @torch.jit.export
    def scores(self, responses: Tensor) -> Tensor:
        """Best-exemplar score of each class, ``(..., T)`` -> ``(..., num_classes)``.

        Differentiable with respect to ``responses`` and the exemplars (the gradient reaches the
        best exemplar of each class); larger is more similar, in squared feature units.
        """
        return self.similarity.class_scores(self.embed(responses))

    def forward(self, responses: Tensor) -> Tensor:
        """Class index ``(...)`` int64 of each response ``(..., T)``."""
        winners = self.maxnet(self.exemplar_similarities(responses))
        labels = self.similarity.exemplar_labels[winners.clamp_min(0)]
        return torch.where(winners >= 0, labels, torch.full_like(labels, -1))

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return f"num_classes={self.num_classes}"
