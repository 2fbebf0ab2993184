"""Scripted controllers for robosuite: pick and lift (Lift), carry and release at a point (Stack's
pick-and-place, and the "robosuite" data family's place and stack).

Each controller is a function of the current observation vector (and its target) only (see
`benchmark.tasks.robosuite.tasks` for its layout), as ReSkill's block controllers are: it works
out the phase (reach above, descend, grasp, lift, carry, lower, release) from where the gripper,
its fingers and the objects are, so that action noise which knocks an episode back a phase is
recovered from without hidden state. It returns robosuite's 7-d OSC_POSE action (position deltas
in units of the controller's 5 cm per step, no rotation, gripper −1 open / +1 closed) and whether
the task is done by the controller's own measure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from benchmark.tasks.robosuite.tasks import PROPRIO_DIM, SLOT_DIM, TABLE_TOP

EEF_POS = slice(21, 24)
FINGERS = slice(28, 30)
TABLE_HEIGHT = TABLE_TOP[2]

GAIN = 10.0
"""Action per metre of position error (saturates at 10 cm: the OSC's 5 cm per step, halved)."""
OPEN, CLOSE = -1.0, 1.0
ALIGNED_XY = 0.012
"""Gripper over the object within this horizontal distance (m)."""
HOVER = 0.08
"""Height above an object at which the gripper travels before descending (m)."""
GRASP_DEPTH = 0.005
"""How far below the object's centre the gripper centre goes to grasp (m)."""
HELD_GAP = 0.065
"""Finger opening (m) below which the fingers are closed on something."""
LIFT_TO = 0.15
"""Height above the table the object is lifted to (m)."""
STACK_CLEARANCE = 0.05
"""Cube A's centre above cube B's at release (m): their half-sizes 0.02 and 0.025, plus 5 mm."""

Controller = Callable[[np.ndarray], tuple[np.ndarray, bool]]


def object_position(obs: np.ndarray, slot: int) -> np.ndarray:
    """The position of the object in observation slot `slot` (0: Lift's cube, Stack's cube A)."""
    start = PROPRIO_DIM + slot * SLOT_DIM
    return obs[start : start + 3]


@dataclass(frozen=True)
class Scene:
    """What a controller reads off an observation vector."""

    eef: np.ndarray
    gap: float
    cube: np.ndarray

    @classmethod
    def of(cls, obs: np.ndarray, slot: int = 0) -> Scene:
        fingers = obs[FINGERS]
        return cls(obs[EEF_POS], float(fingers[0] - fingers[1]), object_position(obs, slot))

    def near_cube(self) -> bool:
        offset = self.cube - self.eef
        return bool(np.linalg.norm(offset[:2]) < 2 * ALIGNED_XY and abs(offset[2]) < 0.03)

    def holding(self) -> bool:
        return self.gap < HELD_GAP and self.near_cube()


def _move(eef: np.ndarray, target: np.ndarray, gripper: float) -> np.ndarray:
    action = np.zeros(7)
    action[:3] = np.clip(GAIN * (target - eef), -1.0, 1.0)
    action[6] = gripper
    return action


def _grasp(scene: Scene) -> np.ndarray:
    """Reach above the cube, descend with the fingers open, close them on it."""
    above = scene.cube + np.array([0.0, 0.0, HOVER])
    if np.linalg.norm((scene.cube - scene.eef)[:2]) > ALIGNED_XY:
        height = max(scene.eef[2], scene.cube[2] + HOVER / 2)  # stay clear while moving across
        return _move(scene.eef, np.array([*above[:2], height]), OPEN)
    grasp_at = scene.cube - np.array([0.0, 0.0, GRASP_DEPTH])
    if scene.eef[2] - grasp_at[2] > 0.01:
        return _move(scene.eef, grasp_at, OPEN)
    return _move(scene.eef, grasp_at, CLOSE)


def lift(
    obs: np.ndarray, slot: int = 0, height: float = LIFT_TO, table_height: float = TABLE_HEIGHT
) -> tuple[np.ndarray, bool]:
    """Grasp the object in `slot` and raise it to `height` above the table."""
    scene = Scene.of(obs, slot)
    done = scene.holding() and scene.cube[2] > table_height + height - 0.02
    if not scene.holding():
        return _grasp(scene), done
    target = np.array([*scene.eef[:2], table_height + height])
    return _move(scene.eef, target, CLOSE), done


def carry_to(obs: np.ndarray, slot: int, release_at: np.ndarray) -> tuple[np.ndarray, bool]:
    """Grasp the object in `slot`, carry it up and over `release_at` (where its centre should be
    when let go), lower it there, let go and back off upwards; done once the fingers are open."""
    scene = Scene.of(obs, slot)
    offset = scene.cube - release_at
    resting = np.linalg.norm(offset[:2]) < ALIGNED_XY and offset[2] < 0.01
    if resting and not scene.holding():
        return _move(scene.eef, scene.eef + np.array([0.0, 0.0, 0.05]), OPEN), bool(
            scene.gap > HELD_GAP
        )
    if not scene.holding():
        return _grasp(scene), False
    carry_height = release_at[2] + HOVER
    if np.linalg.norm(offset[:2]) > ALIGNED_XY:
        if scene.cube[2] < carry_height - 0.02:  # up first, then across
            return _move(scene.eef, np.array([*scene.eef[:2], carry_height + 0.01]), CLOSE), False
        target_xy = scene.eef[:2] - offset[:2]  # moves the object, not the gripper, over the point
        return _move(scene.eef, np.array([*target_xy, carry_height]), CLOSE), False
    if offset[2] > 0.005:
        return _move(scene.eef, scene.eef - np.array([0.0, 0.0, offset[2]]), CLOSE), False
    return _move(scene.eef, scene.eef, OPEN), False


def stack(obs: np.ndarray, slot: int = 0, onto: int = 1) -> tuple[np.ndarray, bool]:
    """Stack: carry the object in `slot` (cube A) onto the one in `onto` (cube B) and let go."""
    release_at = object_position(obs, onto) + np.array([0.0, 0.0, STACK_CLEARANCE])
    return carry_to(obs, slot, release_at)


CONTROLLERS: dict[str, Controller] = {"Lift": lift, "Stack": stack}
"""The scripted controller of each robosuite task that has one."""
