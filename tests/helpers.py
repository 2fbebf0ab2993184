"""Plain helpers the tests share (the fixtures are in `conftest.py`): a small SAC suite, readers of
run folders, an algorithm that acts at random, a toy env, and the on-policy hierarchical family's
tiny configuration on that env."""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from algorithms.base import Algorithm, FunctionPolicy, Policy, TrainContext
from algorithms.common.replay import Batch
from algorithms.hierarchical import HierarchicalPPO
from algorithms.registry import get_algorithm
from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from benchmark.check.settings import SMALL_CONFIGS, TINY_SKILL_MODELS
from benchmark.context import RunContext
from benchmark.datasets.families import DataFamily
from benchmark.datasets.format import Demonstrations
from benchmark.store import RunFolder

# ---- a small suite and its run folders ---------------------------------------------------

SMALL_SAC = {
    "learning_starts": 200,
    "batch_size": 32,
    "hidden_sizes": [32, 32],
    "log_interval": 50,
}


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


def eval_table(folder: Path) -> list[str]:
    """evals.csv without its wall_time column (the only column that measures the machine)."""
    lines = (folder / "evals.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name != "wall_time"]
    return [",".join(line.split(",")[i] for i in keep) for line in lines]


def episode_table(folder: Path) -> str:
    """episodes.csv as text (it has no column that measures the machine)."""
    return (folder / "episodes.csv").read_text()


def run_folders(results: Path) -> list[Path]:
    """A results folder's run folders (those with a config.yaml: not `skills/`, the suite
    history or anything else beside them), sorted by name."""
    return sorted(p for p in results.iterdir() if (p / "config.yaml").is_file())


def only_run(results: Path) -> Path:
    """The one run folder of a results folder."""
    [folder] = run_folders(results)
    return folder


def checkpoint_step(folder: Path) -> int:
    """The step of a run folder's checkpoint (0 while it has none or it is being written)."""
    try:
        header = RunFolder(folder).checkpoint.open("rb").readline()
        return int(json.loads(header)["step"])
    except (OSError, ValueError, KeyError):
        return 0


# ---- an algorithm that acts at random ----------------------------------------------------


class RandomActingAlgorithm(Algorithm):
    """Acts uniformly at random, evaluates the zero action and holds no state. Subclasses set
    `config_class`, may act otherwise in `train_action` and may add work after each env step in
    `on_step`."""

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


# ---- a toy env ---------------------------------------------------------------------------

OBS_DIM, ACT_DIM = 6, 3


class ToyEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reward 1 per step; terminates with probability 0.08 per step, truncates at 23 steps (not a
    multiple of the tests' skill length H = 10), and records the global step at which each
    episode started."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

    def __init__(self) -> None:
        self.total_steps = 0
        self.t = 0
        self.episode_starts: list[int] = []
        self.episode_lengths: list[int] = []

    def _obs(self) -> np.ndarray:
        return self.np_random.normal(size=OBS_DIM).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if self.episode_starts:
            self.episode_lengths.append(self.t)
        self.episode_starts.append(self.total_steps)
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        assert self.action_space.contains(np.asarray(action, dtype=np.float32))
        self.total_steps += 1
        self.t += 1
        terminated = bool(self.np_random.random() < 0.08)
        return self._obs(), 1.0, terminated, self.t >= 23, {}


# ---- the on-policy hierarchical family, tiny ---------------------------------------------

TINY_RESKILL_SKILLS: dict[str, Any] = dict(TINY_SKILL_MODELS["reskill"])
"""The tiny ReSkill skill model `benchmark check` uses: one home, so that a test session's
artifact store builds it once for the tests and the checks."""
TINY_HIERARCHICAL: dict[str, Any] = {
    "skills": {"preset": "reskill", "overrides": TINY_RESKILL_SKILLS},
    **SMALL_CONFIGS["reskill"],
}
"""A config of ReSkill, DSR, DirectRefinement or NoRefinement that trains in moments."""


def untrained_reskill_skills(seed: int = 0) -> SkillModel:
    """A tiny untrained skill model with ReSkill's flow prior, for `ToyEnv`."""
    torch.manual_seed(seed)
    model = SkillModel(OBS_DIM, ACT_DIM, resolve_skill_config("reskill", TINY_RESKILL_SKILLS))
    return model.eval()


def make_hierarchical(name: str, seed: int = 0, **changes: Any) -> HierarchicalPPO:
    """The registered hierarchical algorithm `name` with `TINY_HIERARCHICAL` (and `changes`) for
    `ToyEnv`, on an untrained tiny skill model."""
    entry = get_algorithm(name)
    config = entry.make_config({**TINY_HIERARCHICAL, **changes})
    env = ToyEnv()
    algo = entry.cls(
        config,
        env.observation_space,
        env.action_space,
        seed,
        torch.device("cpu"),
        untrained_reskill_skills(),
    )
    assert isinstance(algo, HierarchicalPPO)
    return algo


def train_on_toy(algo: HierarchicalPPO, budget: int) -> tuple[RunContext, ToyEnv]:
    """Train `algo` for `budget` steps of a fresh `ToyEnv`; returns the context and the env."""
    env = ToyEnv()
    ctx = RunContext.standalone(env, seed=0, budget=budget)
    algo.train(ctx)
    return ctx, env


def hierarchical_suite(algorithms: list[str], tasks: list[str], budget: int, interval: int) -> dict:
    """A one-seed suite of the tiny hierarchical `algorithms` on `tasks`."""
    return {
        "name": "hierarchical-test",
        "tasks": tasks,
        "algorithms": {name: TINY_HIERARCHICAL for name in algorithms},
        "seeds": [0],
        "budget": budget,
        "eval": {"interval": interval, "episodes": 1},
    }


def collected_twice(family: DataFamily, episodes: int, seed: int) -> Demonstrations:
    """A family's noisy collection, after checking that a second one gives the same episodes."""
    first = family.collect(episodes, seed, noise=True, workers=1, progress=False)
    again = family.collect(episodes, seed, noise=True, workers=1, progress=False)
    assert len(first.episodes) == len(again.episodes) > 0
    for a, b in zip(first.episodes, again.episodes, strict=True):
        np.testing.assert_array_equal(a.observations, b.observations)
        np.testing.assert_array_equal(a.actions, b.actions)
    return first


# ---- SAC's numerics ----------------------------------------------------------------------

SAC_RTOL, SAC_ATOL = 1e-5, 1e-6
"""How close two float32 computations of one SAC update must be (reordered sums)."""


def random_sac_batch(gen: torch.Generator, n: int, obs_dim: int, action_dim: int) -> Batch:
    """A replay batch of `n` random transitions (actions in [-2, 2], 20% terminal)."""
    return Batch(
        obs=torch.randn(n, obs_dim, generator=gen),
        action=torch.rand(n, action_dim, generator=gen) * 4 - 2,
        reward=torch.randn(n, generator=gen),
        next_obs=torch.randn(n, obs_dim, generator=gen),
        terminated=(torch.rand(n, generator=gen) < 0.2).float(),
    )


def assert_sac_close(actual: torch.Tensor, expected: torch.Tensor, what: str) -> None:
    """`actual` equals `expected` within `SAC_RTOL`/`SAC_ATOL`, the message naming `what`."""
    torch.testing.assert_close(
        actual, expected, rtol=SAC_RTOL, atol=SAC_ATOL, msg=lambda m: f"{what}: {m}"
    )


def load_script(name: str) -> Any:
    """The module of `scripts/<name>.py` (the scripts are not a package), loaded from its file."""
    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
