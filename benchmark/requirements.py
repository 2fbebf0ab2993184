"""Optional packages a task or data family needs, checked before anything is written.

A family whose package is an optional install (robosuite) names it as a `Requirement`; the
commands that would build its envs (`run`, `run --dry-run`, `dataset`, `skills`) refuse it up
front, naming the package and its install line, and `list` marks what it disables.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Requirement:
    """An importable package and the command that installs it."""

    module: str
    """The top-level module to import, e.g. "robosuite"."""
    install: str
    """The install line, e.g. "pip install --no-deps robosuite==1.5.2"."""

    def is_installed(self) -> bool:
        """Whether the module can be found (without importing it: cheap enough for `list`)."""
        try:
            return importlib.util.find_spec(self.module) is not None
        except (ImportError, ValueError):  # a broken entry in sys.modules
            return False

    def __str__(self) -> str:
        return f"needs {self.module}: {self.install}"


def missing(requirements: Iterable[Requirement]) -> list[Requirement]:
    """The requirements that are not installed, in order."""
    return [r for r in requirements if not r.is_installed()]


def missing_note(requirements: Iterable[Requirement]) -> str | None:
    """'needs robosuite: pip install ...' for the missing requirements, None if none is."""
    absent = missing(requirements)
    return "; ".join(str(r) for r in absent) if absent else None
