"""What a task is: a gymnasium env factory plus the metadata the harness and reports need.

The env contract every task keeps (tests check it per task family):
- `make_env()` returns a fresh `gymnasium.Env` with a Box observation and a Box action space.
- Episodes end by truncation at `horizon` steps (a time limit is never reported as `terminated`).
- `env.reset(seed=s)` alone determines the initial state: two resets with the same seed, on the same
  env or on two fresh envs, give the same observation. The harness relies on this to resume a run at
  an episode boundary without pickling the simulator.
- `info["success"]` (bool or 0/1), where the task has a notion of success.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import gymnasium as gym

from benchmark.requirements import Requirement


@dataclass(frozen=True)
class Score:
    """How a run's evaluation result maps to a normalised score in [0, 1] (roughly).

    `kind="return"`: (return - low) / (high - low), with low a random policy's return and high the
    best achievable (or an expert's). `kind="success"`: the success rate, low 0 and high 1.
    """

    kind: Literal["return", "success"]
    low: float = 0.0
    high: float = 1.0
    source: str = ""
    """Where low and high come from (a paper, a measurement here, the reward's bound)."""

    def normalise(self, episode_return: float, success: float) -> float:
        value = success if self.kind == "success" else episode_return
        return (value - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class Reference:
    """A published number to draw beside ours, with what it measures and where it was read.

    Reports compare like with like: a `measure="training"` number (returns of the training
    episodes, with the exploring policy) goes beside our training-episode curves, an `"eval"`
    number beside our evaluations; an `"unspecified"` one (the source does not say) only into
    the table."""

    source: str
    """Paper or repository, e.g. 'ReSkill (Rana et al., CoRL 2022), Fig. 4'."""
    algorithm: str
    """Registry name of the algorithm the number is for."""
    metric: Literal["return", "success"]
    value: float
    env_steps: int | None = None
    """Total env steps (over all workers) at which it was read, where the source says."""
    note: str = ""
    measure: Literal["eval", "training", "unspecified"] = "eval"
    """What the number is of: evaluation episodes, training episodes, or not stated."""
    read_from: Literal["table", "figure", "text"] = "table"
    """Where it comes from: a table, read off a figure (approximate), or the paper's text."""
    env_steps_per_worker: int | None = None
    """The same point in one worker's env steps (distributed references plot per worker)."""
    workers: int | None = None
    """Parallel workers (processes) the reference trained with, where known (ReSkill: 15 MPI
    workers, each with its own env, whose curves show one worker's episodes against its own
    step count)."""


@dataclass(frozen=True)
class TaskSpec:
    """A registered task."""

    name: str
    """Registry name, `<family>/<task>`, e.g. `gym/Pendulum-v1`, `metaworld/reach-v3`."""
    make_env: Callable[[], gym.Env]
    """Builds a fresh env (see the module docstring for the contract)."""
    horizon: int
    """Episode length at which the env truncates."""
    score: Score | None
    """Normalisation; None where nothing honest is known (reports then show raw returns)."""
    description: str = ""
    data_family: str | None = None
    """The demonstration-data family whose skills this task uses (skill methods), if any: a name in
    `benchmark.datasets.families`."""
    references: tuple[Reference, ...] = field(default_factory=tuple)
    version: str = "1"
    """Bumped whenever the task's dynamics, reward or observation change (enters the run hash)."""
    requires: tuple[Requirement, ...] = ()
    """Optional packages its env needs (checked before a suite runs; `list` marks the task)."""

    def metadata(self) -> dict[str, object]:
        """The JSON-friendly part, for `benchmark list` and provenance."""
        return {
            "name": self.name,
            "horizon": self.horizon,
            "score": None if self.score is None else vars(self.score),
            "data_family": self.data_family,
            "version": self.version,
            "references": [vars(r) for r in self.references],
            "description": self.description,
        }
