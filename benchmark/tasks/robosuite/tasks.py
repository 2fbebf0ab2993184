"""The `robosuite/<Env>` family: robosuite 1.5.2 manipulation tasks on the Panda arm.

What the env is, and why it is not robosuite's own `GymWrapper`:

- **Robot and controller**: the Panda with robosuite's default composite controller for it
  ("BASIC": an operational-space controller, OSC_POSE, for the arm and the gripper's own), at
  robosuite's default 20 Hz. The action is robosuite's 7-d vector in [-1, 1]: end-effector
  position and axis-angle rotation deltas, then the gripper (−1 open, +1 closed).
- **Observation**: a fixed float64 vector, the same for every run. The proprioceptive part
  (`PROPRIO_KEYS`, 32 numbers: joint cosines, sines and velocities, end-effector position and
  quaternion, gripper joint positions and velocities), then `OBJECT_SLOTS` object slots of
  `SLOT_DIM` numbers each: an object's position, its quaternion (robosuite's xyzw) and its
  position relative to the end effector, for the task's objects in `RobosuiteTask.objects` order;
  slots beyond the task's objects are zero. 72 numbers for every task, so that one skill model
  (learned on the "robosuite" data family's scene, `benchmark.tasks.robosuite.data`) serves them
  all. No cameras. The observables the vector does not use (joint positions, accelerations, the
  site quaternion) are switched off, so robosuite does not compute them at every physics
  substep.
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
- **The step** is robosuite's, with the arm's OSC torques of a policy step's in-between physics
  substeps computed without robosuite's per-substep bookkeeping (`substeps.FastStep`): the same
  simulation bit for bit, ~1.8x the step rate on Lift and Stack.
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

from benchmark.requirements import Requirement
from benchmark.tasks import register_task
from benchmark.tasks.base import Score, TaskSpec

__all__ = [
    "FAMILY",
    "OBJECT_SLOTS",
    "OBS_DIM",
    "PROPRIO_DIM",
    "PROPRIO_KEYS",
    "ROBOSUITE",
    "ROBOSUITE_TASKS",
    "RobosuiteEnv",
    "make_robosuite_env",
]

FAMILY = "robosuite"
TASK_VERSION = "2"
"""2: the object slots (version 1 appended robosuite's own `object-state`, 10 to 56 numbers)."""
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
OBJECT_SLOTS = 4
"""Object slots in every observation (PickPlace has four objects; fewer leave slots at zero)."""
SLOT_DIM = 10
"""Per object: position (3), quaternion (4), position minus the end effector's (3)."""
OBS_DIM = PROPRIO_DIM + OBJECT_SLOTS * SLOT_DIM
DATA_FAMILY = "robosuite"
"""The data family (`benchmark.tasks.robosuite.data`) whose skills every robosuite task uses."""
ROBOSUITE = Requirement("robosuite", "pip install --no-deps robosuite==1.5.2")
"""robosuite is an install step of its own (without its dependencies: docs/dependencies.md)."""


@dataclass(frozen=True)
class RobosuiteTask:
    """One registered robosuite task."""

    env_name: str
    """robosuite's environment name (`robosuite.make(env_name, ...)`)."""
    horizon: int
    """Policy steps per episode."""
    what: str
    """One line for `benchmark list`."""
    objects: tuple[str, ...]
    """robosuite's names of the objects the observation's slots hold, in slot order."""


ROBOSUITE_TASKS = {
    task.env_name: task
    for task in (
        RobosuiteTask("Lift", 500, "lift the cube 4 cm above the table", ("cube",)),
        RobosuiteTask("Stack", 500, "place the red cube on the green one", ("cubeA", "cubeB")),
        RobosuiteTask("PickPlaceCan", 500, "move the can into its bin compartment", ("Can",)),
        RobosuiteTask("NutAssemblySquare", 500, "fit the square nut onto its peg", ("SquareNut",)),
        RobosuiteTask(
            "PickPlace",
            1000,
            "move all four objects (milk, bread, cereal, can) into their bins",
            ("Milk", "Bread", "Cereal", "Can"),
        ),
    )
}
"""The tasks, by robosuite name. Horizons: robosuite's benchmarking horizon of 500 policy steps
(25 s at 20 Hz); twice that for the four-object PickPlace."""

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
            f"the robosuite tasks need robosuite: `{ROBOSUITE.install}` "
            f"(without its dependencies: see docs/dependencies.md); import failed: {error}"
        ) from error
    finally:
        logging.disable(logging.NOTSET)
    robosuite_logger = logging.getLogger("robosuite_logs")
    robosuite_logger.setLevel(logging.ERROR)
    for handler in robosuite_logger.handlers:
        handler.setLevel(logging.ERROR)
    return robosuite


TABLE_TOP = (0.0, 0.0, 0.8)
"""The centre of the table's top in Lift's and Stack's scenes (robosuite's `table_offset`)."""


@dataclass(frozen=True)
class Placement:
    """A uniform placement of a scene's objects on the table at every reset, each at a random
    yaw (robosuite's `UniformRandomSampler`), in place of the env's own narrower one."""

    x_range: tuple[float, float]
    """Range of the objects' x about the table's centre (m)."""
    y_range: tuple[float, float]
    """Range of the objects' y about the table's centre (m)."""
    table_top: tuple[float, float, float] = TABLE_TOP
    """The centre of the env's table top (robosuite's `table_offset`: NutAssembly's is 2 cm
    higher than Lift's and Stack's)."""


class RobosuiteEnv(gym.Env[Obs, Act]):
    """A robosuite environment as a gymnasium env with the benchmark's contract (see module).

    Args:
        env_name: robosuite's environment (`robosuite.make(env_name, ...)`).
        objects: robosuite's names of the objects the observation's slots hold, in order.
        horizon: policy steps per episode.
        seed: seed of the env's generator until the first `reset(seed=...)`.
        placement: where objects go at a reset, if not where `env_name` puts them.
    """

    def __init__(
        self,
        env_name: str,
        objects: tuple[str, ...],
        horizon: int,
        seed: int = 0,
        placement: Placement | None = None,
    ) -> None:
        if len(objects) > OBJECT_SLOTS:
            raise ValueError(f"{env_name}: {len(objects)} objects, but {OBJECT_SLOTS} slots")
        robosuite = _quiet_robosuite_import()
        self.env_name, self.objects = env_name, objects
        extra: dict[str, Any] = {}
        if placement is not None:
            from robosuite.utils.placement_samplers import UniformRandomSampler

            extra["placement_initializer"] = UniformRandomSampler(
                name="ObjectSampler",
                x_range=list(placement.x_range),
                y_range=list(placement.y_range),
                rotation=None,  # a random yaw
                ensure_object_boundary_in_range=False,
                ensure_valid_placement=True,
                reference_pos=np.array(placement.table_top),
                z_offset=0.01,
            )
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
            horizon=horizon,
            ignore_done=True,
            hard_reset=False,
            seed=seed,
            **extra,
        )
        if placement is not None:  # draw placements from the env's own (re-seeded) generator
            self.sim_env.placement_initializer.rng = self.sim_env.rng
        for name in UNUSED_OBSERVABLES:
            self.sim_env.modify_observable(name, "enabled", False)
        from benchmark.tasks.robosuite.substeps import FastStep, unsupported

        # robosuite's own step where FastStep does not reproduce it bit for bit (substeps.py)
        self._step = self.sim_env.step if unsupported(self.sim_env) else FastStep(self.sim_env)
        low, high = self.sim_env.action_spec
        self.action_space = Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.observation_space = Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)

    def _vector(self, observations: dict[str, Any]) -> Obs:
        vector = np.zeros(OBS_DIM)
        vector[:PROPRIO_DIM] = np.concatenate([observations[key] for key in PROPRIO_KEYS])
        eef = np.asarray(observations["robot0_eef_pos"], dtype=np.float64)
        for i, name in enumerate(self.objects):
            pos = np.asarray(observations[f"{name}_pos"], dtype=np.float64)
            start = PROPRIO_DIM + i * SLOT_DIM
            vector[start : start + SLOT_DIM] = np.concatenate(
                [pos, observations[f"{name}_quat"], pos - eef]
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
        observations, reward, _, _ = self._step(clipped)
        success = float(self.sim_env._check_success())
        return self._vector(observations), float(reward), False, False, {"success": success}

    def close(self) -> None:
        self.sim_env.close()


def make_robosuite_env(env_name: str) -> gym.Env[Obs, Act]:
    """A fresh env for robosuite task `env_name` (e.g. 'Lift'), keeping the benchmark's contract."""
    if env_name not in ROBOSUITE_TASKS:
        raise ValueError(
            f"{env_name!r} is not a registered robosuite task; known: {sorted(ROBOSUITE_TASKS)}"
        )
    task = ROBOSUITE_TASKS[env_name]
    env: gym.Env[Obs, Act] = RobosuiteEnv(env_name, task.objects, task.horizon)
    return gym.wrappers.TimeLimit(env, max_episode_steps=task.horizon)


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
            f"7-d action in [-1, 1], {OBS_DIM}-d state observation (no cameras), sparse reward, "
            f"success from _check_success"
        ),
        version=TASK_VERSION,
        data_family=DATA_FAMILY,
        requires=(ROBOSUITE,),
    )


for _task in ROBOSUITE_TASKS.values():
    register_task(_spec(_task))
