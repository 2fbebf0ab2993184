"""Env steps per second of each ReSkill task against the physics limit of its own model.

The physics limit is the bare `mujoco.mj_step(model, data, nstep=n_substeps)` on the env's own model
and data, driven through the same motion as the env: each episode is first run through the env
(random actions in [-1, 1], untimed) while the inputs it gave the simulator are recorded after every
step (`mocap_pos`, `mocap_quat`, `ctrl`: mj_step never changes them, so after a step they still
hold what that step used); then, interleaved episode by episode, the env is timed on the same
actions (its whole `step`: action processing, physics, observation, reward) and the bare loop is
timed replaying the recorded inputs from the same reset state (only the `mj_step` calls are timed,
so the copies that feed the inputs count against neither side). The replay makes the same contacts
as the env (it reproduces its states, except where an env edits the state after physics, as the
blocked gripper does), so both sides do the same physics work. gymnasium-robotics' `FetchPush-v4`
(made by `gymnasium.make`, with its wrappers) is measured the same way against its own model in
the same run. Ratios go to `benchmark.extra_info`; the target is 0.85 for each ReSkill task.

    pytest benchmarks/bench_reskill_envs.py --benchmark-only -s
    python benchmarks/bench_reskill_envs.py      # all tasks and FetchPush-v4, one table
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import pytest

TARGET = 0.85
EPISODES = 6
ROUNDS = 2
"""Each episode is timed ROUNDS times on each side, alternating env and physics."""


def _record(
    reset: Callable[[int], Any],
    env_step: Callable[[np.ndarray], Any],
    data: Any,
    actions: np.ndarray,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per episode, the (mocap_pos, mocap_quat, ctrl) the env fed the simulator at each step."""
    out = []
    for ep, episode in enumerate(actions):
        reset(ep)
        pos, quat, ctrl = [], [], []
        for a in episode:
            env_step(a)
            pos.append(data.mocap_pos.copy())
            quat.append(data.mocap_quat.copy())
            ctrl.append(data.ctrl.copy())
        out.append((np.array(pos), np.array(quat), np.array(ctrl)))
    return out


def _interleaved(
    reset: Callable[[int], Any],
    env_step: Callable[[np.ndarray], Any],
    model: Any,
    data: Any,
    n_substeps: int,
    actions: np.ndarray,
) -> tuple[float, float]:
    inputs = _record(reset, env_step, data, actions)
    env_time = phys_time = 0.0
    steps = 0
    clock = time.perf_counter
    step = mujoco.mj_step
    for _ in range(ROUNDS):
        for ep, episode in enumerate(actions):
            reset(ep)
            t = clock()
            for a in episode:
                env_step(a)
            env_time += clock() - t
            reset(ep)
            mpos, mquat, ctrl = data.mocap_pos, data.mocap_quat, data.ctrl
            for p, q, c in zip(*inputs[ep], strict=True):
                mpos[:] = p
                mquat[:] = q
                ctrl[:] = c
                t = clock()
                step(model, data, nstep=n_substeps)
                phys_time += clock() - t
            steps += len(episode)
    return steps / env_time, steps / phys_time


def _result(env_sps: float, phys_sps: float) -> dict[str, float]:
    return {
        "env_steps_per_s": env_sps,
        "physics_steps_per_s": phys_sps,
        "ratio": env_sps / phys_sps,
    }


def _actions(episodes: int, horizon: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (episodes, horizon, 4)).astype(np.float32)


def measure_reskill(name: str, episodes: int = EPISODES) -> dict[str, float]:
    from benchmark.tasks.reskill.tasks import TASK_CLASSES

    env = TASK_CLASSES[name]()
    env.reset(seed=0)  # warm up
    sps = _interleaved(
        lambda ep: env.reset(seed=ep),
        env.step,
        env.model,
        env.data,
        env.n_substeps,
        _actions(episodes, env.horizon),
    )
    return _result(*sps)


def measure_fetch_push(episodes: int = EPISODES) -> dict[str, float]:
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make("FetchPush-v4")
    inner = env.unwrapped
    env.reset(seed=0)
    sps = _interleaved(
        lambda ep: env.reset(seed=ep),
        env.step,
        inner.model,
        inner.data,
        inner.n_substeps,
        _actions(episodes, 50),
    )
    return _result(*sps)


_RESKILL = [
    "reskill/table_cleanup",
    "reskill/slippery_push",
    "reskill/pyramid_stack",
    "reskill/complex_hook",
]


@pytest.mark.parametrize("name", _RESKILL)
def test_reskill_env_speed(benchmark: Any, name: str) -> None:
    pytest.importorskip("gymnasium_robotics")
    result = benchmark.pedantic(measure_reskill, args=(name,), rounds=1, iterations=1)
    baseline = measure_fetch_push()
    benchmark.extra_info.update({f"{name}/{k}": v for k, v in result.items()})
    benchmark.extra_info.update({f"FetchPush-v4/{k}": v for k, v in baseline.items()})
    print(
        f"\n{name}: ratio {result['ratio']:.3f} ({result['env_steps_per_s']:.0f} env steps/s vs "
        f"{result['physics_steps_per_s']:.0f}); FetchPush-v4 ratio {baseline['ratio']:.3f}"
    )
    assert result["ratio"] >= TARGET, result


def main() -> None:
    rows = [(name, measure_reskill(name)) for name in _RESKILL]
    rows.append(("FetchPush-v4", measure_fetch_push()))
    for name, r in rows:
        print(
            f"{name:24s} ratio {r['ratio']:.3f}  env {r['env_steps_per_s']:7.0f}/s  "
            f"physics {r['physics_steps_per_s']:7.0f}/s"
        )


if __name__ == "__main__":
    main()
