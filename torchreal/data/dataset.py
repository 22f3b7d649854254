"""A torch Dataset of simulated responses with their pattern classes, noise added per item."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch.utils.data import Dataset

from torchreal.data.cache import ResponseCache
from torchreal.data.noise import NoiseTransform, seeded_generator
from torchreal.data.sources import PatternSet
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition
from torchreal.sim.structure import Structure

__all__ = ["SimulatedResponses"]


class SimulatedResponses(Dataset[tuple[torch.Tensor, torch.Tensor]]):
    """Responses of a structure to patterns, as (response float32 (T,), label int64) items.

    Over a :class:`~torchreal.patterns.Dichotomy`, item i is the dichotomy's sample i: its clean
    response (already simulated) plus noise, with its class. Over other patterns (an (N, K)
    array, :func:`RandomPatterns`, :func:`SmoothCurves`), the responses are simulated once, in
    batches, when the dataset is built (cached on disk if ``cache`` is given), and the labels
    are the ``partition``'s classes of the label patterns (-1 outside the space, or without a
    partition).

    Noise is drawn per item from a generator seeded by ``(seed, epoch, index)``: the same item
    gets the same noise within an epoch, whatever the DataLoader's workers, and fresh noise after
    :meth:`set_epoch`, unless ``frozen``.

    Args:
        structure: the simulated structure.
        source: a Dichotomy, a PatternSet, or (N, K) patterns at the structure's knots.
        noise: a noise transform (``GaussianNoise``, ``ProportionalNoise``, ...) or None.
        seed: seed of the noise draws.
        cache: a directory for the response cache, or None.
        partition: the classes (a Partition or a Dichotomy) that label the patterns of another
            source.
        frozen: keep the same noise in every epoch.
        progress: show a progress bar while simulating.
        executor: where to simulate (a ``distributed.Client``, its ``get_executor()``, any
            ``concurrent.futures`` executor), as in :meth:`~torchreal.sim.Structure.simulate`;
            default this process.
    """

    def __init__(
        self,
        structure: Structure,
        source: Dichotomy | PatternSet | ArrayLike,
        *,
        noise: NoiseTransform | None = None,
        seed: int = 0,
        cache: str | os.PathLike[str] | None = None,
        partition: Partition | Dichotomy | None = None,
        frozen: bool = False,
        progress: bool = False,
        executor: object | None = None,
    ) -> None:
        self.structure, self.noise, self.seed, self.frozen = structure, noise, int(seed), frozen
        self.epoch = 0
        if isinstance(source, Partition):
            raise TypeError(
                "source: a Partition holds the classes only; pass the Dichotomy (with its "
                "simulated samples), or patterns with partition= to label them"
            )
        if isinstance(source, Dichotomy):
            self.patterns = source.samples
            labels = source.labels
            clean = source.responses
            fingerprint = source.info.get("structure")
            if fingerprint is not None and fingerprint != structure.fingerprint:
                raise ValueError(
                    "source: the dichotomy was simulated with another structure (fingerprints "
                    "differ); rebuild it or pass that structure"
                )
            if clean.shape[1] != structure.num_samples:
                raise ValueError(
                    f"source: the dichotomy's responses have {clean.shape[1]} samples, the "
                    f"structure records {structure.num_samples}"
                )
        else:
            if isinstance(source, PatternSet):
                patterns_set = source
            else:
                array = _as_patterns(source)
                patterns_set = PatternSet(array, array)
            self.patterns = np.atleast_2d(patterns_set.patterns)
            structure.validate(self.patterns)
            clean = _simulated(structure, self.patterns, cache, executor, progress)
            if partition is None:
                labels = np.full(self.patterns.shape[0], -1, dtype=np.int64)
            else:
                labels = partition.classify(patterns_set.label_patterns)
        self._clean = torch.from_numpy(np.ascontiguousarray(clean, dtype=np.float32))
        self.labels = torch.from_numpy(np.asarray(labels, dtype=np.int64))

    def __len__(self) -> int:
        return int(self._clean.shape[0])

    def extended(
        self,
        structures: Sequence[Structure],
        *,
        cache: str | os.PathLike[str] | None = None,
        executor: object | None = None,
        progress: bool = False,
    ) -> SimulatedResponses:
        """These items and the same patterns simulated by each of ``structures``, same labels.

        A training set of a structure a little off its model (``Structure.perturbed``):
        item ``i + n N`` is pattern ``i`` simulated by ``structures[n - 1]``, with item ``i``'s
        label; the noise and its seeding are this dataset's.

        Args:
            structures: structures of the same knots and record length.
            cache: a directory for the response cache (each structure's by its fingerprint).
            executor: where to simulate, as in :meth:`~torchreal.sim.Structure.simulate`.
            progress: show a progress bar while simulating.
        """
        parts = [self._clean]
        for structure in structures:
            clean = _simulated(structure, self.patterns, cache, executor, progress)
            parts.append(torch.from_numpy(np.ascontiguousarray(clean, dtype=np.float32)))
        twin: SimulatedResponses = object.__new__(type(self))
        twin.__dict__.update(self.__dict__)
        count = len(parts)
        twin.patterns = np.concatenate([self.patterns] * count)
        twin._clean = torch.cat(parts)
        twin.labels = self.labels.repeat(count)
        return twin

    @property
    def clean(self) -> torch.Tensor:
        """(N, T) float32 clean responses."""
        return self._clean

    def set_epoch(self, epoch: int) -> None:
        """Draw fresh noise from now on (ignored when ``frozen``)."""
        self.epoch = int(epoch)

    def generator(self, index: int) -> torch.Generator:
        """The noise generator of item ``index`` in the current epoch."""
        epoch = 0 if self.frozen else self.epoch
        return seeded_generator(np.random.SeedSequence([self.seed, epoch, int(index)]))

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} responses")
        index = index % len(self)
        response = self._clean[index]
        if self.noise is not None:
            response = self.noise(response, self.generator(index))
        return response, self.labels[index]

    def __repr__(self) -> str:
        return f"SimulatedResponses({len(self)} responses, noise={self.noise!r})"


def _simulated(
    structure: Structure,
    patterns: NDArray[np.float64],
    cache: str | os.PathLike[str] | None,
    executor: object | None,
    progress: bool,
) -> NDArray[np.float64]:
    """(N, T) the responses of ``patterns``, through the response cache where one is given."""
    if cache is not None:
        return ResponseCache(cache).simulate(
            structure, patterns, executor=executor, progress=progress
        )
    return np.atleast_2d(structure.simulate(patterns, executor=executor, progress=progress))


def _as_patterns(source: ArrayLike) -> NDArray[np.float64]:
    return np.atleast_2d(np.asarray(source, dtype=np.float64))
