"""The "robosuite" data family: scripted table-top manipulation with ReSkill's Perlin action noise.

The scene is robosuite's own table with the Panda (OSC_POSE at 20 Hz, as the tasks), holding one
cube (robosuite's Lift scene) or two (Stack's red and green cubes), placed anywhere in a 24 cm
square at a random yaw at every reset (`CUBE_PLACEMENT`; the tasks place them within ±3 cm and
±8 cm), or the square nut beside its peg (NutAssembly's table and pegs; `NUT_PLACEMENT`, a
20 x 50 cm area where the task's is 0.5 x 11.5 cm). Observations have the tasks' layout
(`benchmark.tasks.robosuite.tasks`: proprioception, then four object slots), so one skill model
serves every robosuite task.

Per episode `i` of a dataset with seed `s`, the generator `episode_rng(s, i)` draws, in order
(`_episode_draws`): the controller (uniformly from `CONTROLLERS`, each a primitive in one scene),
which object it handles, the primitive's target (a lift height; a place point at a distance and
direction from where the cube starts), the env's reset seed, and then ReSkill's Perlin noise on
xyz (none on rotation or the gripper; an OSC_POSE unit is 5 cm, as a Fetch one, so the noise moves
the hand as far as in ReSkill's data). Each step stores the observation (float32) and the action
the env executed (controller + noise, clipped to [-1, 1]); the episode stops at the first step its
goal is reached (`SceneGoalEnv`'s `info["success"]`; an insertion's is robosuite's own
`_check_success`) or after its scene's `max_steps`; episodes of 11 steps
or fewer are dropped (sub-sequence length 10). Same arguments, byte-identical files, whatever the
number of workers.

Not covered: the downstream PickPlace scenes' bins, cylinders and other shapes; skills learned
here carry reach, grasp, lift, carry and place motions over to them, in states the data has not
seen.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, NamedTuple, SupportsFloat

import gymnasium as gym
import numpy as np

from benchmark.datasets.collection import (
    episode_rng,
    record_until_success,
    run_in_chunks,
    scripted_demonstrations,
)
from benchmark.datasets.families import DataFamily, register_data_family
from benchmark.datasets.format import Demonstrations, Episode
from benchmark.tasks.reskill import controllers as reskill_noise
from benchmark.tasks.robosuite import controllers
from benchmark.tasks.robosuite.tasks import (
    DATA_FAMILY,
    OBS_DIM,
    ROBOSUITE,
    TASK_VERSION,
    Placement,
    RobosuiteEnv,
)

COLLECTOR_VERSION = "3"
"""3: the controllers act through an integral hand, centre a carried cube on the way down and
face a cube's sides to grasp it (noisy place, stack and insertion mostly reach their goals);
2: the nut-and-peg scene and its insertion; 1: the cube scenes only."""
DEFAULT_EPISODES = 40_000
"""As ReSkill's block data (and the skill presets' `dataset_episodes`); no paper fixes a number
for this setting."""
SUBSEQ_LEN = 10
ACTION_DIM = 7
CUBE_MAX_STEPS = 150
"""Steps a cube episode may last (7.5 s at 20 Hz; the noiseless controllers need 40-120)."""
INSERT_MAX_STEPS = 250
"""Steps an insertion may last (the noiseless controller needs 110-200)."""
CUBE_PLACEMENT = Placement(x_range=(-0.12, 0.12), y_range=(-0.12, 0.12))
NUT_PLACEMENT = Placement(x_range=(-0.2, 0.0), y_range=(-0.25, 0.25), table_top=(0.0, 0.0, 0.82))
"""Clear of the pegs (x 0.23); wide enough for both nuts, as robosuite places the round one too
(and then takes it off the table)."""


class SceneSetup(NamedTuple):
    """A data-collection scene."""

    env_name: str
    """The robosuite env whose table, fixtures and objects it uses."""
    objects: tuple[str, ...]
    """The objects, in slot order."""
    placement: Placement
    """Where they go at a reset."""
    max_steps: int
    """Steps an episode in it may last."""


SCENES = {
    "one-cube": SceneSetup("Lift", ("cube",), CUBE_PLACEMENT, CUBE_MAX_STEPS),
    "two-cubes": SceneSetup("Stack", ("cubeA", "cubeB"), CUBE_PLACEMENT, CUBE_MAX_STEPS),
    "nut-peg": SceneSetup("NutAssemblySquare", ("SquareNut",), NUT_PLACEMENT, INSERT_MAX_STEPS),
}
CONTROLLERS = (
    "one-cube/lift",
    "one-cube/place",
    "two-cubes/lift",
    "two-cubes/place",
    "two-cubes/stack",
    "nut-peg/insert",
)
"""Scene and primitive of each controller, in the order `episode_info.npy` counts them."""
LIFT_HEIGHTS = (0.06, 0.2)
"""Range of a lift's target height of the cube above the table (m)."""
PLACE_DISTANCES = (0.08, 0.16)
"""Range of a place's distance from the cube's start to its target (m)."""
PLACE_REACH = 0.15
"""A place target's x and y stay within this of the table's centre (m): a target beyond it is
mirrored through the cube's start, then clipped."""
RELEASE_HEIGHT = 0.03
"""A placed cube's centre above the table when let go (m): half its size, plus 5-10 mm."""
GOAL_TOLERANCE = 0.02
"""A place or stack goal is reached with the cube's centre within this of the target (m)."""


@dataclass(frozen=True)
class EpisodeTask:
    """What one episode's controller does in its scene."""

    primitive: str
    """"lift", "place", "stack" or "insert"."""
    slot: int
    """The object it handles (its observation slot)."""
    height: float
    """lift: the cube's target height above the table (m)."""
    direction: float
    """place: the direction (rad) from the cube's start to its target."""
    distance: float
    """place: the distance (m) from the cube's start to its target."""


def _episode_draws(seed: int, index: int) -> tuple[np.random.Generator, int, EpisodeTask, int]:
    """Episode `index`'s first draws, in order: its controller, its task and its reset seed;
    the generator goes on to draw the noise."""
    rng = episode_rng(seed, index)
    controller = int(rng.integers(len(CONTROLLERS)))
    scene, primitive = CONTROLLERS[controller].split("/")
    slot = int(rng.integers(len(SCENES[scene].objects)))
    task = EpisodeTask(
        primitive=primitive,
        slot=slot,
        height=float(rng.uniform(*LIFT_HEIGHTS)),
        direction=float(rng.uniform(0.0, 2 * np.pi)),
        distance=float(rng.uniform(*PLACE_DISTANCES)),
    )
    return rng, controller, task, int(rng.integers(2**31 - 1))


class SceneGoalEnv(gym.Wrapper[Any, Any, Any, Any]):
    """A scene env with one episode's goal: `info["success"]` says whether `task` is done (the
    cube lifted to its height, or resting at its target with the fingers open; the nut on its peg
    by robosuite's own check), and `act` is the scripted controller's action for it, through an
    integral hand (`controllers.Hand`) that `reset` starts again."""

    def __init__(self, env: RobosuiteEnv, task: EpisodeTask) -> None:
        super().__init__(env)
        self.task = task
        self.place_at = np.zeros(3)
        self.hand = controllers.Hand(controllers.INTEGRAL_GAIN)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.hand.reset()
        start = controllers.object_position(obs, self.task.slot)
        angle = self.task.direction
        way = self.task.distance * np.array([np.cos(angle), np.sin(angle)])
        xy = start[:2] + way
        if np.any(np.abs(xy) > PLACE_REACH):  # off the reachable square: the other way instead
            xy = start[:2] - way
        xy = np.clip(xy, -PLACE_REACH, PLACE_REACH)
        self.place_at = np.array([*xy, controllers.TABLE_HEIGHT + RELEASE_HEIGHT])
        return obs, {**info, "success": float(self.achieved(obs, info["success"]))}

    def release_point(self, obs: np.ndarray) -> np.ndarray:
        """Where a place or stack lets the cube go (a stack's follows the other cube)."""
        if self.task.primitive == "stack":
            other = controllers.object_position(obs, 1 - self.task.slot)
            return other + np.array([0.0, 0.0, controllers.STACK_CLEARANCE])
        return self.place_at

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The scripted controller's action for this episode's task."""
        slot, hand = self.task.slot, self.hand
        if self.task.primitive == "lift":
            return controllers.lift(obs, slot, self.task.height, hand=hand)[0]
        if self.task.primitive == "insert":
            return controllers.insert(obs, slot, hand=hand)[0]
        return controllers.carry_to(obs, slot, self.release_point(obs), hand)[0]

    def achieved(self, obs: np.ndarray, env_success: float) -> bool:
        """Whether the task is done in `obs` (an insertion: robosuite's `env_success`)."""
        if self.task.primitive == "insert":
            return bool(env_success)
        cube = controllers.object_position(obs, self.task.slot)
        if self.task.primitive == "lift":
            return bool(cube[2] > controllers.TABLE_HEIGHT + self.task.height - 0.02)
        scene = controllers.Scene.of(obs, self.task.slot)
        at_target = np.linalg.norm(cube - self.release_point(obs)) < GOAL_TOLERANCE
        return bool(at_target and scene.gap > controllers.HELD_GAP)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = float(self.achieved(obs, info["success"]))
        return obs, reward, terminated, truncated, {**info, "success": success}


@functools.cache
def _scene_env(scene: str) -> RobosuiteEnv:
    """One env per scene and process."""
    setup = SCENES[scene]
    return RobosuiteEnv(setup.env_name, setup.objects, setup.max_steps, placement=setup.placement)


def _scene_of(controller: int) -> str:
    """The scene `controller` acts in."""
    return CONTROLLERS[controller].split("/")[0]


def episode_limit(controller: int) -> int:
    """Steps an episode of `controller` may last (its scene's)."""
    return SCENES[_scene_of(controller)].max_steps


def _goal_env(controller: int, task: EpisodeTask) -> SceneGoalEnv:
    return SceneGoalEnv(_scene_env(_scene_of(controller)), task)


def run_episode(seed: int, index: int, noise: bool) -> Episode:
    """One scripted episode (see the module docstring)."""
    rng, controller, task, env_seed = _episode_draws(seed, index)
    max_steps = episode_limit(controller)
    added = np.zeros((max_steps, ACTION_DIM))
    if noise:
        added[:, :3] = reskill_noise.action_noise(rng, max_steps)[:, :3]
    env = _goal_env(controller, task)
    return record_until_success(env, env.act, added, env_seed, index, controller)


def replay_start(seed: int, index: int, controller: int) -> tuple[Any, int, int]:
    """Demonstration `index`'s scene with its goal, its reset seed, and the episode limit."""
    _, drawn, task, env_seed = _episode_draws(seed, index)
    if drawn != controller:
        raise ValueError(f"episode {index} of seed {seed} is controller {drawn}, not {controller}")
    return _goal_env(controller, task), env_seed, episode_limit(controller)


def _run_chunk(args: tuple[int, list[int], bool]) -> list[Episode]:
    seed, indices, noise = args
    return [run_episode(seed, index, noise) for index in indices]


def dataset_key(episodes: int, seed: int, noise: bool = True) -> dict[str, Any]:
    """Everything that determines a dataset (the artifact's content address)."""
    return {
        "kind": "robosuite-scripted-demos",
        "collector_version": COLLECTOR_VERSION,
        "family": DATA_FAMILY,
        "task_version": TASK_VERSION,
        "controllers": list(CONTROLLERS),
        "episodes": int(episodes),
        "seed": int(seed),
        "noise": reskill_noise.noise_key(noise),
        "max_steps": {name: setup.max_steps for name, setup in SCENES.items()},
        "drop_episodes_up_to_steps": SUBSEQ_LEN + 1,
    }


def collect_demonstrations(
    episodes: int, seed: int, *, noise: bool, workers: int, progress: bool
) -> Demonstrations:
    """The kept episodes and their metadata: counts and successes per controller."""
    results = run_in_chunks(
        _run_chunk, lambda indices: (seed, indices, noise), episodes, workers, "robosuite demos",
        progress,
    )  # fmt: skip
    kept = [ep for ep in results if len(ep.actions) > SUBSEQ_LEN + 1]
    return scripted_demonstrations(
        kept,
        episodes,
        CONTROLLERS,
        (OBS_DIM, ACTION_DIM),
        (
            "the robosuite tasks' 72-d observation before each action",
            "controller action + noise, clipped to [-1, 1] (what the env executed)",
        ),
        "this project's scripted controllers (benchmark.tasks.robosuite.controllers)",
    )


register_data_family(
    DataFamily(
        name=DATA_FAMILY,
        collect=collect_demonstrations,
        dataset_key=dataset_key,
        default_episodes=DEFAULT_EPISODES,
        default_episodes_note="as ReSkill's block data",
        source="robosuite",
        collector=(
            "scripted lift, place, stack and insertion on a table with randomly placed cubes or "
            "a nut, with ReSkill's Perlin action noise"
        ),
        replay_start=replay_start,
        requires=(ROBOSUITE,),
    )
)
