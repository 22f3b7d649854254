"""A structure described as data: what a config file says, what a model directory keeps.

Three forms, as in the training job's YAML (``data.structure``):

- the built-in station, ``{"station": {"knots": [...], "damping_bounds": [2e3, 2e4], ...}}``,
  every key a :class:`~torchreal.sim.SpaceStation` keyword;
- a built-in MJCF structure by name, ``{"appendage": {}}``, optionally with keys that replace
  its defaults (:data:`~torchreal.sim.models.BUILTIN_STRUCTURES`): ``{"appendage":
  {"duration": 10.0}}``;
- any MJCF model, ``{"mjcf": "model.xml", "joints": ["root"], "sensors": ["tip_angacc"],
  "knots": [...], "lower": 0.2, "upper": 3.0, "keyframe": "released", ...}``, every other key a
  :class:`~torchreal.sim.Structure` keyword. ``lower`` and ``upper`` are a viscous slope (the
  bound is ``slope * |x|``) or one value per knot (the bound is then the piecewise-linear curve
  through them, so a finer knot grid keeps it). ``unknown`` may instead list several curves,
  each with its own ``kind``, ``knots``, ``lower``, ``upper`` and optionally ``joints``
  (:mod:`torchreal.sim.curves`): a joint's stiffness and its damping, realized together; the
  top-level ``knots``, ``lower`` and ``upper`` are then not given.

A published MJCF is used as it ships, without sensors or keyframes of its own:

- ``sensors`` may name joint quantities instead of the model's sensors, ``"qpos:JOINT"``,
  ``"qvel:JOINT"`` or ``"qacc:JOINT"`` (the coordinate, rate or acceleration of a hinge or
  slide joint, read from MuJoCo's state), alone or beside sensors; the response is the mean of
  the entries;
- ``initial: {qpos: {JOINT: value, ...}, qvel: {JOINT: value, ...}}`` gives the release state
  by joint name instead of ``keyframe`` (not both), in MuJoCo's joint coordinates (rad or m,
  rad/s or m/s); the joints it leaves out keep their reference position ``qpos0``, at rest.
  Hinge and slide joints only: a ball or free joint's start needs a keyframe.

For example, Gymnasium's ``inverted_double_pendulum.xml`` hanging down from its cart::

    data:
      structure:
        mjcf: inverted_double_pendulum.xml
        joints: [hinge]
        sensors: ["qvel:hinge"]
        initial: {qpos: {hinge: 2.94}}   # 0.2 rad off hanging straight down
        knots: [0.25, 0.5, 0.75, 1.0]    # the pole's rate peaks at 0.76 rad/s
        upper: 2.0

:meth:`StructureDescription.from_config` checks every key, type and value before anything is
simulated and names the key it refuses. It also refuses, with a sentence that says so, a
structure that does not move or barely moves at the release (one short simulation at the
centre of the bounds: :meth:`Structure.check_release <torchreal.sim.Structure.check_release>`).

A description holds the MJCF text itself (with its includes inlined), so the structure can be
rebuilt anywhere from the description alone. Includes must lie in the config's folder or the
MJCF's own; an MJCF that loads any other file (a mesh, texture, height field, skin, flex mesh
or attached model, wherever ``meshdir``, ``texturedir`` or ``assetdir`` point) is refused
before MuJoCo opens it, naming the file, from whatever folder the job runs
(:mod:`torchreal.sim._carry`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from torchreal._io import atomic_write
from torchreal.sim._carry import check_carried
from torchreal.sim._perturb import STIFFNESS_BOUNDS
from torchreal.sim._space import piecewise_linear
from torchreal.sim.curves import curves_from_options
from torchreal.sim.models import BUILTIN_STRUCTURES
from torchreal.sim.station import MJCF_PATH, SpaceStation
from torchreal.sim.structure import Structure

__all__ = ["FORMAT", "StructureDescription"]

FORMAT = "torchreal.structure/1"

_EXPERIMENT = {
    "duration": "number",
    "dt": "number",
    "substeps": "integer",
    "integrator": "string",
    "structural_damping": "bool",
    "max_step_ratio": "number",
    "nthread": "integer",
}
_STATION = {
    "knots": "numbers",
    "sensors": "names",
    "slew_angle": "number",
    "slew_duration": "number",
    "damping_bounds": "pair",
    "model_error": "model_error",
    **_EXPERIMENT,
}
_MJCF = {
    "mjcf": "string",
    "joints": "names",
    "sensors": "names",
    "knots": "numbers",
    "lower": "bound",
    "upper": "bound",
    "unknown": "unknown",
    "keyframe": "string",
    "initial": "initial",
    "prelude": "matrix",
    "model_error": "model_error",
    **_EXPERIMENT,
}
_REQUIRED_MJCF = ("mjcf", "joints", "sensors", "knots")
_REQUIRED_CURVES = ("mjcf", "joints", "sensors", "unknown")


def _required(config: Mapping[str, Any]) -> tuple[str, ...]:
    """The keys an MJCF config must give: its knots, or an ``unknown`` list of curves."""
    return _REQUIRED_CURVES if isinstance(config.get("unknown"), list | tuple) else _REQUIRED_MJCF


# Where a structure is simulated, not what it is: never kept in a description.
_MACHINE = ("nthread",)
# What refine may fit besides the unknown, not the structure's: kept, never built from.
_REFINE = ("model_error",)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


_TYPES: dict[str, tuple[str, Callable[[Any], bool]]] = {
    "number": ("a number", _is_number),
    "integer": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "string": ("a string", lambda v: isinstance(v, str)),
    "bool": ("true or false", lambda v: isinstance(v, bool)),
    "numbers": (
        "a non-empty list of numbers",
        lambda v: isinstance(v, list | tuple) and len(v) > 0 and all(map(_is_number, v)),
    ),
    "pair": (
        "a list of two numbers",
        lambda v: isinstance(v, list | tuple) and len(v) == 2 and all(map(_is_number, v)),
    ),
    "names": (
        "a name or a non-empty list of names",
        lambda v: (
            isinstance(v, str)
            or (isinstance(v, list | tuple) and len(v) > 0 and all(isinstance(n, str) for n in v))
        ),
    ),
    "bound": (
        "a slope (a number) or a list of one number per knot",
        lambda v: _is_number(v) or (isinstance(v, list | tuple) and all(map(_is_number, v))),
    ),
    "initial": (
        "a mapping {qpos: {JOINT: value, ...}, qvel: {JOINT: value, ...}}",
        lambda v: (
            isinstance(v, Mapping)
            and all(
                isinstance(part, Mapping)
                and all(isinstance(n, str) and _is_number(x) for n, x in part.items())
                for part in v.values()
            )
        ),
    ),
    "unknown": (
        "'damping', 'stiffness' or a list of curves {kind, knots, lower, upper, joints}",
        lambda v: (
            isinstance(v, str)
            or (
                isinstance(v, list | tuple)
                and len(v) > 0
                and all(isinstance(c, Mapping) for c in v)
            )
        ),
    ),
    "model_error": (
        "a mapping {stiffness: [JOINT, ...], bounds: [low, high]} (bounds optional)",
        lambda v: (
            isinstance(v, Mapping)
            and set(v) <= {"stiffness", "bounds"}
            and "stiffness" in v
            and isinstance(v["stiffness"], list | tuple)
            and len(v["stiffness"]) > 0
            and all(isinstance(n, str) for n in v["stiffness"])
            and (
                "bounds" not in v
                or (
                    isinstance(v["bounds"], list | tuple)
                    and len(v["bounds"]) == 2
                    and all(map(_is_number, v["bounds"]))
                )
            )
        ),
    ),
    "matrix": (
        "a list of rows of numbers",
        lambda v: (
            isinstance(v, list | tuple)
            and all(isinstance(r, list | tuple) and all(map(_is_number, r)) for r in v)
        ),
    ),
}


def _check_keys(options: Mapping[str, Any], allowed: dict[str, str], where: str) -> None:
    for key, value in options.items():
        if key not in allowed:
            raise ValueError(f"{where}: unknown key {key!r}; the keys are {sorted(allowed)}")
        if value is None and key == "nthread":
            continue
        description, check = _TYPES[allowed[key]]
        if not check(value):
            raise TypeError(f"{where}.{key} must be {description}, received {value!r}")


def _builtin(config: Mapping[str, Any], name: str, where: str) -> dict[str, Any]:
    """The MJCF form of the built-in structure ``name``, its defaults replaced by the config's."""
    if len(config) != 1:
        extra = sorted(set(config) - {name})
        raise ValueError(f"{where}: {name!r} stands alone; put its options under it, not {extra}")
    options = config[name] or {}
    if not isinstance(options, Mapping):
        raise TypeError(f"{where}.{name} must be a mapping of options, received {options!r}")
    if "mjcf" in options:
        raise ValueError(
            f"{where}.{name}: the built-in structure brings its own MJCF; give 'mjcf' without "
            f"{name!r} to use another file"
        )
    defaults = BUILTIN_STRUCTURES[name]
    return {**defaults, "mjcf": str(defaults["mjcf"]), **options}


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(key): _jsonable(v) for key, v in value.items()}
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _check_model_error(structure: Structure, group: Mapping[str, Any] | None) -> None:
    """Refuse a model-error group whose joints have no spring, or bounds not about 1."""
    if group is None:
        return
    low, high = group.get("bounds", STIFFNESS_BOUNDS)
    if not 0 < low < 1 < high:
        raise ValueError(
            f"model_error.bounds must hold 1 between two positive factors, received {[low, high]}"
        )
    springs = structure.springs
    for joint in group["stiffness"]:
        if joint not in springs:
            known = mujoco.mj_name2id(structure.mj_model, mujoco.mjtObj.mjOBJ_JOINT, joint) >= 0
            reason = "has no spring (stiffness 0) to scale" if known else "is not a joint of it"
            raise ValueError(
                f"model_error.stiffness: {joint!r} {reason}; the joints with a spring are "
                f"{list(springs)}"
            )


def _flattened_xml(path: Path, config_dir: Path | None, where: str) -> str:
    """The MJCF at ``path`` as one text, includes resolved, checked to compile on its own.

    Its files are checked first (:func:`~torchreal.sim._carry.check_carried`), before MuJoCo
    opens any, so that a file the text cannot carry is refused by name from any folder.
    """
    check_carried(path, config_dir=config_dir, where=where)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except (ValueError, mujoco.FatalError) as error:
        raise ValueError(f"{where}: cannot read the MJCF at {str(path)!r}: {error}") from None
    text = spec.to_xml()
    try:
        mujoco.MjSpec.from_string(text).compile()
    except (ValueError, mujoco.FatalError) as error:
        raise ValueError(
            f"{where}: the MJCF at {str(path)!r} does not compile from its own text, so a model "
            f"directory could not rebuild it (it loads other files, such as meshes?): {error}"
        ) from None
    return text


@dataclass(frozen=True)
class StructureDescription:
    """The built-in station or an MJCF model, with the options of its experiment.

    Attributes:
        kind: ``"station"`` or ``"mjcf"``.
        options: the keywords of :class:`~torchreal.sim.SpaceStation` (station) or of
            :class:`~torchreal.sim.Structure` (mjcf; ``lower``/``upper`` as slopes or lists),
            JSON-ready.
        mjcf: the MJCF text the structure is built from.
        source: where the MJCF was read from (for messages only).
    """

    kind: str
    options: dict[str, Any]
    mjcf: str
    source: str = field(default="", compare=False)

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def station(cls, **options: Any) -> StructureDescription:
        """The built-in station with ``options`` (SpaceStation keywords)."""
        return cls.from_config({"station": options})

    @classmethod
    def from_config(
        cls,
        config: Mapping[str, Any] | None,
        *,
        base_dir: str | os.PathLike[str] | None = None,
        where: str = "structure",
    ) -> StructureDescription:
        """Read and check a structure from a config mapping; None is the default station.

        Args:
            config: ``{"station": {...}}`` or ``{"mjcf": path, "joints": ..., ...}``.
            base_dir: the directory a relative ``mjcf`` path is relative to (the config
                file's); default the working directory.
            where: the config key, for messages (``data.structure`` in the training job).

        Raises:
            ValueError: an unknown or missing key, a value out of range, an MJCF that cannot
                be read or compiled, a joint or sensor it lacks; the message names the key.
            TypeError: a value of the wrong type, naming the key.
        """
        if config is None:
            config = {"station": {}}
        if not isinstance(config, Mapping):
            raise TypeError(f"{where} must be a mapping, received {config!r}")
        named = [name for name in BUILTIN_STRUCTURES if name in config]
        if named:
            config = _builtin(config, named[0], where)
            base_dir, where = None, f"{where}.{named[0]}"
        if "station" in config:
            if len(config) != 1:
                extra = sorted(set(config) - {"station"})
                raise ValueError(
                    f"{where}: 'station' stands alone; put its options under it, not {extra}"
                )
            options = config["station"] or {}
            if not isinstance(options, Mapping):
                raise TypeError(f"{where}.station must be a mapping of SpaceStation keywords")
            _check_keys(options, _STATION, f"{where}.station")
            text, source = MJCF_PATH.read_text(), str(MJCF_PATH)
            kind = "station"
        else:
            missing = [key for key in _required(config) if key not in config]
            if missing:
                raise ValueError(
                    f"{where}: give either 'station' or an MJCF model with the keys "
                    f"{list(_required(config))}; missing {missing}"
                )
            _check_keys(config, _MJCF, where)
            path = Path(config["mjcf"]).expanduser()
            if not path.is_absolute():
                path = Path(base_dir or ".") / path
            if not path.is_file():
                raise ValueError(f"{where}.mjcf: no MJCF file at {str(path)!r}")
            config_dir = None if base_dir is None else Path(base_dir)
            text, source = _flattened_xml(path, config_dir, f"{where}.mjcf"), str(path)
            options = {key: value for key, value in config.items() if key != "mjcf"}
            kind = "mjcf"
        kept = {key: _jsonable(value) for key, value in options.items() if key not in _MACHINE}
        description = cls(kind=kind, options=kept, mjcf=text, source=source)
        structure = description.build(nthread=options.get("nthread") or 1, where=where)
        try:
            structure.check_release()
            _check_model_error(structure, kept.get("model_error"))
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
        finally:
            structure.close()
        return description

    # -- the structure --------------------------------------------------------------------------

    def _bound(self, name: str) -> Callable[[NDArray[np.float64]], NDArray[np.float64]] | None:
        value = self.options.get(name)
        if value is None:
            return None
        if _is_number(value):
            slope = float(value)
            return lambda x: slope * np.abs(x)
        values = np.asarray(value, dtype=np.float64)
        knots = np.asarray(self.options["knots"], dtype=np.float64)
        if values.shape != knots.shape:
            raise ValueError(
                f"{name} must be a slope or one value per knot ({knots.size}), received "
                f"{values.size} values"
            )
        return lambda x: piecewise_linear(knots, values, x)

    def _curves(self, knots: Any) -> list[dict[str, Any]]:
        """The curves of a list ``unknown``, on other ``knots`` (one array per curve) if given.

        A bound given as values at the knots becomes the piecewise-linear curve through them,
        so that another knot grid keeps it.
        """
        curves = copy.deepcopy(self.options["unknown"])
        curves_from_options(curves)  # every key and type checked before one is read here
        if knots is not None and len(knots) != len(curves):
            raise ValueError(
                f"knots must give one grid per curve of the unknown ({len(curves)}), "
                f"received {len(knots)}"
            )
        for i, curve in enumerate(curves):
            own = np.asarray(curve["knots"], dtype=np.float64)
            for name in ("lower", "upper"):
                value = curve.get(name)
                if isinstance(value, list):
                    values = np.asarray(value, dtype=np.float64)
                    if values.shape != own.shape:
                        raise ValueError(
                            f"unknown[{i}].{name} must be a slope or one value per knot "
                            f"({own.size}), received {values.size} values"
                        )
                    curve[name] = (lambda k, v: lambda x: piecewise_linear(k, v, x))(own, values)
            if knots is not None:
                curve["knots"] = np.asarray(knots[i], dtype=np.float64)
        return curves

    def build(
        self, *, knots: Any = None, nthread: int | None = None, where: str = "structure"
    ) -> Structure:
        """The structure described, optionally on other ``knots`` (bounds kept as curves).

        Args:
            knots: (K',) knots to use instead of the description's (a finer grid, say); for
                an unknown of several curves, one grid per curve.
            nthread: MuJoCo threads; default all CPUs this process may use.
            where: the config key, for messages.

        Raises:
            ValueError, TypeError: an option the structure refuses, prefixed with ``where``.
        """
        options = {k: v for k, v in copy.deepcopy(self.options).items() if k not in _REFINE}
        if knots is not None and not isinstance(options.get("unknown"), list):
            options["knots"] = np.asarray(knots, dtype=np.float64)
        try:
            if self.kind == "station":
                if "damping_bounds" in options:
                    options["damping_bounds"] = tuple(options["damping_bounds"])
                if isinstance(options.get("sensors"), list | str):
                    sensors = options["sensors"]
                    options["sensors"] = (sensors,) if isinstance(sensors, str) else tuple(sensors)
                return SpaceStation(mjcf=self.mjcf, nthread=nthread, **options)
            if isinstance(options.get("unknown"), list):
                options["unknown"] = self._curves(knots)
            else:
                options["lower"] = self._bound("lower")
                options["upper"] = self._bound("upper")
            joints, sensors = options.pop("joints"), options.pop("sensors")
            return Structure(self.mjcf, joints=joints, sensors=sensors, nthread=nthread, **options)
        except (ValueError, TypeError) as error:
            raise type(error)(f"{where}: {error}") from None

    @property
    def model_error(self) -> tuple[tuple[str, ...], tuple[float, float]] | None:
        """The model-error group refine's stiffness nuisance scales, ``(joints, bounds)``.

        From the config's ``model_error: {stiffness: [JOINT, ...], bounds: [low, high]}``
        (bounds default 0.9 to 1.1); None where it names none.
        """
        group = self.options.get("model_error")
        if group is None:
            return None
        low, high = group.get("bounds", STIFFNESS_BOUNDS)
        return tuple(group["stiffness"]), (float(low), float(high))

    def perturbed(self, *, stiffness: float = 1.0, inertia: float = 1.0) -> StructureDescription:
        """This structure with every joint's stiffness and every geom's mass scaled.

        A structure slightly off its model, to test a model against (``benchmarks/
        robustness.py``): ``stiffness`` scales each joint's spring, ``inertia`` each geom's
        mass and density, and so each body's mass and inertia. A built-in structure's own
        options (its actuators, its release) are kept.

        Raises:
            ValueError: a factor that is not a positive finite number.
        """
        for name, factor in (("stiffness", stiffness), ("inertia", inertia)):
            if not (isinstance(factor, int | float) and np.isfinite(factor) and factor > 0):
                raise ValueError(f"{name} must be a positive factor, received {factor!r}")
        spec = mujoco.MjSpec.from_string(self.mjcf)
        for joint in spec.joints:
            joint.stiffness = np.asarray(joint.stiffness) * stiffness
        for geom in spec.geoms:
            geom.density = geom.density * inertia
            if np.isfinite(geom.mass):
                geom.mass = geom.mass * inertia
        return StructureDescription(self.kind, dict(self.options), spec.to_xml(), self.source)

    # -- files ----------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the kind, the options, and the MJCF text with its SHA-256."""
        return {
            "format": FORMAT,
            "kind": self.kind,
            "options": self.options,
            "mjcf": self.mjcf,
            "mjcf_sha256": hashlib.sha256(self.mjcf.encode()).hexdigest(),
        }

    @classmethod
    def from_dict(cls, data: Any, *, where: str = "structure") -> StructureDescription:
        """Read :meth:`to_dict`'s data back, checking every field (see :meth:`from_config`)."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"{where}: not a {FORMAT} description")
        kind, options, text = data.get("kind"), data.get("options"), data.get("mjcf")
        if kind not in ("station", "mjcf") or not isinstance(options, dict):
            raise ValueError(f"{where}: field 'kind' must be 'station' or 'mjcf' with 'options'")
        if not isinstance(text, str) or (
            hashlib.sha256(text.encode()).hexdigest() != data.get("mjcf_sha256")
        ):
            raise ValueError(f"{where}: the MJCF text does not match its SHA-256")
        _check_keys(options, _STATION if kind == "station" else _MJCF, f"{where}.options")
        if kind == "mjcf":
            missing = [key for key in _required(options)[1:] if key not in options]
            if missing:
                raise ValueError(f"{where}.options: missing {missing}")
        return cls(kind=kind, options=options, mjcf=text, source=where)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the description to ``path`` (JSON), atomically."""
        text = json.dumps(self.to_dict(), indent=1, sort_keys=True)
        return atomic_write(path, lambda file: file.write(text.encode()))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> StructureDescription:
        """Read a description written by :meth:`save`."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"{path}: not a structure description ({error})") from None
        return cls.from_dict(data, where=str(path))
