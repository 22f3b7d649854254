"""The experiment protocol: the pattern classes, the training set and the test sets, seeded.

One protocol for every way of training (the Lightning data module and :func:`~torchreal.training
.fit.fit` alike), so a model trained either way is evaluated on the same records:

================ ==================================================================== ==========
set              patterns                                                             seed
================ ==================================================================== ==========
``train``        the dichotomy's own samples, p per class (and at ``augment.stiffness``) ``seed``
``val``          ``num_test`` uniform draws from the space                            ``seed+1``
``uniform``      ``num_test`` uniform draws (the paper's random test patterns)        ``seed+2``
``centre``       ``num_test`` draws near the class centres                            ``seed+3``
``smooth``       ``num_test`` smooth curves, not piecewise linear, on a finer grid    ``seed+4``
================ ==================================================================== ==========

The smooth curves are simulated on :func:`fine_grid` of ``fine_knots`` knots and labelled by
their values at the model's knots.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.data import (
    CentrePatterns,
    GaussianNoise,
    RandomNoise,
    RandomPatterns,
    SimulatedResponses,
    SmoothCurves,
)
from torchreal.data.augment import stiffness_scales
from torchreal.features import log_power_features
from torchreal.patterns import Dichotomy, dichotomy
from torchreal.sim import Structure, StructureDescription, default_window

__all__ = [
    "DATASETS",
    "design_classes",
    "experiment_datasets",
    "fine_grid",
    "require_springs",
    "stiffness_augmented",
]

DATASETS = ("train", "val", "uniform", "centre", "smooth")
"""The protocol's datasets, in the order of their seeds."""


def fine_grid(knots: ArrayLike, count: int) -> NDArray[np.float64]:
    """The smooth test curves' grid: ``count`` knots evenly spaced on (0, last knot].

    It holds the model's knots exactly: an even grid value within a relative 1e-9 of a knot is
    that knot (``linspace`` can land an ulp beside it), and a knot the even grid misses is
    added.

    Args:
        knots: (K,) the model's knots, increasing.
        count: knots of the even grid.

    Returns:
        (K',) the grid, strictly increasing, K' >= count, holding every knot.
    """
    knots = np.asarray(knots, dtype=np.float64)
    grid = np.linspace(0.0, knots[-1], count + 1)[1:]
    nearest = np.abs(grid[:, None] - knots[None, :]).argmin(axis=1)
    snap = np.isclose(grid, knots[nearest], rtol=1e-9, atol=0.0)
    grid[snap] = knots[nearest[snap]]
    return np.unique(np.concatenate([grid, knots]))


def _partition_path(
    structure: Structure,
    cache_dir: str | Path,
    *,
    samples_per_region: int,
    relative_threshold: float,
    max_regions: int | None,
    seed: int,
    features: Mapping[str, Any],
) -> Path:
    space = structure.parameter_space
    settings = [
        structure.fingerprint,
        # The bounds are the space the classes cut, and the fingerprint does not hold them.
        space.lower.tolist(),
        space.upper.tolist(),
        list(space.sizes),
        samples_per_region,
        relative_threshold,
        max_regions,
        seed,
        sorted(features.items()),
    ]
    key = hashlib.sha256(json.dumps(settings).encode()).hexdigest()[:16]
    return Path(cache_dir) / f"partition-{key}.json"


def design_classes(
    structure: Structure,
    *,
    features: Mapping[str, Any],
    samples_per_region: int = 32,
    relative_threshold: float = 0.05,
    max_regions: int | None = None,
    seed: int = 0,
    cache_dir: str | Path = "outputs/cache",
    executor: Any | None = None,
    progress: bool = True,
) -> Dichotomy:
    """The pattern classes by the top-down dichotomy, or the same classes from ``cache_dir``.

    Args:
        structure: the structure simulated.
        features: options of :func:`~torchreal.features.log_power_features` (``window`` in s,
            ...), the dichotomy's measure of a region's spread; without ``window``, the
            structure's :func:`~torchreal.sim.default_window`.
        samples_per_region: p.
        relative_threshold: the split threshold relative to the whole space's spread.
        max_regions: the most classes.
        seed: seed of the samples.
        cache_dir: where the design is kept, keyed by the structure's fingerprint and these
            settings; a damaged file is designed anew, not trusted.
        executor: where the samples are simulated (a Dask client, ...); default this process.
        progress: show a progress bar.
    """
    if features.get("window") is None:  # the structure's own window, not another's
        features = {**features, "window": default_window(structure)}
    path = _partition_path(
        structure,
        cache_dir,
        samples_per_region=samples_per_region,
        relative_threshold=relative_threshold,
        max_regions=max_regions,
        seed=seed,
        features=features,
    )
    if path.exists():
        try:
            cached = Dichotomy.load(path)
            if cached.info.get("structure") == structure.fingerprint:
                return cached
        except (OSError, ValueError) as error:  # a damaged cache is rebuilt, not trusted
            print(f"rebuilding the pattern classes: {error}")
    designed = dichotomy(
        structure.parameter_space,
        functools.partial(structure.simulate, executor=executor),
        features=functools.partial(log_power_features, dt=structure.dt, **features),
        samples_per_region=samples_per_region,
        relative_threshold=relative_threshold,
        max_regions=max_regions,
        seed=seed,
        progress=progress,
    )
    designed.save(path)
    return designed


def require_springs(structure: Structure) -> None:
    """Refuse a stiffness augmentation of a structure with no spring to scale.

    Raises:
        ValueError: no joint of ``structure`` has a spring (MuJoCo joint stiffness).
    """
    if not structure.springs:
        raise ValueError(
            "model.augment.stiffness scales the structure's springs, and no joint of it has "
            "one (MuJoCo joint stiffness): augment with a frequency scale instead"
        )


def stiffness_augmented(
    train: SimulatedResponses,
    scales: Sequence[float],
    *,
    joints: Sequence[str] | None = None,
    cache: str | Path | None = None,
    executor: Any | None = None,
    progress: bool = False,
) -> SimulatedResponses:
    """The training set with its patterns simulated again with the springs at ``scales``.

    A first stage that meets structures a few per cent off its model sees them in training:
    :meth:`SimulatedResponses.extended <torchreal.data.SimulatedResponses.extended>` with
    ``train.structure.perturbed(stiffness=s, joints=joints)`` for each scale s (``joints``:
    the config's model-error group; default every joint with a spring). No scales: ``train``.

    Raises:
        ValueError: scales for a structure without a spring.
    """
    if not scales:
        return train
    structure = train.structure
    require_springs(structure)
    twins = [structure.perturbed(stiffness=s, joints=joints) for s in scales]
    try:
        return train.extended(twins, cache=cache, executor=executor, progress=progress)
    finally:
        for twin in twins:
            twin.close()


def experiment_datasets(
    description: StructureDescription,
    structure: Structure,
    designed: Dichotomy,
    *,
    num_test: int = 64,
    fine_knots: int = 24,
    seed: int = 0,
    train_snr: Sequence[float] | None = None,
    cache_dir: str | Path = "outputs/cache",
    executor: Any | None = None,
    progress: bool = True,
    nthread: int | None = None,
    augment: Mapping[str, Any] | None = None,
) -> dict[str, SimulatedResponses]:
    """The protocol's datasets (see the module docstring), simulated or read from the cache.

    Args:
        description: the structure's description (it rebuilds the structure on the fine grid).
        structure: the structure, built from ``description``.
        designed: the pattern classes and their samples (:func:`design_classes`).
        num_test: cases in each test set (and in validation).
        fine_knots: knots of the smooth curves' even grid (:func:`fine_grid`), per curve.
        seed: the protocol's seed.
        train_snr: optional SNRs of white noise added to training items (augmentation).
        cache_dir: the responses' cache (``cache_dir/responses``).
        executor: where the test sets are simulated; default this process.
        progress: show progress bars.
        nthread: MuJoCo threads of the fine-grid structure.
        augment: the model's ``augment`` ranges; with a ``stiffness`` range the training set
            also holds its patterns simulated at those spring scales
            (:func:`stiffness_augmented`).

    Returns:
        ``{"train", "val", "uniform", "centre", "smooth"}`` datasets.
    """
    partition = designed.partition
    space = structure.parameter_space
    noise = None
    if train_snr:
        noise = RandomNoise(*(GaussianNoise(snr=s) for s in train_snr))
    grids = [fine_grid(structure.knots[part], fine_knots) for part in space.segments]
    fine = description.build(knots=grids[0] if len(grids) == 1 else grids, nthread=nthread)
    common: dict[str, Any] = {
        "partition": partition,
        "cache": Path(cache_dir) / "responses",
        "progress": progress,
        "executor": executor,
    }
    train = stiffness_augmented(
        SimulatedResponses(structure, designed, noise=noise, seed=seed),
        stiffness_scales(augment),
        joints=None if description.model_error is None else description.model_error[0],
        cache=common["cache"],
        executor=executor,
        progress=progress,
    )
    return {
        "train": train,
        "val": SimulatedResponses(structure, RandomPatterns(space, num_test, seed + 1), **common),
        "uniform": SimulatedResponses(
            structure, RandomPatterns(space, num_test, seed + 2), **common
        ),
        "centre": SimulatedResponses(
            structure, CentrePatterns(partition, num_test, seed + 3), **common
        ),
        "smooth": SimulatedResponses(
            fine, SmoothCurves(fine.parameter_space, space, num_test, seed + 4), **common
        ),
    }
