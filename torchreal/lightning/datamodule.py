"""LightningDataModule: a structure, its pattern classes, and the train / validation / test sets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import lightning as L
from torch.utils.data import DataLoader

from torchreal._config import integer, number, numbers
from torchreal.data import SimulatedResponses
from torchreal.data.augment import stiffness_scales
from torchreal.features import LogPowerDecay
from torchreal.patterns import Dichotomy, Partition
from torchreal.sim import (
    Structure,
    StructureDescription,
    close_client,
    connect_scheduler,
    default_window,
)
from torchreal.sim.structure import MAX_THREADS
from torchreal.training.protocol import design_classes, experiment_datasets, require_springs

__all__ = ["ResponseDataModule"]

_FEATURE_KEYS = ("window", "left", "right", "num_points", "floor")
_MAX_DESIGN_BYTES = 4 * 2**30
_UNBOUNDED_REGIONS = 64


@dataclass(frozen=True)
class _Settings:
    """The constructor's arguments, typed (Lightning's ``hparams`` is an untyped mapping)."""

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
    scheduler: str | None


def _station_config(shortcuts: dict[str, Any], structure: dict[str, Any] | None) -> Any:
    """``data.structure`` with the station shortcuts (``data.duration``, ...) put under it.

    The shortcuts go into a station's options (the packaged ``paper`` configuration, read
    first, names the station); a shortcut that the station's options also give, or any
    shortcut beside an MJCF structure, is an error.
    """
    given = {key: value for key, value in shortcuts.items() if value is not None}
    if not given:
        return structure
    if structure is None:
        return {"station": given}
    station = structure.get("station", None) if isinstance(structure, dict) else None
    both = sorted(set(given) & set(station or {}))
    if not isinstance(structure, dict) or set(structure) != {"station"} or both:
        raise ValueError(
            f"give data.structure or the station shortcuts {sorted(given)}, not both "
            f"(put them under data.structure.station)"
        )
    return {"station": {**(station or {}), **given}}


class ResponseDataModule(L.LightningDataModule):
    """Builds (or loads from ``cache_dir``) the pattern classes and the datasets of the experiment.

    The structure is configuration (:class:`~torchreal.sim.StructureDescription`): the built-in
    station, ``{"station": {"knots": ..., "damping_bounds": ..., "duration": ...}}`` (the
    default), or any MJCF model, ``{"mjcf": "model.xml", "joints": ["root"], "sensors":
    ["tip_angacc"], "knots": [...], "lower": 0.2, "upper": 3.0, "keyframe": "released",
    "duration": 20.0, "dt": 0.01, "unknown": "damping"}``, ``mjcf`` relative to ``config_dir``
    (the training job sets it to the config file's directory). A published MJCF without
    sensors or keyframes is used as it ships: ``sensors`` may name joint quantities,
    ``["qvel:JOINT"]`` (also ``qpos:`` and ``qacc:``), and ``initial: {qpos: {JOINT: value},
    qvel: {JOINT: value}}`` sets the release by joint name instead of ``keyframe``. Every key,
    type and value is checked here, before anything is simulated, and so is the release (a
    structure that does not move is refused) and the MJCF's files (only the MJCF and its
    includes can be carried); see :class:`~torchreal.sim.StructureDescription`.

    The training set is the dichotomy's own samples (p per class); validation is ``num_test``
    uniform draws; the test sets are ``num_test`` uniform draws (the paper's random test
    patterns), ``num_test`` draws near the class centres, and ``num_test`` smooth curves not of
    the piecewise-linear form, simulated on a grid of ``fine_knots`` knots.

    Args:
        structure: the structure's description (see above); default the station.
        features: options of the log-power decay features (``window`` in s, ``left``,
            ``right``, ``num_points``, ``floor``; ``dt`` and the record length come from the
            structure), used by the dichotomy's variation measure and by the classifier.
            Without ``window``, it is two periods of the structure's dominant mode, found in its
            own response at the centre of the bounds (:func:`~torchreal.sim.default_window`;
            1.36 s on the station, 3.05 s on the appendage); a structure whose response does
            not oscillate needs it given. ``feature_options`` holds the window used, and
            the model directory records it (the proportional noise and ``refine`` follow it).
        knots: shortcut for ``structure.station.knots`` (older configs).
        duration: shortcut for ``structure.station.duration``.
        slew_duration: shortcut for ``structure.station.slew_duration``.
        damping_bounds: shortcut for ``structure.station.damping_bounds``.
        samples_per_region: p of the dichotomy.
        relative_threshold: the dichotomy's threshold relative to the whole space's variation.
        max_regions: bound on the number of classes.
        num_test: cases in each test set (and in validation).
        fine_knots: knots of the fine grid the smooth curves are simulated on, evenly spaced
            (the model's knots are added where the even grid misses one).
        train_snr: optional SNRs of white noise added to training items (augmentation; the
            module's noise-aware variant adds its own noise either way).
        batch_size: batch size of every loader.
        cache_dir: where the pattern classes and the simulated test sets are kept between
            runs, relative to the working directory (the training job makes a relative
            ``cache_dir`` written in a config file of the user's relative to that file).
        seed: seed of the dichotomy and of the test draws.
        nthread: MuJoCo threads; default all available.
        progress: show simulation progress bars.
        scheduler: a Dask scheduler to simulate on (``tcp://host:8786``; ``"local"`` or
            ``"local:N"`` for a cluster of N worker processes here): the dichotomy's batches
            and the test sets run there. Default ``DASK_SCHEDULER_ADDRESS`` when set, else this
            process. The workers need torchreal; the responses are the same either way.
        config_dir: the directory a relative ``structure.mjcf`` is relative to; default the
            working directory.
        augment: the model's ``augment`` ranges (the job links ``model.augment`` here): with
            a ``stiffness`` range the training set also holds its patterns simulated with the
            springs at that range's scales (:func:`~torchreal.training.protocol
            .stiffness_augmented`).

    Raises:
        ValueError, TypeError: a key, type or value of ``structure`` or ``features`` that is
            wrong, naming it.
    """

    def __init__(
        self,
        structure: dict[str, Any] | None = None,
        features: dict[str, Any] | None = None,
        knots: list[float] | None = None,
        duration: float | None = None,
        slew_duration: float | None = None,
        damping_bounds: tuple[float, float] | None = None,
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
        config_dir: str | None = None,
        scheduler: str | None = None,
        augment: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        # The module has a ``seed`` of its own: under one name Lightning's merge of the two
        # modules' hyperparameters for the logger fails when they differ (--model.seed 1).
        self.save_hyperparameters(ignore=["seed"])
        self.hparams["data_seed"] = seed
        self.settings = _Settings(
            integer("data.samples_per_region", samples_per_region, minimum=2),
            number("data.relative_threshold", relative_threshold),
            None if max_regions is None else integer("data.max_regions", max_regions),
            integer("data.num_test", num_test),
            integer("data.fine_knots", fine_knots),
            None if train_snr is None else numbers("data.train_snr", train_snr, allow_inf=True),
            integer("data.batch_size", batch_size),
            cache_dir,
            integer("data.seed", seed, minimum=0),
            None if nthread is None else integer("data.nthread", nthread, maximum=MAX_THREADS),
            progress,
            scheduler,
        )
        self._client: Any | None = None
        shortcuts = {
            "knots": knots,
            "duration": duration,
            "slew_duration": slew_duration,
            "damping_bounds": damping_bounds,
        }
        self.description = StructureDescription.from_config(
            _station_config(shortcuts, structure), base_dir=config_dir, where="data.structure"
        )
        self.structure: Structure = self.description.build(nthread=nthread, where="data.structure")
        # The dichotomy keeps p responses of the record's length per class, in float64; with
        # no bound on the classes, count on as many as _UNBOUNDED_REGIONS.
        regions = self.settings.max_regions or _UNBOUNDED_REGIONS
        design_bytes = self.structure.num_samples * self.settings.samples_per_region * regions * 8
        if design_bytes > _MAX_DESIGN_BYTES:
            raise ValueError(
                f"data.structure: records of {self.structure.num_samples} samples (duration "
                f"over dt) need {design_bytes / 2**30:.1f} GiB for the training set "
                f"({self.settings.samples_per_region} responses for each of up to {regions} "
                f"classes), more than {_MAX_DESIGN_BYTES / 2**30:.0f} GiB; shorten the duration, "
                "raise dt or lower data.max_regions"
            )
        self.feature_options = self._feature_options(features or {})
        # The model's augment ranges (linked from model.augment); only the stiffness range is
        # the data's: the training set simulated again at those spring scales.
        self.augment = None if not augment else dict(augment)
        if augment:
            try:
                scales = stiffness_scales(augment)
            except ValueError as error:
                raise ValueError(str(error).replace("augment", "model.augment", 1)) from None
            if scales:  # refused before the dichotomy simulates anything
                require_springs(self.structure)
        self.features = LogPowerDecay(
            dt=self.structure.dt, num_samples=self.structure.num_samples, **self.feature_options
        )
        self.dichotomy: Dichotomy | None = None
        self.partition: Partition | None = None
        self.datasets: dict[str, SimulatedResponses] = {}

    @property
    def station(self) -> Structure:
        """The structure (the station by default); the name older code used."""
        return self.structure

    @property
    def executor(self) -> Any | None:
        """The Dask client the simulations run on (connected on first use), or None."""
        if self._client is None:
            self._client = connect_scheduler(self.settings.scheduler)
            if self._client is not None and self.settings.progress:
                workers = len(self._client.scheduler_info().get("workers", {}))
                print(
                    f"simulating on the Dask scheduler {self._client.scheduler.address} "
                    f"({workers} workers)"
                )
        return self._client

    def teardown(self, stage: str | None = None) -> None:
        """Close the Dask client this module opened (a ``local`` cluster with it)."""
        self._close_client()

    def _close_client(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            close_client(client)

    def _feature_options(self, options: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(options) - set(_FEATURE_KEYS))
        if unknown:
            raise ValueError(
                f"data.features: unknown keys {unknown}; the keys are {list(_FEATURE_KEYS)} "
                "(dt and the record length come from the structure)"
            )
        options = dict(options)
        if options.get("window") is None:
            try:
                options["window"] = default_window(self.structure)
            except ValueError as error:
                raise ValueError(f"data.features: {error}") from None
        try:
            probe = LogPowerDecay(dt=self.structure.dt, **options)
        except (ValueError, TypeError) as error:
            raise type(error)(f"data.features: {error}") from None
        if self.structure.num_samples < probe.min_samples:
            raise ValueError(
                f"data.features: the features need records of at least {probe.min_samples} "
                f"samples, the structure records {self.structure.num_samples}; shorten "
                "data.features.window or lengthen the structure's duration"
            )
        return options

    def setup(self, stage: str | None = None) -> None:
        """Design (or load) the pattern classes and build every dataset, once.

        The protocol is :mod:`torchreal.training.protocol`'s: the same classes, sets and seeds
        however the classifier is trained.
        """
        if self.datasets:
            return
        h = self.settings
        self.dichotomy = designed = design_classes(
            self.structure,
            features=self.feature_options,
            samples_per_region=h.samples_per_region,
            relative_threshold=h.relative_threshold,
            max_regions=h.max_regions,
            seed=h.seed,
            cache_dir=h.cache_dir,
            executor=self.executor,
            progress=h.progress,
        )
        self.partition = designed.partition
        self.datasets = experiment_datasets(
            self.description,
            self.structure,
            designed,
            num_test=h.num_test,
            fine_knots=h.fine_knots,
            seed=h.seed,
            train_snr=h.train_snr,
            cache_dir=h.cache_dir,
            executor=self.executor,
            progress=h.progress,
            nthread=h.nthread,
            augment=self.augment,
        )
        self._close_client()  # everything is simulated: no cluster held through training

    def _loader(self, name: str, shuffle: bool = False) -> DataLoader:
        return DataLoader(self.datasets[name], batch_size=self.settings.batch_size, shuffle=shuffle)

    def train_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("val")

    def test_dataloader(self) -> DataLoader:  # noqa: D102
        return self._loader("uniform")
