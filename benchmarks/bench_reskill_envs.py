"""Env steps per second of each ReSkill task against the physics limit of its own model.

The physics limit is `mujoco.mj_step(model, data, nstep=n_substeps)` in a loop on the env's own
model
and data, from the same reset states; env and physics episodes alternate (one episode each, in
turn) so
that a loaded machine slows both alike. gymnasium-robotics' `FetchPush-v4` (made by
`gymnasium.make`,
with its wrappers) is measured the same way against its own model in the same run. Ratios go to
`benchmark.extra_info`; the target is 0.85 for each ReSkill task.

    pytest benchmarks/bench_reskill_envs.py --benchmark-only
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from benchmark.tasks.reskill.tasks import TASK_CLASSES

TARGET = 0.85
EPISODES = 6


def _interleaved(
    reset: Any,
    env_step: Any,
    model: Any,
    data: Any,
    n_substeps: int,
    horizon: int,
    actions: np.ndarray,
) -> tuple[float, float]:
    env_time = phys_time = 0.0
    steps = 0
    for ep in range(len(actions)):
        reset(ep)
        t = time.perf_counter()
        for a in actions[ep]:
            env_step(a)
        env_time += time.perf_counter() - t
        reset(ep)
        t = time.perf_counter()
        for _ in range(horizon):
            mujoco.mj_step(model, data, nstep=n_substeps)
        phys_time += time.perf_counter() - t
        steps += horizon
    return steps / env_time, steps / phys_time


def measure_reskill(name: str, episodes: int = EPISODES) -> dict[str, float]:
    env = TASK_CLASSES[name]()
    horizon = env.horizon
    actions = np.random.default_rng(0).uniform(-1, 1, (episodes, horizon, 4)).astype(np.float32)
    env.reset(seed=0)  # warm up
    env_sps, phys_sps = _interleaved(
        lambda ep: env.reset(seed=ep),
        env.step,
        env.model,
        env.data,
        env.n_substeps,
        horizon,
        actions,
    )
    return {
        "env_steps_per_s": env_sps,
        "physics_steps_per_s": phys_sps,
        "ratio": env_sps / phys_sps,
    }


def measure_fetch_push(episodes: int = EPISODES) -> dict[str, float]:
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make("FetchPush-v4")
    inner = env.unwrapped
    horizon = 50
    actions = np.random.default_rng(0).uniform(-1, 1, (episodes, horizon, 4)).astype(np.float32)
    env.reset(seed=0)
    env_sps, phys_sps = _interleaved(
        lambda ep: env.reset(seed=ep),
        env.step,
        inner.model,
        inner.data,
        inner.n_substeps,
        horizon,
        actions,
    )
    return {
        "env_steps_per_s": env_sps,
        "physics_steps_per_s": phys_sps,
        "ratio": env_sps / phys_sps,
    }


_RESKILL = [
    "reskill/table_cleanup",
    "reskill/slippery_push",
    "reskill/pyramid_stack",
    "reskill/complex_hook",
]


@pytest.mark.parametrize("name", _RESKILL)
def test_reskill_env_speed(benchmark: Any, name: str) -> None:
    result = benchmark.pedantic(measure_reskill, args=(name,), rounds=1, iterations=1)
    baseline = measure_fetch_push()
    benchmark.extra_info.update({f"{name}/{k}": v for k, v in result.items()})
    benchmark.extra_info.update({f"FetchPush-v4/{k}": v for k, v in baseline.items()})
    print(
        f"\n{name}: ratio {result['ratio']:.3f} ({result['env_steps_per_s']:.0f} env steps/s vs "
        f"{result['physics_steps_per_s']:.0f}); FetchPush-v4 ratio {baseline['ratio']:.3f}"
    )
    assert result["ratio"] >= TARGET, result
