"""The data-family registry: where a skill method's demonstrations come from.

A data family (ReSkill's "blocks" and "hook") collects demonstration episodes for the tasks whose
`TaskSpec.data_family` names it. `get_data_family("blocks")` returns its `DataFamily`. Built-in
families register on first use; other packages register theirs through the entry-point group
`benchmark.data_families` (the entry point names a module whose import calls
`register_data_family`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from algorithms.plugins import Registry
from benchmark.datasets.format import Demonstrations
from benchmark.requirements import Requirement

ENTRY_POINT_GROUP = "benchmark.data_families"


class CollectDemonstrations(Protocol):
    """Run a family's collection: the kept episodes of `episodes` tries with seed `seed`. The
    result depends on (episodes, seed, noise) only, not on `workers` or `progress`."""

    def __call__(
        self, episodes: int, seed: int, *, noise: bool, workers: int, progress: bool
    ) -> Demonstrations: ...


class DatasetKey(Protocol):
    """Everything that determines a family's dataset of (episodes, seed, noise): its content
    address. It names the family, its collector's version and every setting the data depends on,
    and under "controllers" the names of its controllers in the order `episode_info.npy`'s
    controller index counts them."""

    def __call__(self, episodes: int, seed: int, noise: bool) -> dict[str, Any]: ...


class ReplayStart(Protocol):
    """Recreate the start of demonstration `index` of a collection with seed `seed` (acted by
    controller `controller`): an env, the reset seed that gives the demonstration's first state,
    and the number of steps an episode may last."""

    def __call__(self, seed: int, index: int, controller: int) -> tuple[Any, int, int]: ...


@dataclass(frozen=True)
class DataFamily:
    """One demonstration-data family."""

    name: str
    """Registry name, as tasks give it in `TaskSpec.data_family`, e.g. "blocks"."""
    collect: CollectDemonstrations
    """Collects the episodes (see `CollectDemonstrations`)."""
    dataset_key: DatasetKey
    """The dataset's content address (see `DatasetKey`)."""
    default_episodes: int
    """Episodes `benchmark dataset` collects without `--episodes`."""
    default_episodes_note: str
    """Where the default comes from, for `--help` (e.g. "as ReSkill")."""
    source: str
    """Whose demonstrations these are, for `--help` (e.g. "ReSkill")."""
    collector: str
    """How an episode is made: the controllers, the noise and the env they act in, for `--help`
    (e.g. "ReSkill's scripted controllers with Perlin action noise")."""
    replay_start: ReplayStart | None = None
    """How to put an env back at a demonstration's start (the skill replay check needs it; None:
    the family cannot)."""
    requires: tuple[Requirement, ...] = ()
    """Optional packages its collection needs (`dataset` and `skills` check them first)."""


DATA_FAMILIES: Registry[DataFamily] = Registry(
    "data family",
    ENTRY_POINT_GROUP,
    # Modules that register the built-in data families when imported.
    builtin_modules=(
        "benchmark.tasks.reskill.collect",
        "benchmark.tasks.metaworld_data",
        "benchmark.tasks.robosuite.data",
    ),
)


def register_data_family(family: DataFamily) -> DataFamily:
    """Add a data family to the registry (call at import time of the module defining it)."""
    return DATA_FAMILIES.add(family.name, family)


def get_data_family(name: str) -> DataFamily:
    return DATA_FAMILIES.get(name)


def data_family_names() -> list[str]:
    return DATA_FAMILIES.names()


def spoken_list(names: list[str]) -> str:
    """`["a", "b", "c"]` as "a, b or c" (for help texts)."""
    return " or ".join([", ".join(names[:-1]), names[-1]]) if len(names) > 1 else "".join(names)
