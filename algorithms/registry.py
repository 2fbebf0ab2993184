"""The algorithm registry: each entry is a config schema plus a class.

    @register_algorithm("sac")
    class SAC(Algorithm):
        config_class = SACConfig
        ...

An entry may also be a fixed configuration of another class (`preset`), e.g. an ablation that is
"DSR with the refinement weight fixed at 1": `register_algorithm("direct_refinement",
preset={...})(DSR)`. Per-task defaults from the papers go in `task_defaults`; a suite's overrides
apply on top of them. Packages outside this repository register through the entry-point group
`benchmark.algorithms` (see README, "Adding an algorithm").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from algorithms.base import Algorithm, AlgorithmConfig
from benchmark.registry import Registry, import_module

A = TypeVar("A", bound=type[Algorithm])


@dataclass(frozen=True)
class AlgorithmEntry:
    name: str
    cls: type[Algorithm]
    preset: Mapping[str, Any] = field(default_factory=dict)
    """Config values that define this entry; a suite may not override them."""
    task_defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Per-task config defaults (task name -> values), from the papers."""
    summary: str | None = None
    """One line for `benchmark list`; default: the first line of the class docstring."""

    @property
    def config_class(self) -> type[AlgorithmConfig]:
        return self.cls.config_class

    @property
    def description(self) -> str:
        if self.summary is not None:
            return self.summary
        doc = self.cls.__doc__ or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

    def make_config(self, overrides: Mapping[str, Any], task: str | None = None) -> AlgorithmConfig:
        """Defaults < task defaults < preset, then `overrides` (which may not touch the preset).

        Raises pydantic's ValidationError (unknown or ill-typed keys), ValueError (a preset key).
        """
        clash = sorted(set(overrides) & set(self.preset))
        if clash:
            raise ValueError(
                f"{clash[0]!r} is fixed by the {self.name!r} entry ({self.preset[clash[0]]!r}); "
                f"use the base algorithm {self.cls.__name__!r} to vary it"
            )
        values: dict[str, Any] = {}
        if task is not None:
            values.update(self.task_defaults.get(task, {}))
        values.update(self.preset)
        values.update(overrides)
        return self.config_class.model_validate(values)


ALGORITHMS: Registry[AlgorithmEntry] = Registry("algorithm", "benchmark.algorithms")

# Modules that register the built-in algorithms when imported.
_BUILTIN_MODULES = ("algorithms.sac", "algorithms.spirl", "algorithms.reskill", "algorithms.dsr")
_builtins_loaded = False


def _load_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        for module in _BUILTIN_MODULES:
            import_module(module)
        _builtins_loaded = True  # only once all imported: a failed import is retried, not hidden


def register_algorithm(
    name: str,
    *,
    preset: Mapping[str, Any] | None = None,
    task_defaults: Mapping[str, Mapping[str, Any]] | None = None,
    summary: str | None = None,
) -> Callable[[A], A]:
    """Class decorator adding an algorithm to the registry under `name` (`summary`: its line in
    `benchmark list`, e.g. for a preset entry; default the class docstring's first line)."""

    def decorate(cls: A) -> A:
        if not (isinstance(cls, type) and issubclass(cls, Algorithm)):
            raise TypeError(f"@register_algorithm({name!r}) must decorate an Algorithm subclass")
        if not hasattr(cls, "config_class"):
            raise TypeError(f"{cls.__name__} must set `config_class`")
        entry = AlgorithmEntry(name, cls, dict(preset or {}), dict(task_defaults or {}), summary)
        # A preset or task default that does not validate is a bug: fail at import, not mid-suite.
        for task in [None, *entry.task_defaults]:
            entry.make_config({}, task)
        ALGORITHMS.add(name, entry)
        return cls

    return decorate


def get_algorithm(name: str) -> AlgorithmEntry:
    _load_builtins()
    return ALGORITHMS.get(name)


def algorithm_names() -> list[str]:
    _load_builtins()
    return ALGORITHMS.names()
