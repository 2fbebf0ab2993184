"""Training throughput of the on-policy hierarchical algorithms against the env's own rate.

Run with `pytest benchmarks/bench_hierarchical_throughput.py --benchmark-only -q -s` (about
3 minutes).

For `dsr` and `reskill` with their default configs (ReSkill's: an epoch of 3000 high-level steps,
30,000 env steps, then 180 + 180 full-batch iterations per level) and ReSkill's full-size skill
model (untrained: the speed does not depend on the weights) on reskill/slippery_push: env steps
per second of `train` over one whole epoch plus its update (`CHUNKS` × `CHUNK` env steps),
against the same env stepped with uniform random actions for as many steps, in the same process
and one torch thread. The chunks alternate between the two, so that a change of machine load
affects both alike. Target (the issue): the learning overhead costs at most 25% of the env-only
rate, i.e. training runs at ≥ 0.75 of it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
import torch

from algorithms.registry import get_algorithm
from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from benchmark.context import RunContext
from benchmark.tasks import get_task

TASK = "reskill/slippery_push"
CHUNK = 8_000
CHUNKS = 4
"""32,000 env steps: the first epoch (30,000 env steps of 3000 skills) and its update."""
TARGET_RATIO = 0.75


class _EnvOnly:
    def __init__(self) -> None:
        self.env = get_task(TASK).make_env()
        self.env.reset(seed=0)
        self.rng = np.random.default_rng(0)
        self.shape = self.env.action_space.shape

    def run(self, steps: int) -> float:
        actions = self.rng.uniform(-1.0, 1.0, (steps, *self.shape)).astype(np.float32)
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = self.env.step(action)
            if terminated or truncated:
                self.env.reset()
        return time.perf_counter() - start


class _Training:
    def __init__(self, name: str) -> None:
        env = get_task(TASK).make_env()
        obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
        torch.manual_seed(0)
        skills = SkillModel(obs_dim, act_dim, resolve_skill_config("reskill")).eval()
        entry = get_algorithm(name)
        self.algo = entry.cls(
            entry.make_config({}, TASK),
            env.observation_space,
            env.action_space,
            0,
            torch.device("cpu"),
            skills=skills,
        )
        self.ctx = RunContext.standalone(env, seed=0, budget=0)
        # Time the epoch-end update apart from acting, to report what each costs.
        self.update_seconds = 0.0
        update = self.algo.update

        def timed_update(ctx: Any) -> None:
            start = time.perf_counter()
            update(ctx)
            self.update_seconds += time.perf_counter() - start

        self.algo.update = timed_update  # type: ignore[method-assign]

    def run(self, steps: int) -> float:
        self.ctx.env.budget += steps
        start = time.perf_counter()
        self.algo.train(self.ctx)
        return time.perf_counter() - start


@pytest.mark.parametrize("name", ["dsr", "reskill"])
@pytest.mark.usefixtures("one_torch_thread")
def test_training_throughput_vs_env_rate(benchmark: Any, name: str) -> None:
    env_only, training = _EnvOnly(), _Training(name)
    env_times: list[float] = []
    train_times: list[float] = []

    def env_round() -> None:
        env_times.append(env_only.run(CHUNK))

    def train_round() -> None:
        train_times.append(training.run(CHUNK))

    benchmark.pedantic(train_round, setup=env_round, rounds=CHUNKS, iterations=1)
    assert training.algo.epochs_done == 1  # the measured steps include one whole epoch's update
    env_rate = CHUNK * CHUNKS / sum(env_times)
    train_rate = CHUNK * CHUNKS / sum(train_times)
    ratio = train_rate / env_rate
    # Per env step: the env, the update, and the rest of training (acting: networks, sampling,
    # bookkeeping); the ratio could reach at most `ceiling` if acting cost nothing beyond the env.
    steps = CHUNK * CHUNKS
    env_ms, update_ms = 1e3 * sum(env_times) / steps, 1e3 * training.update_seconds / steps
    acting_ms = 1e3 * sum(train_times) / steps - env_ms - update_ms
    ceiling = env_ms / (env_ms + update_ms)
    benchmark.extra_info.update(
        {
            "env_steps_per_s": env_rate,
            "train_steps_per_s": train_rate,
            "ratio": ratio,
            "update_ms_per_step": update_ms,
            "acting_overhead_ms_per_step": acting_ms,
            "ceiling_with_free_acting": ceiling,
        }
    )
    print(
        f"\n{name} on {TASK}: training {train_rate:.0f} env steps/s, env alone {env_rate:.0f}, "
        f"ratio {ratio:.3f} (target >= {TARGET_RATIO}); per env step: env {env_ms:.3f} ms, "
        f"update {update_ms:.3f} ms, acting beyond the env {acting_ms:.3f} ms (ceiling with free "
        f"acting {ceiling:.3f}); per chunk: train {[round(t, 1) for t in train_times]} s, "
        f"env {[round(t, 1) for t in env_times]} s"
    )
    assert ratio >= TARGET_RATIO
