"""The calibration: what a model expects of a record, and when it refuses or rejects one.

It travels as ``calibration.json`` in the model directory (:meth:`Calibration.load` reads and
checks it); :func:`~torchreal.model.save_model` writes it. An infinite ``reject_distance`` or
``rms_max`` (never reject, no check) is written as ``null``: ``Infinity`` is no JSON number, and
a model directory refuses files that hold it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torchreal._config import integer, number
from torchreal.model.manifest import ModelDirectoryError, read_json

__all__ = ["Calibration"]


@dataclass(frozen=True)
class Calibration:
    r"""What the classifier expects of a record, and when to refuse or reject it.

    Attributes:
        dt: sampling interval of the responses, s.
        num_samples: samples per response.
        reject_distance: Euclidean distance from the projected features Y to the nearest
            exemplar, in projected feature units, above which a response fits no class well.
        num_classes: C.
        temperature: :math:`\sigma^2 > 0`, the within-class variance per projected dimension;
            probabilities are ``softmax(scores / temperature)``. Default 1.
        rms_min: the smallest rms of the calibration responses (0: no check).
        rms_max: the largest (inf: no check). A record whose rms lies more than a factor 10
            outside ``[rms_min, rms_max]`` is refused as being in another unit or of another
            sensor, rather than classified.
        misfit_threshold: the misfit statistic above which refine flags a record the model
            does not explain (:mod:`torchreal.evaluation.misfit`), set on the model's own
            simulations; None: not recorded (refine measures it on the class centres).
        misfit_false_alarm: the share of well-specified simulated records above
            ``misfit_threshold`` (its false-alarm rate); None with it.
    """

    dt: float
    num_samples: int
    reject_distance: float
    num_classes: int
    temperature: float = 1.0
    rms_min: float = 0.0
    rms_max: float = math.inf
    misfit_threshold: float | None = None
    misfit_false_alarm: float | None = None

    def __post_init__(self) -> None:
        checks = {
            "dt": math.isfinite(self.dt) and self.dt > 0,
            "num_samples": self.num_samples >= 1,
            "reject_distance": self.reject_distance >= 0,  # +inf allowed: never reject
            "num_classes": self.num_classes >= 1,
            "temperature": math.isfinite(self.temperature) and self.temperature > 0,
            "rms_min": math.isfinite(self.rms_min) and self.rms_min >= 0,
            "rms_max": self.rms_max >= self.rms_min,
            "misfit_threshold": self.misfit_threshold is None
            or (math.isfinite(self.misfit_threshold) and self.misfit_threshold > 0),
            "misfit_false_alarm": (self.misfit_false_alarm is None)
            == (self.misfit_threshold is None)
            and (self.misfit_false_alarm is None or 0 < self.misfit_false_alarm < 1),
        }
        for name, valid in checks.items():
            if not valid:
                raise ValueError(f"field {name} is out of range: {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, data: Any) -> Calibration:
        """Read the fields of ``calibration.json``, each checked."""
        if not isinstance(data, dict):
            raise ValueError("a calibration must be a JSON object")
        try:
            # JSON numbers only, counts as integers: "0.01" or 5000.7 is a damaged file.
            return cls(
                dt=number("field dt", data["dt"]),
                num_samples=integer("field num_samples", data["num_samples"]),
                reject_distance=_number(data["reject_distance"]),
                num_classes=integer("field num_classes", data["num_classes"]),
                temperature=number("field temperature", data.get("temperature", 1.0)),
                rms_min=number("field rms_min", data.get("rms_min", 0.0), positive=False),
                rms_max=_number(data.get("rms_max")),
                misfit_threshold=_optional("field misfit_threshold", data.get("misfit_threshold")),
                misfit_false_alarm=_optional(
                    "field misfit_false_alarm", data.get("misfit_false_alarm")
                ),
            )
        except KeyError as error:
            raise ValueError(f"missing field {error.args[0]}") from None
        except (TypeError, ValueError) as error:  # the checks name the field
            raise ValueError(str(error)) from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        """Read and check a ``calibration.json``."""
        path = Path(path)
        try:
            return cls.from_dict(read_json(path))
        except ValueError as error:
            raise ModelDirectoryError(f"{path.name}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready fields."""
        return {
            "dt": self.dt,
            "num_samples": self.num_samples,
            "reject_distance": _json_number(self.reject_distance),
            "num_classes": self.num_classes,
            "temperature": self.temperature,
            "rms_min": self.rms_min,
            "rms_max": _json_number(self.rms_max),
            "misfit_threshold": self.misfit_threshold,
            "misfit_false_alarm": self.misfit_false_alarm,
        }


def _json_number(value: float) -> float | None:
    """``value``, or None for +inf (what ``null`` stands for in ``calibration.json``)."""
    return None if value == math.inf else value


def _number(value: Any) -> float:
    """A field that may be ``null`` for +inf; otherwise a JSON number at least 0."""
    if value is None:
        return math.inf
    return number("field reject_distance or rms_max", value, positive=False)


def _optional(name: str, value: Any) -> float | None:
    """A field that may be absent or ``null`` (not recorded); otherwise a positive number."""
    return None if value is None else number(name, value)
