"""The import paths of torchreal 0.2, kept for one minor release (they go in 0.4).

Each old module is a small file that calls :func:`moved`: the module then forwards every
attribute to its new home and warns (``DeprecationWarning``) on every use; the warnings filters
decide how often it is shown (by default once per calling line). A warning of its own once per
name would be spent by the first tool to list the module (``dir()`` then ``getattr``, as
pytest's collection does) and never reach the caller.
``torchreal.realize`` and ``torchreal.refine`` were modules and are now the top-level verbs:
their old modules stay callable, so ``torchreal.realize(record, model)`` means the same
whether or not something imported the old module first.
"""

from __future__ import annotations

import sys
import types
import warnings
from collections.abc import Callable
from typing import Any

MODULES = {
    "torchreal.batch": "torchreal.inference",
    "torchreal.bayes": "torchreal.evaluation",
    "torchreal.figures": "torchreal.evaluation",
    "torchreal.job": "torchreal.lightning.job",
    "torchreal.modeldir": "torchreal.model",
    "torchreal.realize": "torchreal.inference",
    "torchreal.recipes": "torchreal.training",
    "torchreal.records": "torchreal.inference",
    "torchreal.refine": "torchreal.inference",
    "torchreal.report": "torchreal.training",
}
"""0.2's modules and where their names live now."""


class _MovedModule(types.ModuleType):
    _target: types.ModuleType
    _call: Callable[..., Any] | None

    def _warn(self, name: str) -> None:
        warnings.warn(
            f"{self.__name__} is deprecated and goes in torchreal 0.4: import {name} from "
            f"{MODULES.get(self.__name__, self._target.__name__)}",
            DeprecationWarning,
            stacklevel=3,
        )

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        value = getattr(self._target, name)
        self._warn(name)
        return value

    def __dir__(self) -> list[str]:
        return sorted(set(dir(self._target)))

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self._call is None:
            raise TypeError(f"module {self.__name__!r} is not callable")
        return self._call(*args, **kwargs)


def moved(name: str, target: types.ModuleType, call: Callable[..., Any] | None = None) -> None:
    """Make module ``name`` an alias of ``target`` that warns on use (callable as ``call``)."""
    module = sys.modules[name]
    module.__class__ = _MovedModule
    assert isinstance(module, _MovedModule)  # for the type checker: the class was just set
    module._target = target
    module._call = call
