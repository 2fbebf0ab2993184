"""Scripted controllers for the robosuite tasks: pick (Lift) and pick-and-place (Stack).

Each controller is a function of the current observation vector only (see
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

EEF_POS = slice(21, 24)
FINGERS = slice(28, 30)
OBJECT_A = slice(32, 35)
"""The first object's position (Lift's cube, Stack's red cube A) in every task's vector."""
STACK_B = slice(39, 42)
"""Stack's green cube B (after cube A's position and quaternion)."""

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


@dataclass(frozen=True)
class Scene:
    """What a controller reads off an observation vector."""

    eef: np.ndarray
    gap: float
    cube: np.ndarray

    @classmethod
    def of(cls, obs: np.ndarray) -> Scene:
        fingers = obs[FINGERS]
        return cls(obs[EEF_POS], float(fingers[0] - fingers[1]), obs[OBJECT_A])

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


def lift(obs: np.ndarray, table_height: float = 0.8) -> tuple[np.ndarray, bool]:
    """Lift: grasp the cube and raise it to LIFT_TO above the table."""
    scene = Scene.of(obs)
    done = scene.holding() and scene.cube[2] > table_height + LIFT_TO - 0.02
    if not scene.holding():
        return _grasp(scene), done
    target = np.array([*scene.eef[:2], table_height + LIFT_TO])
    return _move(scene.eef, target, CLOSE), done


def stack(obs: np.ndarray, table_height: float = 0.8) -> tuple[np.ndarray, bool]:
    """Stack: grasp cube A, carry it over cube B, lower it onto B and let go."""
    scene = Scene.of(obs)
    cube_b = obs[STACK_B]
    offset = scene.cube - cube_b
    resting = np.linalg.norm(offset[:2]) < ALIGNED_XY and offset[2] < STACK_CLEARANCE + 0.01
    if resting and not scene.holding():
        # released on B: back off upwards with the fingers open
        return _move(scene.eef, scene.eef + np.array([0.0, 0.0, 0.05]), OPEN), bool(
            scene.gap > HELD_GAP
        )
    if not scene.holding():
        return _grasp(scene), False
    carry_height = cube_b[2] + STACK_CLEARANCE + HOVER
    if np.linalg.norm(offset[:2]) > ALIGNED_XY:
        if scene.cube[2] < carry_height - 0.02:  # up first, then across
            return _move(scene.eef, np.array([*scene.eef[:2], carry_height + 0.01]), CLOSE), False
        target_xy = scene.eef[:2] - offset[:2]  # moves the cube, not the gripper, over B
        return _move(scene.eef, np.array([*target_xy, carry_height]), CLOSE), False
    if offset[2] > STACK_CLEARANCE + 0.005:
        lower_by = offset[2] - STACK_CLEARANCE
        return _move(scene.eef, scene.eef - np.array([0.0, 0.0, lower_by]), CLOSE), False
    return _move(scene.eef, scene.eef, OPEN), False


CONTROLLERS: dict[str, Controller] = {"Lift": lift, "Stack": stack}
"""The scripted controller of each robosuite task that has one."""
