"""What the cost model's probes measure, and the rates a cell's estimate combines them into.

Rates are per core second of a process on one torch thread (`one_torch_thread`), so that a probe
on a busy machine measures what it would on an idle one.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class AlgorithmCost:
    """What a training probe measured: the algorithm's own core seconds per env step, the env's
    excluded, so that it holds for every task with the same spaces and horizon."""

    warmup_s_per_step: float
    """During the warm-up (before the steady state)."""
    steady_s_per_step: float
    """In the steady state (updates included)."""
    eval_s_per_step: float
    """Of the deterministic policy in an evaluation episode."""
    setup_s: float
    """Core seconds before the first env step: envs, algorithm, provenance, TensorBoard."""
    probed_task: str
    """The task the probe ran on."""
    probe_s: float
    """Wall seconds the probe took."""


@dataclass(frozen=True)
class TrainingRates:
    """A cell's rates: its algorithm's cost with its task's env, in env steps per core second."""

    warmup_steps_per_s: float
    steady_steps_per_s: float
    eval_steps_per_s: float
    env_steps_per_s: float
    """The env alone (uniform random actions)."""
    setup_s: float

    @classmethod
    def of(cls, cost: AlgorithmCost, env_steps_per_s: float) -> TrainingRates:
        """The rates of an algorithm's cost on an env of the given speed.

        Args:
            cost: the algorithm's probe.
            env_steps_per_s: the task's env alone, steps per core second.

        Returns:
            The combined rates.
        """
        env_s = 1.0 / env_steps_per_s
        return cls(
            1.0 / (cost.warmup_s_per_step + env_s),
            1.0 / (cost.steady_s_per_step + env_s),
            1.0 / (cost.eval_s_per_step + env_s),
            env_steps_per_s,
            cost.setup_s,
        )


@dataclass(frozen=True)
class DatasetRate:
    """What a collection probe measured for one demonstration family."""

    episodes_per_s: float
    kept_lengths: list[int]
    """Step counts of the probe's kept episodes (short ones are dropped, as in a real dataset)."""
    episodes: int
    """Episodes the probe ran."""
    probe_s: float


@dataclass(frozen=True)
class SkillTrainingRate:
    """What a skill-training probe measured for one `SkillConfig` and data dimensions."""

    iterations_per_s: float
    validation_segments_per_s: float
    probe_s: float


def host_name() -> str:
    """The machine the rates belong to (part of every cache key)."""
    return socket.gethostname()


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run a block on one torch thread, as every run of a launch does."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
