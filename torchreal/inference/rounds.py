"""The paper's iterative refinement: design classes inside the winning class, classify again.

"This procedure can be conducted iteratively to refine the model class": each round runs the
top-down dichotomy over the box of the class the record was put in (``margin`` widens it first;
0 is the paper's procedure), fits a small noise-aware classifier on those simulations, and
classifies the record among the new classes. Each round narrows the band of curves, at the cost
of a dichotomy's simulations. The class among the model's own classes is that of the final
box's centre; with ``margin=0`` it is the first stage's class (the rounds stay inside it).
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from torchreal.features import LogPowerDecay, log_power_features
from torchreal.inference.measured import Detrend, MeasuredRecord, Release
from torchreal.inference.realization import Realization, as_record, realize
from torchreal.model import TrainedModel, as_model
from torchreal.nn import fit_classifier
from torchreal.patterns import PiecewiseLinearSpace, Region, dichotomy
from torchreal.sim import Structure
from torchreal.training import noisy_copies, training_noise

__all__ = ["RoundsRefinement", "refine_rounds"]


@dataclass(frozen=True)
class RoundsRefinement:
    """The band of curves after each round of the paper's iterative refinement.

    Attributes:
        knots: (K,) the knot abscissae.
        lower: (K,) the final box's lower corner at the knots.
        upper: (K,) its upper corner.
        class_index: the model's class of the final box's centre.
        simulations: the simulations all rounds used.
        seconds: their wall time.
        initial: the classifier's answer the rounds started from.
        history: one entry per round (the first stage included, as round 0): ``round``,
            ``simulations`` (cumulative), ``lower``, ``upper``, ``width`` (mean of
            ``(upper - lower) / (space upper - space lower)`` over the knots).
        sizes: the knots of each curve of an unknown of several, in order; None for one.
    """

    knots: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    class_index: int
    simulations: int
    seconds: float
    initial: Realization
    history: list[dict[str, Any]] = field(default_factory=list)
    sizes: tuple[int, ...] | None = None

    @property
    def estimate(self) -> NDArray[np.float64]:
        """(K,) the final box's centre, the curve the rounds point at."""
        return 0.5 * (self.lower + self.upper)


def _widened(region: Region, space: PiecewiseLinearSpace, margin: float) -> Region:
    grow = margin * (region.upper - region.lower)
    return Region(
        np.maximum(region.lower - grow, space.lower), np.minimum(region.upper + grow, space.upper)
    )


def refine_rounds(
    response: ArrayLike | torch.Tensor | str | os.PathLike[str],
    model_dir_or_model: str | os.PathLike[str] | TrainedModel,
    *,
    rounds: int = 3,
    samples_per_region: int = 8,
    max_regions: int = 8,
    margin: float = 0.0,
    structure: Structure | None = None,
    copies: int = 4,
    seed: int = 0,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    source_dt: float | None = None,
) -> RoundsRefinement:
    """Refine a record's class by the paper's iterative dichotomy, ``rounds`` times.

    Args:
        response: a ``.csv``/``.npy`` record or the response, as for
            :func:`~torchreal.inference.realization.realize`.
        model_dir_or_model: a model directory or a loaded one.
        rounds: rounds after the first stage.
        samples_per_region: p of each round's dichotomy.
        max_regions: classes of each round's dichotomy (its cost is about p x this).
        margin: widen the winning box by this fraction of its width on each side before a
            round (clipped to the space); 0 is the paper's procedure.
        structure: the model's structure, if already built.
        copies: noisy copies per simulation for each round's noise-aware fit.
        seed: seed of the dichotomies and of the copies.
        start: the release, s in the record's time base (records as measured:
            :mod:`torchreal.inference.measured`, as :func:`~torchreal.inference.realize`).
        stop: ignore the record after this time, s.
        release: ``"auto"`` (find the release of a longer record) or ``"first"``.
        detrend: ``"none"``, ``"offset"`` or ``"linear"``.
        source_dt: the sampling interval of an array record, default the model's.

    Returns:
        RoundsRefinement: the final band, the model's class and the history of the rounds.
    """
    if int(rounds) != rounds or rounds < 0:
        raise ValueError(f"rounds must be a non-negative integer, received {rounds!r}")
    if not 0 <= margin <= 1:
        raise ValueError(f"margin must lie in [0, 1], received {margin!r}")
    began = time.perf_counter()
    model = as_model(model_dir_or_model)
    prepared = as_record(
        response,
        model,
        start=start,
        stop=stop,
        release=release,
        detrend=detrend,
        source_dt=source_dt,
    )
    initial = realize(prepared, model)  # checks the record; the first stage
    values = prepared.values if isinstance(prepared, MeasuredRecord) else prepared
    record = torch.as_tensor(np.asarray(values, dtype=np.float64), dtype=torch.float32)
    structure = model.build_structure() if structure is None else structure
    space = model.partition.space
    options = model.feature_options
    feature_map = functools.partial(log_power_features, dt=model.dt, **options)
    features = LogPowerDecay(dt=model.dt, num_samples=model.num_samples, **options)
    region = model.partition.regions[initial.class_index]
    width = space.upper - space.lower
    simulations = 0

    def entry(number: int) -> dict[str, Any]:
        return {
            "round": number,
            "simulations": simulations,
            "lower": region.lower.tolist(),
            "upper": region.upper.tolist(),
            "width": float(np.mean((region.upper - region.lower) / width)),
        }

    history = [entry(0)]
    for number in range(1, int(rounds) + 1):
        box = _widened(region, space, margin)
        designed = dichotomy(
            PiecewiseLinearSpace(space.knots, box.lower, box.upper, sizes=space.sizes),
            structure.simulate,
            features=feature_map,
            samples_per_region=samples_per_region,
            max_regions=max_regions,
            seed=seed + number,
        )
        simulations += designed.samples.shape[0]
        clean = torch.from_numpy(designed.responses).float()
        labels = torch.from_numpy(designed.labels)
        noise = training_noise(float(clean.pow(2).mean().sqrt()))
        generator = torch.Generator().manual_seed(seed + number)
        x, y = noisy_copies(clean, labels, noise, copies, generator)
        classifier = fit_classifier(
            x,
            y,
            exemplars_per_class=1,
            shrinkage=0.1,
            num_classes=designed.num_classes,
            features=features,
            noise=0.0,
        )
        with torch.no_grad():
            winner = int(classifier(record[None])[0])
        region = designed.regions[winner]
        history.append(entry(number))
    centre = 0.5 * (region.lower + region.upper)
    return RoundsRefinement(
        knots=np.array(space.knots),
        lower=region.lower.copy(),
        upper=region.upper.copy(),
        class_index=int(model.partition.classify(centre)[0]),
        simulations=simulations,
        seconds=time.perf_counter() - began,
        initial=initial,
        history=history,
        sizes=None if space.num_curves == 1 else space.sizes,
    )
