"""The `robosuite/<Env>` family: robosuite 1.5.2 manipulation tasks on the Panda arm.

What the env is, and why it is not robosuite's own `GymWrapper`:

- **Robot and controller**: the Panda with robosuite's default composite controller for it
  ("BASIC": an operational-space controller, OSC_POSE, for the arm and the gripper's own), at
  robosuite's default 20 Hz. The action is robosuite's 7-d vector in [-1, 1]: end-effector
  position and axis-angle rotation deltas, then the gripper (−1 open, +1 closed).
- **Observation**: a fixed float64 vector, the same for every run. The proprioceptive part
  (`PROPRIO_KEYS`, 32 numbers: joint cosines, sines and velocities, end-effector position and
  quaternion, gripper joint positions and velocities), then robosuite's `object-state` of the task
  (object positions, orientations and their offsets to the gripper, in robosuite's own order; its
  length per task is in `OBJECT_STATE_DIMS`). No cameras. The observables the vector does not use
  (joint positions, accelerations, the site quaternion) are switched off, so robosuite does not
  compute them at every physics substep.
- **Episodes end by time only**: `terminated` is always False; step `horizon` is `truncated`.
  robosuite's `GymWrapper` reports the horizon as `terminated`, which would make a learner treat
  a time limit as a terminal state. robosuite runs with `ignore_done=True` and the gymnasium
  `TimeLimit` counts the steps.
- **Seeding**: every random draw of a robosuite reset (object placement, the robot's initial joint
  noise, PickPlace's object choice) comes from the env's own generator `env.rng`, which
  `suite.make(seed=...)` creates. `reset(seed=s)` re-seeds that generator in place (the placement
  samplers hold a reference to it), so `s` alone fixes the initial state, on the same env or a
  fresh one. robosuite's `GymWrapper.reset(seed=)` seeds the global `np.random` instead, which
  robosuite no longer draws from.
- **Soft resets** (`hard_reset=False`): a reset rewinds the loaded simulation instead of rebuilding
  the model from XML; the scene is the same, so the reset is cheaper and equally deterministic.
- **Reward and success**: robosuite's sparse reward (1 per step while the task is solved, scale
  1.0) and `info["success"]` from the env's own `_check_success()`. Scores are success rates.

robosuite is installed without its declared dependencies (`pip install --no-deps robosuite==1.5.2`;
its `mink` pin forces numpy below 2, see docs/dependencies.md); its import-time needs are the
project's own dependencies. Registering these tasks does not import robosuite: the first env does.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.spaces import Box

from benchmark.tasks import register_task
from benchmark.tasks.base import Score, TaskSpec

__all__ = [
    "FAMILY",
    "OBJECT_STATE_DIMS",
    "PROPRIO_DIM",
    "PROPRIO_KEYS",
    "ROBOSUITE_TASKS",
    "RobosuiteEnv",
    "make_robosuite_env",
]

FAMILY = "robosuite"
TASK_VERSION = "1"
CONTROL_FREQ = 20
"""Policy steps per simulated second (robosuite's default)."""
PROPRIO_KEYS = (
    "robot0_joint_pos_cos",
    "robot0_joint_pos_sin",
    "robot0_joint_vel",
    "robot0_eef_pos",
    "robot0_eef_quat",
    "robot0_gripper_qpos",
    "robot0_gripper_qvel",
)
"""The proprioceptive observables, in the order they enter the observation (7+7+7+3+4+2+2)."""
UNUSED_OBSERVABLES = ("robot0_joint_pos", "robot0_joint_acc", "robot0_eef_quat_site")
"""Robot observables robosuite computes by default that the observation does not use."""
PROPRIO_DIM = 32


@dataclass(frozen=True)
class RobosuiteTask:
    """One registered robosuite task."""

    env_name: str
    """robosuite's environment name (`robosuite.make(env_name, ...)`)."""
    horizon: int
    """Policy steps per episode."""
    what: str
    """One line for `benchmark list`."""


ROBOSUITE_TASKS = {
    task.env_name: task
    for task in (
        RobosuiteTask("Lift", 500, "lift the cube 4 cm above the table"),
        RobosuiteTask("Stack", 500, "place the red cube on the green one"),
        RobosuiteTask("PickPlaceCan", 500, "move the can into its bin compartment"),
        RobosuiteTask("NutAssemblySquare", 500, "fit the square nut onto its peg"),
        RobosuiteTask(
            "PickPlace", 1000, "move all four objects (milk, bread, cereal, can) into their bins"
        ),
    )
}
"""The tasks, by robosuite name. Horizons: robosuite's benchmarking horizon of 500 policy steps
(25 s at 20 Hz); twice that for the four-object PickPlace."""

OBJECT_STATE_DIMS = {
    "Lift": 10,
    "Stack": 23,
    "PickPlaceCan": 14,
    "NutAssemblySquare": 14,
    "PickPlace": 56,
}
"""Length of each task's `object-state` (checked against robosuite when an env is built)."""

Obs = npt.NDArray[np.float64]
Act = npt.NDArray[np.float32]


def _quiet_robosuite_import() -> Any:
    """Import robosuite with its notices muted: at import it warns about a missing private macro
    file, optional robot models and mink's whole-body IK (none of which these tasks use), and at
    every `make` it logs the controller file it loads."""
    logging.disable(logging.WARNING)  # robosuite's logger sets its own levels while importing
    try:
        import robosuite
    except ImportError as error:
        raise ImportError(
            f"the robosuite tasks need robosuite: `pip install --no-deps robosuite==1.5.2` "
            f"(without its dependencies: see docs/dependencies.md); import failed: {error}"
        ) from error
    finally:
        logging.disable(logging.NOTSET)
    robosuite_logger = logging.getLogger("robosuite_logs")
    robosuite_logger.setLevel(logging.ERROR)
    for handler in robosuite_logger.handlers:
        handler.setLevel(logging.ERROR)
    return robosuite


class RobosuiteEnv(gym.Env[Obs, Act]):
    """A robosuite environment as a gymnasium env with the benchmark's contract (see module)."""

    def __init__(self, env_name: str, seed: int = 0) -> None:
        if env_name not in ROBOSUITE_TASKS:
            raise ValueError(
                f"{env_name!r} is not a registered robosuite task; known: {sorted(ROBOSUITE_TASKS)}"
            )
        robosuite = _quiet_robosuite_import()
        self.env_name = env_name
        self.sim_env: Any = robosuite.make(
            env_name,
            robots="Panda",
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            use_object_obs=True,
            reward_shaping=False,
            reward_scale=1.0,
            control_freq=CONTROL_FREQ,
            horizon=ROBOSUITE_TASKS[env_name].horizon,
            ignore_done=True,
            hard_reset=False,
            seed=seed,
        )
        for name in UNUSED_OBSERVABLES:
            self.sim_env.modify_observable(name, "enabled", False)
        low, high = self.sim_env.action_spec
        self.action_space = Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        dim = PROPRIO_DIM + OBJECT_STATE_DIMS[env_name]
        self.observation_space = Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64)

    def _vector(self, observations: dict[str, Any]) -> Obs:
        parts = [np.asarray(observations[key], dtype=np.float64) for key in PROPRIO_KEYS]
        parts.append(np.asarray(observations["object-state"], dtype=np.float64))
        vector = np.concatenate(parts)
        if vector.shape != self.observation_space.shape:
            raise RuntimeError(
                f"robosuite {self.env_name}: observation has {vector.shape[0]} numbers, expected "
                f"{self.observation_space.shape}; robosuite's observables changed"
            )
        return vector

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            # In place: robosuite's placement samplers hold this same generator object.
            self.sim_env.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        observations = self.sim_env.reset()
        return self._vector(observations), {"success": 0.0}

    def step(self, action: Act) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        clipped = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        observations, reward, _, _ = self.sim_env.step(clipped)
        success = float(self.sim_env._check_success())
        return self._vector(observations), float(reward), False, False, {"success": success}

    def close(self) -> None:
        self.sim_env.close()


def make_robosuite_env(env_name: str) -> gym.Env[Obs, Act]:
    """A fresh env for robosuite task `env_name` (e.g. 'Lift'), keeping the benchmark's contract."""
    env: gym.Env[Obs, Act] = RobosuiteEnv(env_name)
    return gym.wrappers.TimeLimit(env, max_episode_steps=ROBOSUITE_TASKS[env_name].horizon)


_SCORE = Score(
    kind="success",
    low=0.0,
    high=1.0,
    source="success rate from robosuite's own _check_success (0 for a policy that never succeeds)",
)


def _spec(task: RobosuiteTask) -> TaskSpec:
    return TaskSpec(
        name=f"{FAMILY}/{task.env_name}",
        make_env=functools.partial(make_robosuite_env, task.env_name),
        horizon=task.horizon,
        score=_SCORE,
        description=(
            f"robosuite {task.env_name}: {task.what}; Panda, OSC_POSE at {CONTROL_FREQ} Hz, "
            f"7-d action in [-1, 1], {PROPRIO_DIM + OBJECT_STATE_DIMS[task.env_name]}-d state "
            f"observation (no cameras), sparse reward, success from _check_success"
        ),
        version=TASK_VERSION,
    )


for _task in ROBOSUITE_TASKS.values():
    register_task(_spec(_task))
