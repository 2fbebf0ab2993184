"""Scripted controllers for robosuite: pick and lift (Lift), carry and release at a point (Stack's
pick-and-place, and the "robosuite" data family's place and stack), and insertion (the square nut
onto its peg: NutAssemblySquare).

Each controller is a function of the current observation vector (and its target) only (see
`benchmark.tasks.robosuite.tasks` for its layout), as ReSkill's block controllers are: it works
out the phase (reach above, descend, grasp, lift, carry, lower, release) from where the gripper,
its fingers and the objects are, so that action noise which knocks an episode back a phase is
recovered from without hidden state. It returns robosuite's 7-d OSC_POSE action (position deltas
in units of the controller's 5 cm per step, a rotation about the vertical only where a grasp
needs one, gripper −1 open / +1 closed) and whether the task is done by the controller's own
measure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from benchmark.tasks.robosuite.tasks import PROPRIO_DIM, SLOT_DIM, TABLE_TOP

EEF_POS = slice(21, 24)
EEF_QUAT = slice(24, 28)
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

NUT_HANDLE = 0.054
"""The square nut's handle centre along the nut's own x axis from its centre (m; robosuite's
square-nut.xml); the fingers close across the handle, along the nut's y."""
NUT_HELD_GAP = 0.04
"""Finger opening (m) below which the fingers hold the nut's 3.2 cm handle."""
SQUARE_PEG_XY = np.array([0.23, 0.1])
"""The square peg's position on the table (robosuite's PegsArena `peg1`, fixed)."""
PEG_TOP = 0.95
"""Height of the pegs' tops (m): centre 0.85, half-height 0.1."""
PEGS_TABLE_HEIGHT = 0.82
"""The table top's height in the pegs' scene (robosuite's NutAssembly `table_offset`)."""
RELEASE_DEPTH = 0.04
"""The nut is let go once its centre is this far below the peg's top (m)."""
PEG_ALIGNED_XY = 0.006
"""The nut's centre over the peg's within this (m) before it is lowered."""
PEG_LOWER_XY = 0.012
"""While it is lowered, within this (m), or it goes back up."""
YAW_ALIGNED = 0.1
"""Gripper within this yaw (rad) of the handle's before it descends to grasp."""
ROTATION_GAIN = 1.0
"""Rotation action per radian of yaw error (an OSC_POSE unit turns 0.5 rad: half the error)."""

INTEGRAL_GAIN = 1.0
"""The integral hand's action per metre of position error per step: it cancels a bias within
about GAIN / INTEGRAL_GAIN steps once the hand stands off its target."""
INTEGRAL_WINDOW = 0.06
"""The integral hand sums an axis's error only within this of the target (m): beyond the largest
standing offset the noise leaves (its bias stays under 0.25 action units: 2.5 cm at `GAIN`)."""
STALL_STEP = 0.002
"""...and only while the hand moved less than this along the axis in its last step (m): summing
the error of a hand still on its way there would wind the integral up."""
INTEGRAL_LIMIT = 0.3
"""Largest integral action per axis: above the noise's bias (under 0.25 in 300 episodes of it),
and small enough that a hand blocked by contact does not press on with a full action."""
LOWER_XY = 0.025
"""While a carried cube is lowered, its centre within this of the release point horizontally (m),
or it goes back up to re-align."""

Controller = Callable[[np.ndarray], tuple[np.ndarray, bool]]


def object_position(obs: np.ndarray, slot: int) -> np.ndarray:
    """The position of the object in observation slot `slot` (0: Lift's cube, Stack's cube A)."""
    start = PROPRIO_DIM + slot * SLOT_DIM
    return obs[start : start + 3]


def yaw_of(quat: np.ndarray) -> float:
    """The heading (rad) of a frame's x axis in the horizontal plane, from its xyzw quaternion."""
    x, y, z, w = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def object_yaw(obs: np.ndarray, slot: int) -> float:
    """The heading (rad) of the object in observation slot `slot`, from its quaternion."""
    start = PROPRIO_DIM + slot * SLOT_DIM
    return yaw_of(obs[start + 3 : start + 7])


def _wrap(angle: float, period: float) -> float:
    """`angle` shifted by whole periods into [-period / 2, period / 2)."""
    return (angle + period / 2) % period - period / 2


@dataclass(frozen=True)
class Scene:
    """What a controller reads off an observation vector."""

    eef: np.ndarray
    gap: float
    cube: np.ndarray
    turn: float
    """The hand's turn (rad) to face the cube's sides (a cube looks the same every quarter turn;
    closing across a corner leaves the fingers too far apart to count as holding it)."""

    @classmethod
    def of(cls, obs: np.ndarray, slot: int = 0) -> Scene:
        fingers = obs[FINGERS]
        turn = _wrap(object_yaw(obs, slot) - yaw_of(obs[EEF_QUAT]), np.pi / 2)
        return cls(obs[EEF_POS], float(fingers[0] - fingers[1]), object_position(obs, slot), turn)

    def near_cube(self) -> bool:
        offset = self.cube - self.eef
        return bool(np.linalg.norm(offset[:2]) < 2 * ALIGNED_XY and abs(offset[2]) < 0.03)

    def holding(self) -> bool:
        return self.gap < HELD_GAP and self.near_cube()


class Hand:
    """Turns a position target into an OSC_POSE action: `GAIN` per metre of error (clipped to the
    action's range), plus, with `integral` > 0, `integral` times the sum of each axis's errors at
    the steps where it stood within `INTEGRAL_WINDOW` of its target and had moved less than
    `STALL_STEP` (the sum clipped to `INTEGRAL_LIMIT`): a standing offset is summed, an approach
    is not.

    The proportional hand (`integral` 0) has no state; an integral hand is one episode's, and
    `reset` starts it again.
    """

    def __init__(self, integral: float = 0.0) -> None:
        self.integral = integral
        self.bias = np.zeros(3)
        self.last_eef: np.ndarray | None = None

    def reset(self) -> None:
        self.bias = np.zeros(3)
        self.last_eef = None

    def move(
        self, eef: np.ndarray, target: np.ndarray, gripper: float, yaw: float = 0.0
    ) -> np.ndarray:
        """Towards `target` (m), turning the hand by `yaw` (rad, about the vertical)."""
        error = target - eef
        if self.integral:
            stalled = self.last_eef is not None and np.abs(eef - self.last_eef) < STALL_STEP
            self.last_eef = eef.copy()
            near = (np.abs(error) < INTEGRAL_WINDOW) & stalled
            self.bias = np.clip(
                self.bias + self.integral * error * near, -INTEGRAL_LIMIT, INTEGRAL_LIMIT
            )
        action = np.zeros(7)
        action[:3] = np.clip(GAIN * error + self.bias, -1.0, 1.0)
        action[5] = np.clip(ROTATION_GAIN * yaw, -1.0, 1.0)
        action[6] = gripper
        return action


PROPORTIONAL = Hand()
"""The stateless hand, every controller's default (the tasks' scripted policies use it; the data
collector gives each episode an integral hand)."""


def _grasp(
    hand: Hand, eef: np.ndarray, point: np.ndarray, depth: float = GRASP_DEPTH, turn: float = 0.0
) -> np.ndarray:
    """Reach above `point` while turning the hand by `turn` (rad), descend with the fingers open
    to `depth` below it, close them there."""
    if np.linalg.norm((point - eef)[:2]) > ALIGNED_XY or abs(turn) > YAW_ALIGNED:
        height = max(eef[2], point[2] + HOVER / 2)  # stay clear while moving across
        return hand.move(eef, np.array([*point[:2], height]), OPEN, turn)
    grasp_at = point - np.array([0.0, 0.0, depth])
    if eef[2] - grasp_at[2] > 0.01:
        return hand.move(eef, grasp_at, OPEN, turn)
    return hand.move(eef, grasp_at, CLOSE, turn)


def lift(
    obs: np.ndarray,
    slot: int = 0,
    height: float = LIFT_TO,
    table_height: float = TABLE_HEIGHT,
    hand: Hand = PROPORTIONAL,
) -> tuple[np.ndarray, bool]:
    """Grasp the object in `slot` and raise it to `height` above the table."""
    scene = Scene.of(obs, slot)
    done = scene.holding() and scene.cube[2] > table_height + height - 0.02
    if not scene.holding():
        return _grasp(hand, scene.eef, scene.cube, turn=scene.turn), done
    target = np.array([*scene.eef[:2], table_height + height])
    return hand.move(scene.eef, target, CLOSE), done


def carry_to(
    obs: np.ndarray, slot: int, release_at: np.ndarray, hand: Hand = PROPORTIONAL
) -> tuple[np.ndarray, bool]:
    """Grasp the object in `slot`, carry it up and over `release_at` (where its centre should be
    when let go), lower it there while still centring it, let go and back off upwards; done once
    the fingers are open."""
    scene = Scene.of(obs, slot)
    offset = scene.cube - release_at
    away = float(np.linalg.norm(offset[:2]))
    if away < ALIGNED_XY and offset[2] < 0.01 and not scene.holding():  # let go: back off
        return hand.move(scene.eef, scene.eef + np.array([0.0, 0.0, 0.05]), OPEN), bool(
            scene.gap > HELD_GAP
        )
    if not scene.holding():
        return _grasp(hand, scene.eef, scene.cube, turn=scene.turn), False
    carry_height = release_at[2] + HOVER
    raised = scene.cube[2] > carry_height - 0.02
    if away > LOWER_XY or (raised and away > ALIGNED_XY):
        if not raised:  # up first, then across
            up = np.array([*scene.eef[:2], carry_height + 0.01])
            return hand.move(scene.eef, up, CLOSE), False
        target_xy = scene.eef[:2] - offset[:2]  # moves the object, not the gripper, over the point
        return hand.move(scene.eef, np.array([*target_xy, carry_height]), CLOSE), False
    if offset[2] > 0.005 or away > ALIGNED_XY:  # down to the release height, centring
        lower_to = scene.eef - np.array([offset[0], offset[1], max(offset[2], 0.0)])
        return hand.move(scene.eef, lower_to, CLOSE), False
    return hand.move(scene.eef, scene.eef, OPEN), False


def stack(
    obs: np.ndarray, slot: int = 0, onto: int = 1, hand: Hand = PROPORTIONAL
) -> tuple[np.ndarray, bool]:
    """Stack: carry the object in `slot` (cube A) onto the one in `onto` (cube B) and let go."""
    release_at = object_position(obs, onto) + np.array([0.0, 0.0, STACK_CLEARANCE])
    return carry_to(obs, slot, release_at, hand)


def insert(
    obs: np.ndarray, slot: int = 0, peg_xy: np.ndarray = SQUARE_PEG_XY, hand: Hand = PROPORTIONAL
) -> tuple[np.ndarray, bool]:
    """Grasp the square nut in `slot` by its handle (turning the hand to the handle's heading),
    lift it over the peg's top, turn it square to the peg, lower it around the peg and let it
    drop; done once it rests low around the peg and the hand has let go."""
    nut, nut_yaw = object_position(obs, slot), object_yaw(obs, slot)
    handle = nut + NUT_HANDLE * np.array([np.cos(nut_yaw), np.sin(nut_yaw), 0.0])
    eef, fingers = obs[EEF_POS], obs[FINGERS]
    offset = handle - eef
    at_handle = np.linalg.norm(offset[:2]) < 2 * ALIGNED_XY and abs(offset[2]) < 0.03
    holding = fingers[0] - fingers[1] < NUT_HELD_GAP and at_handle
    from_peg = np.linalg.norm(nut[:2] - peg_xy)
    if not holding:
        if from_peg < 0.02 and nut[2] < PEGS_TABLE_HEIGHT + 0.05:  # on the peg: back off
            return hand.move(eef, eef + np.array([0.0, 0.0, 0.05]), OPEN), True
        turn = _wrap(nut_yaw - yaw_of(obs[EEF_QUAT]), np.pi)  # the fingers' axis is symmetric
        return _grasp(hand, eef, handle, depth=0.0, turn=turn), False
    square = _wrap(-nut_yaw, np.pi / 2)  # the nut's hole fits the peg every quarter turn
    if from_peg < 0.02 and nut[2] < PEG_TOP - RELEASE_DEPTH:  # around the peg: let it drop
        return hand.move(eef, eef, OPEN), False
    carry_height = PEG_TOP + 0.08  # the hand's: the nut hangs tilted, up to 3 cm below it
    to_peg = -(nut[:2] - peg_xy)  # moves the nut, not the gripper, over the peg
    raised = eef[2] > carry_height - 0.01
    if from_peg > PEG_LOWER_XY or (raised and from_peg > PEG_ALIGNED_XY):
        if not raised:  # up first, then across
            return hand.move(eef, np.array([*eef[:2], carry_height + 0.01]), CLOSE, square), False
        return hand.move(eef, np.array([*(eef[:2] + to_peg), carry_height]), CLOSE, square), False
    lower_to = np.array([*(eef[:2] + to_peg), eef[2] - 0.05])  # still centring on the way down
    return hand.move(eef, lower_to, CLOSE, square), False


CONTROLLERS: dict[str, Controller] = {"Lift": lift, "Stack": stack, "NutAssemblySquare": insert}
"""The scripted controller of each robosuite task that has one."""
