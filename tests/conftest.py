"""Shared fixtures: writing suite files, running the CLI in-process, reading run folders."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from algorithms.base import Algorithm, FunctionPolicy, Policy, TrainContext

# One torch thread in tests: the same numbers whatever the core count, and no oversubscription.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One artifact store for the session's skill-based runs: the tiny datasets and skill models
    the SPiRL, ReSkill and DSR tests share are built once."""
    return tmp_path_factory.mktemp("artifacts")


SMALL_SAC = {
    "learning_starts": 200,
    "batch_size": 32,
    "hidden_sizes": [32, 32],
    "log_interval": 50,
}


def stop_after_resets(n: int) -> Callable[[], bool]:
    """A `should_stop` for `run_cell` that asks the run to stop at its (n + 1)-th episode reset
    (the harness polls it at every reset), to interrupt a run at a known step."""
    resets = 0

    def should_stop() -> bool:
        nonlocal resets
        resets += 1
        return resets > n

    return should_stop


def small_suite(**changes: Any) -> dict[str, Any]:
    """A valid suite that finishes in seconds: SAC on Pendulum, 600 steps."""
    suite: dict[str, Any] = {
        "name": "t",
        "tasks": ["gym/Pendulum-v1"],
        "algorithms": {"sac": dict(SMALL_SAC)},
        "seeds": [0],
        "budget": 600,
        "eval": {"interval": 200, "episodes": 2},
    }
    suite.update(changes)
    return suite


@pytest.fixture
def write_suite(tmp_path: Path) -> Callable[..., Path]:
    def write(content: dict[str, Any] | str, name: str = "suite.yaml") -> Path:
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path

    return write


class RandomActingAlgorithm(Algorithm):
    """Test helper: acts uniformly at random, evaluates the zero action and holds no state.
    Subclasses set `config_class`, may act otherwise in `train_action` and may add work after each
    env step in `on_step`."""

    def train(self, ctx: TrainContext) -> None:
        while not ctx.done:
            ctx.env.reset()
            done = False
            while not done and not ctx.done:
                *_, terminated, truncated, _ = ctx.env.step(self.train_action(ctx))
                done = terminated or truncated
                self.on_step(ctx)

    def train_action(self, ctx: TrainContext) -> np.ndarray:
        return ctx.env.action_space.sample()

    def on_step(self, ctx: TrainContext) -> None:
        pass

    def eval_policy(self) -> Policy:
        return FunctionPolicy(lambda obs: np.zeros(self.action_space.shape, np.float32))

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        pass
