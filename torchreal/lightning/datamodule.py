"""LightningDataModule: the station, its pattern classes, and the train / validation / test sets."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
from torch.utils.data import DataLoader

from torchreal.data import (
    CentrePatterns,
    GaussianNoise,
    RandomNoise,
    RandomPatterns,
    SimulatedResponses,
    SmoothCurves,
)
from torchreal.patterns import Partition, dichotomy
from torchreal.sim import SpaceStation

__all__ = ["ResponseDataModule"]


@dataclass(frozen=True)
class _Settings:
    """The constructor's arguments, typed (Lightning's ``hparams`` is an untyped mapping)."""

    knots: tuple[float, ...] | None
    duration: float
    slew_duration: float
    damping_bounds: tuple[float, float]
    samples_per_region: int
    relative_threshold: float
    max_regions: int | None
    num_test: int
    fine_knots: int
    train_snr: tuple[float, ...] | None
    batch_size: int
    cache_dir: str
    seed: int
    nthread: int | None
    progress: bool


class ResponseDataModule(L.LightningDataModule):
    """Builds (or loads from ``cache_dir``) the partition and the datasets of the experiment.

    The training set is the dichotomy's own samples (p per class); validation is
    ``num_test`` uniform draws; the test sets are ``num_test`` uniform draws (the paper's random
    test patterns), ``num_test`` draws near the class centres, and ``num_test`` smooth curves
    not of the piecewise-linear form, simulated on a grid of ``fine_knots`` knots.

    Args:
        knots: the station's knot rates (rad/s); default the station's 4 knots.
        duration: recording length, s.
        slew_duration: the servo slew's duration, s.
        damping_bounds: viscous coefficients (N m s/rad) bounding the damping torque.
        samples_per_region: p of the dichotomy.
        relative_threshold: the dichotomy's threshold relative to the whole space's variation.
        max_regions: bound on the number of classes.
        num_test: cases in each test set (and in validation).
        fine_knots: knots of the fine grid the smooth curves are simulated on.
        train_snr: optional SNRs of white noise added to training items (augmentation; the
            module's noise-aware variant adds its own noise either way).
        batch_size: batch size of every loader.
        cache_dir: where the partition and the simulated test sets are kept between runs.
        seed: seed of the dichotomy and of the test draws.
        nthread: MuJoCo threads; default all available.
        progress: show simulation progress bars.
    """

    def __init__(
        self,
        knots: list[float] | None = None,
        duration: float = 50.0,
        slew_duration: float = 12.0,
        damping_bounds: tuple[float, float] = (2.0e3, 2.0e4),
        samples_per_region: int = 32,
        relative_threshold: float = 0.05,
        max_regions: int | None = None,
        num_test: int = 64,
        fine_knots: int = 24,
        train_snr: list[float] | None = None,
        batch_size: int = 64,
        cache_dir: str = "outputs/cache",
        seed: int = 0,
        nthread: int | None = None,
        progress: bool = True,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.settings = _Settings(
            None if knots is None else tuple(knots),
            duration,
            slew_duration,
            (float(damping_bounds[0]), float(damping_bounds[1])),
            samples_per_region,
            relative_threshold,
            max_regions,
            num_test,
            fine_knots,
            None if train_snr is None else tuple(train_snr),
            batch_size,
            cache_dir,
            seed,
            nthread,
            progress,
        )
        self.station: SpaceStation | None = None
        self.partition: Partition | None = None
        self.datasets: dict[str, SimulatedResponses] = {}

    def _station(self, knots: Any = None) -> SpaceStation:
        h = self.settings
        return SpaceStation(
            knots=h.knots if knots is None else knots,
            duration=h.duration,
            slew_duration=h.slew_duration,
            damping_bounds=h.damping_bounds,
            nthread=h.nthread,
        )

    def _partition_path(self, station: SpaceStation) -> Path:
        h = self.settings
        settings = [
            station.fingerprint,
            h.samples_per_region,
            h.relative_threshold,
            h.max_regions,
            h.seed,
        ]
        key = hashlib.sha256(json.dumps(settings).encode()).hexdigest()[:16]
        return Path(h.cache_dir) / f"partition-{key}.json"

    def _load_or_design(self, station: SpaceStation) -> Partition:
        h = self.settings
        path = self._partition_path(station)
        if path.exists():
            try:
                partition = Partition.load(path)
                if partition.info.get("structure") == station.fingerprint:
                    return partition
            except ValueError as error:  # a damaged cache is rebuilt, not trusted
                print(f"rebuilding the partition: {error}")
        partition = dichotomy(
            station.parameter_space,
            station.simulate,
            samples_per_region=h.samples_per_region,
            relative_threshold=h.relative_threshold,
            max_regions=h.max_regions,
            seed=h.seed,
            progress=h.progress,
        )
        partition.save(path)
        return partition

    def setup(self, stage: str | None = None) -> None:
        """Design (or load) the partition and build every dataset, once."""
        if self.datasets:
            return
        h = self.settings
        self.station = station = self._station()
        self.partition = partition = self._load_or_design(station)
        cache = Path(h.cache_dir) / "responses"
        space = station.parameter_space
        augment = None
        if h.train_snr:
            augment = RandomNoise(*(GaussianNoise(snr=s) for s in h.train_snr))
        fine = self._station(np.linspace(0.0, station.knots[-1], h.fine_knots + 1)[1:])
        common: dict[str, Any] = {"partition": partition, "cache": cache, "progress": h.progress}
        self.datasets = {
            "train": SimulatedResponses(station, partition, noise=augment, seed=h.seed),
            "val": SimulatedResponses(
                station, RandomPatterns(space, h.num_test, h.seed + 1), **common
            ),
            "uniform": SimulatedResponses(
                station, RandomPatterns(space, h.num_test, h.seed + 2), **common
            ),
            "centre": SimulatedResponses(
                station, CentrePatterns(partition, h.num_test, h.seed + 3), **common
            ),
            "smooth": SimulatedResponses(
                fine, SmoothCurves(fine.parameter_space, space, h.num_test, h.seed + 4), **common
            ),
        }

    def _loader(self, name: str, shuffle: bool = False) -> DataLoader:
        return DataLoader(self.datasets[name], batch_size=self.settings.batch_size, shuffle=shuffle)

    def train_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("val")

    def test_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("uniform")
