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

The built-in algorithms (`algorithms.builtin`) are declared instead, by where their class is:
`declare_algorithm("sac", "algorithms.sac:SAC", SACConfig, ...)` gives the entry its config class
(torch-free, `algorithms.configs`) at once and imports the class's module, and torch with it, on
the first use of `entry.cls`. Validating a suite reads only the config class, the preset, the
per-task defaults and `needs_skills`, so it imports no torch (`tests/test_validation_imports.py`).

An entry may carry a cost hint (`probe_overrides`, `probe_steps`, `warmup_env_steps`): how
`benchmark.cost` times the algorithm's training with a probe of a few thousand env steps when its
updates start late (a warm-up) or come rarely (an epoch of 30,000 env steps). Without one, the
probe times the cell's own config for `DEFAULT_PROBE_STEPS` env steps.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from algorithms.base import Algorithm, AlgorithmConfig
from algorithms.plugins import Registry

A = TypeVar("A", bound=type[Algorithm])

DEFAULT_PROBE_STEPS = 1000
"""Env steps a cost probe times when the entry gives no `probe_steps`."""


def _no_warmup(config: Any) -> int:
    return 0


@dataclass(frozen=True)
class CostHint:
    """How `benchmark.cost` measures an algorithm's training speed with a short probe.

    The probe trains the cell's config with `probe_overrides` applied for
    `warmup_env_steps(probe config) + probe_steps` env steps, and times the warm-up part and the
    `probe_steps` after it apart. A cell's training time is then its own config's warm-up
    (`warmup_env_steps(cell config)` env steps) at the warm-up rate plus the rest at the steady
    rate.
    """

    probe_overrides: Mapping[str, Any] = field(default_factory=dict)
    """Config values for the probe that bring the steady state (updates at their usual rate per
    env step) within a few hundred env steps: a short warm-up, a short update period. They
    should leave the cost of the steady state's env steps about the same."""
    probe_steps: int = DEFAULT_PROBE_STEPS
    """Env steps the probe times after its warm-up: whole update periods of the probe's config."""
    warmup_env_steps: Callable[[Any], int] = _no_warmup
    """Env steps of a config (an instance of the entry's config class) before its steady state,
    e.g. random actions before the first update, or a first epoch of acting only."""

    def probe_config(self, config: AlgorithmConfig) -> AlgorithmConfig:
        """`config` with the probe's overrides (a preset's fixed values may be among them).

        Raises pydantic's ValidationError, or TypeError/ValueError from `warmup_env_steps`."""
        probe = type(config).model_validate({**config.model_dump(), **self.probe_overrides})
        for checked in (config, probe):
            if int(self.warmup_env_steps(checked)) < 0:
                raise ValueError(f"warmup_env_steps gave a negative count for {checked!r}")
        return probe


@dataclass(frozen=True)
class AlgorithmEntry:
    name: str
    target: type[Algorithm] | str
    """The algorithm's class, or where it is: "module:Class", imported on first use of `cls`."""
    config_class: type[AlgorithmConfig]
    """The class's `config_class` (known without importing the class: validation needs only it)."""
    needs_skills: bool = False
    """The class's `needs_skills`: whether the harness builds a skill model for it."""
    preset: Mapping[str, Any] = field(default_factory=dict)
    """Config values that define this entry; a suite may not override them."""
    task_defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Per-task config defaults (task name -> values), from the papers."""
    summary: str | None = None
    """One line for `benchmark list`; default: the first line of the class docstring."""
    cost_hint: CostHint = field(default_factory=CostHint)
    """How a short probe times this entry's training (`benchmark.cost`)."""

    @functools.cached_property
    def cls(self) -> type[Algorithm]:
        """The algorithm's class; a declared one is imported here (its module imports torch).

        Raises TypeError when the class is not what the entry says (its config class or its
        `needs_skills` differ: a bug of the declaration)."""
        if not isinstance(self.target, str):
            return self.target
        module, _, qualname = self.target.partition(":")
        found: Any = importlib.import_module(module)
        for part in qualname.split("."):
            found = getattr(found, part)
        if not (isinstance(found, type) and issubclass(found, Algorithm)):
            raise TypeError(f"{self.name!r}: {self.target!r} is not an Algorithm subclass")
        declared = (self.config_class, self.needs_skills)
        actual = (getattr(found, "config_class", None), found.needs_skills)
        if actual != declared:
            raise TypeError(
                f"{self.name!r} is declared with config class and needs_skills {declared}, but "
                f"{self.target} has {actual}"
            )
        return found

    @property
    def class_name(self) -> str:
        """The class's name, without importing it."""
        if isinstance(self.target, str):
            return self.target.rpartition(":")[2].rpartition(".")[2]
        return self.target.__name__

    @property
    def module(self) -> str:
        """The module the class is defined in, without importing it."""
        if isinstance(self.target, str):
            return self.target.partition(":")[0]
        return self.target.__module__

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
                f"use the base algorithm {self.class_name!r} to vary it"
            )
        values: dict[str, Any] = {}
        if task is not None:
            values.update(self.task_defaults.get(task, {}))
        values.update(self.preset)
        values.update(overrides)
        return self.config_class.model_validate(values)


ALGORITHMS: Registry[AlgorithmEntry] = Registry(
    "algorithm",
    "benchmark.algorithms",
    # The module that declares the built-in algorithms when imported (it imports no torch).
    builtin_modules=("algorithms.builtin",),
)


def register_algorithm(
    name: str,
    *,
    preset: Mapping[str, Any] | None = None,
    task_defaults: Mapping[str, Mapping[str, Any]] | None = None,
    summary: str | None = None,
    probe_overrides: Mapping[str, Any] | None = None,
    probe_steps: int = DEFAULT_PROBE_STEPS,
    warmup_env_steps: Callable[[Any], int] = _no_warmup,
) -> Callable[[A], A]:
    """Class decorator adding an algorithm to the registry under `name` (`summary`: its line in
    `benchmark list`, e.g. for a preset entry; default the class docstring's first line).
    `probe_overrides`, `probe_steps` and `warmup_env_steps` make its `CostHint` (see there)."""

    def decorate(cls: A) -> A:
        if not (isinstance(cls, type) and issubclass(cls, Algorithm)):
            raise TypeError(f"@register_algorithm({name!r}) must decorate an Algorithm subclass")
        if not hasattr(cls, "config_class"):
            raise TypeError(f"{cls.__name__} must set `config_class`")
        hint = CostHint(dict(probe_overrides or {}), probe_steps, warmup_env_steps)
        entry = AlgorithmEntry(
            name,
            cls,
            cls.config_class,
            cls.needs_skills,
            dict(preset or {}),
            dict(task_defaults or {}),
            summary,
            hint,
        )
        _add(entry)
        return cls

    return decorate


def declare_algorithm(
    name: str,
    target: str,
    config_class: type[AlgorithmConfig],
    *,
    needs_skills: bool = False,
    preset: Mapping[str, Any] | None = None,
    task_defaults: Mapping[str, Mapping[str, Any]] | None = None,
    summary: str | None = None,
    probe_overrides: Mapping[str, Any] | None = None,
    probe_steps: int = DEFAULT_PROBE_STEPS,
    warmup_env_steps: Callable[[Any], int] = _no_warmup,
) -> AlgorithmEntry:
    """Add an algorithm to the registry by where its class is, `target` = "module:Class", which
    is imported on the first use of `entry.cls`. `config_class` and `needs_skills` must be the
    class's own (checked when it is imported); the other arguments are `register_algorithm`'s."""
    module, colon, qualname = target.partition(":")
    if not (module and colon and qualname):
        raise ValueError(f"declare_algorithm({name!r}): expected 'module:Class', got {target!r}")
    hint = CostHint(dict(probe_overrides or {}), probe_steps, warmup_env_steps)
    entry = AlgorithmEntry(
        name,
        target,
        config_class,
        needs_skills,
        dict(preset or {}),
        dict(task_defaults or {}),
        summary,
        hint,
    )
    return _add(entry)


def _add(entry: AlgorithmEntry) -> AlgorithmEntry:
    # A preset, task default or cost hint that does not validate is a bug: fail at import,
    # not mid-suite.
    for task in [None, *entry.task_defaults]:
        entry.cost_hint.probe_config(entry.make_config({}, task))
    return ALGORITHMS.add(entry.name, entry)


def get_algorithm(name: str) -> AlgorithmEntry:
    return ALGORITHMS.get(name)


def algorithm_names() -> list[str]:
    return ALGORITHMS.names()
