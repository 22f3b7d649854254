"""The training job's built-in configurations, shipped with the package.

``torchreal train --config NAME`` takes one of these by name (``paper``, the default; ``quick``;
``appendage``; ``quantile_knots``); any other value is a path to the user's own YAML file.
``station.yaml`` holds :class:`~torchreal.sim.SpaceStation` keywords for ``scripts/simulate.py``.
"""

from importlib import resources
from importlib.resources.abc import Traversable

__all__ = ["TRAINING_CONFIGS", "config_path"]

TRAINING_CONFIGS = ("paper", "quick", "appendage", "quantile_knots")
"""The names ``torchreal train --config`` takes."""


def config_path(name: str) -> Traversable:
    """The packaged YAML of the built-in configuration ``name`` (one of ``TRAINING_CONFIGS``).

    Raises:
        ValueError: ``name`` is not a built-in configuration.
    """
    if name not in (*TRAINING_CONFIGS, "station"):
        raise ValueError(
            f"no built-in configuration {name!r}; the built-in ones are {list(TRAINING_CONFIGS)}"
            " (or give the path of a YAML file)"
        )
    return resources.files(__name__) / f"{name}.yaml"
