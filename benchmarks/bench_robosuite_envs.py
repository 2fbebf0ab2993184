"""Env steps per second of each robosuite task: our adapter against the robosuite env it wraps, and
both against the physics limit of the same model, measured in the same run.

Three timings per task, interleaved episode by episode on the same random actions in [-1, 1]:
- **adapter**: `benchmark.tasks.robosuite.tasks.RobosuiteEnv.step` (the gymnasium env the harness
  sees: clipping, robosuite's step as `benchmark.tasks.robosuite.substeps.FastStep` takes it, the
  observation vector, `_check_success`);
- **robosuite**: the same configured robosuite env's own `step` (no renderer, no cameras, unused
  observables off, soft resets): the same simulation bit for bit, through robosuite's objects at
  every substep;
- **physics**: bare `mujoco.mj_step` on the env's own model and data, replaying the actuator inputs
  robosuite's controller wrote before each physics substep (recorded on an untimed pass through the
  env), from the same reset state: the same simulation without robosuite's controller, observables
  and bookkeeping.
Also, for context, robosuite as `robosuite.make` builds it by default (all observables on, hard
resets) against the same physics. Ratios go to `benchmark.extra_info`; targets: adapter / robosuite
≥ 0.9, adapter / physics ≥ 0.4 (robosuite's own overhead, reported, not asserted: it is
robosuite's code).

    pytest benchmarks/bench_robosuite_envs.py --benchmark-only -s
    python benchmarks/bench_robosuite_envs.py      # every task, one table
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np
import pytest

from benchmark.tasks.robosuite.tasks import ROBOSUITE_TASKS, RobosuiteEnv

ADAPTER_TARGET = 0.9
PHYSICS_TARGET = 0.4
EPISODES = 3
STEPS = 60
"""Policy steps timed per episode (robosuite's horizon is far longer; the rate is steady)."""


def _actions(episodes: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (episodes, STEPS, 7))


def _record_ctrl(sim_env: Any, reset: Any, actions: np.ndarray) -> list[np.ndarray]:
    """Per episode, the actuator inputs in force at every physics substep ([steps*substeps, nu])."""
    # robosuite's "lite physics" (its default) splits each substep into step1, controller, step2
    name = "step2" if sim_env.lite_physics else "step"
    out = []
    for ep, episode in enumerate(actions):
        reset(ep)
        sim = sim_env.sim  # after the reset: a hard reset builds a new one
        original = getattr(sim, name)
        recorded: list[np.ndarray] = []

        def recording_step(*args: Any, **kwargs: Any) -> None:
            recorded.append(np.array(sim.data.ctrl))  # noqa: B023 (used before the loop moves on)
            original(*args, **kwargs)  # noqa: B023

        setattr(sim, name, recording_step)
        try:
            for action in episode:
                sim_env.step(action)
        finally:
            delattr(sim, name)  # back to the class's method
        out.append(np.array(recorded))
    return out


def _time_env(reset: Any, step: Any, episode: np.ndarray, ep: int) -> float:
    reset(ep)
    start = time.perf_counter()
    for action in episode:
        step(action)
    return time.perf_counter() - start


def _time_physics(sim_env: Any, reset: Any, ctrl: np.ndarray, ep: int) -> float:
    reset(ep)
    model, data = sim_env.sim.model._model, sim_env.sim.data._data
    step, inputs = mujoco.mj_step, data.ctrl
    start = time.perf_counter()
    for c in ctrl:
        inputs[:] = c
        step(model, data)
    return time.perf_counter() - start


def measure(env_name: str, episodes: int = EPISODES) -> dict[str, float]:
    """Steps per second of the adapter, its robosuite env, default robosuite and the physics."""
    import robosuite

    task = ROBOSUITE_TASKS[env_name]
    adapter = RobosuiteEnv(env_name, task.objects, task.horizon)
    sim_env = adapter.sim_env
    default = robosuite.make(
        env_name, robots="Panda", has_renderer=False, has_offscreen_renderer=False,
        use_camera_obs=False, control_freq=sim_env.control_freq, ignore_done=True, seed=0,
    )  # fmt: skip

    def reset_adapter(ep: int) -> None:
        adapter.reset(seed=ep)

    def reset_default(ep: int) -> None:
        default.rng.bit_generator.state = np.random.default_rng(ep).bit_generator.state
        default.reset()

    actions = _actions(episodes)
    reset_adapter(0)
    reset_default(0)  # warm-up: numba compiles robosuite's controller on first use
    ctrl = _record_ctrl(sim_env, reset_adapter, actions)
    default_ctrl = _record_ctrl(default, reset_default, actions)
    seconds = dict.fromkeys(("adapter", "robosuite", "default", "physics", "default_physics"), 0.0)
    for ep, episode in enumerate(actions):
        seconds["adapter"] += _time_env(reset_adapter, adapter.step, episode, ep)
        seconds["robosuite"] += _time_env(reset_adapter, sim_env.step, episode, ep)
        seconds["default"] += _time_env(reset_default, default.step, episode, ep)
        seconds["physics"] += _time_physics(sim_env, reset_adapter, ctrl[ep], ep)
        seconds["default_physics"] += _time_physics(default, reset_default, default_ctrl[ep], ep)
    steps = episodes * STEPS
    rate = {k: steps / v for k, v in seconds.items()}
    return {
        **{f"{k}_steps_per_s": v for k, v in rate.items()},
        "adapter_over_robosuite": rate["adapter"] / rate["robosuite"],
        "adapter_over_physics": rate["adapter"] / rate["physics"],
        "default_over_physics": rate["default"] / rate["default_physics"],
    }


def _line(env_name: str, r: dict[str, float]) -> str:
    return (
        f"{env_name:18s} adapter {r['adapter_steps_per_s']:5.0f}/s  robosuite "
        f"{r['robosuite_steps_per_s']:5.0f}/s  physics {r['physics_steps_per_s']:6.0f}/s  "
        f"adapter/robosuite {r['adapter_over_robosuite']:.3f}  adapter/physics "
        f"{r['adapter_over_physics']:.3f}  (robosuite's defaults: "
        f"{r['default_steps_per_s']:4.0f}/s, {r['default_over_physics']:.3f} of physics)"
    )


@pytest.mark.parametrize("env_name", sorted(ROBOSUITE_TASKS))
def test_robosuite_env_speed(benchmark: Any, env_name: str) -> None:
    pytest.importorskip("robosuite")
    result = benchmark.pedantic(measure, args=(env_name,), rounds=1, iterations=1)
    benchmark.extra_info.update(result)
    print("\n" + _line(env_name, result))
    assert result["adapter_over_robosuite"] >= ADAPTER_TARGET, result


def main() -> None:
    for env_name in ROBOSUITE_TASKS:
        print(_line(env_name, measure(env_name)), flush=True)


if __name__ == "__main__":
    main()
