"""A simulator's module imported on first use, so that registering a task family imports none.

    if TYPE_CHECKING:
        import mujoco
    else:
        mujoco = lazy_module("mujoco")

The name is then a stand-in: its first attribute look-up (`mujoco.MjData(...)`, when an env is
built) imports the real module, and each attribute it hands out is kept on the stand-in, so later
look-ups cost what a module's do. Until then `mujoco` is not in `sys.modules`: the task registry
knows the family's names, horizons and data families, and a suite validates, without it.
"""

from __future__ import annotations

import importlib
import types
from typing import Any


class LazyModule(types.ModuleType):
    """Stands in for the module `name` until an attribute is looked up (see the module doc)."""

    def __getattr__(self, attribute: str) -> Any:  # only for attributes not yet kept
        value = getattr(importlib.import_module(self.__name__), attribute)
        setattr(self, attribute, value)
        return value


def lazy_module(name: str) -> Any:
    """A stand-in for the module `name`, imported on its first attribute look-up."""
    return LazyModule(name)
