"""Scripted controllers that produce ReSkill's demonstrations, and the Perlin action noise.

The logic follows ReSkill's `utils/controllers/{pick_and_place,push,hook}_controller.py` (rewritten
here
for the flat observations of `benchmark.tasks.reskill.envs`). Each controller maps an observation to
`(action, success)`: `action` is 4-d and not clipped (the env clips), `success` is the controller's
own
test that the task is done, on which data collection stops the episode.

Noise (`data/collect_demos.py`): three 1-d Perlin generators (`PerlinNoise(octaves=3)` of the
`perlin-noise` package: one lattice gradient in U(-1, 1) per integer of 3·x, smoothstep-weighted),
one per
xyz axis, sampled at step/1000 and scaled by 0.5, are added to every action; the gripper gets none.
`perlin_noise` below is that function, with the gradients drawn from a numpy Generator so that a
seed fixes
them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

Controller = Callable[[np.ndarray], tuple[np.ndarray, bool]]

NOISE_OCTAVES = 3
NOISE_STEP_DIVISOR = 1000.0
NOISE_SCALE = 0.5

# flat observation slices (see the envs' docstrings)
_B_GRIP, _B_FINGERS, _B_BLOCK, _B_GOAL = slice(0, 3), 3, slice(10, 13), slice(19, 22)
_H_GRIP, _H_BLOCK, _H_FINGERS, _H_HOOK, _H_GOAL = (
    slice(0, 3),
    slice(3, 6),
    9,
    slice(25, 28),
    slice(40, 43),
)


# ---- Perlin noise ------------------------------------------------------------------------------
def _fade(t: np.ndarray) -> np.ndarray:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def perlin_noise(
    rng: np.random.Generator,
    n_steps: int,
    n_axes: int = 3,
    octaves: float = NOISE_OCTAVES,
    divisor: float = NOISE_STEP_DIVISOR,
) -> np.ndarray:
    """(n_steps, n_axes) values of independent 1-d Perlin generators at x = step / divisor."""
    c = np.arange(n_steps, dtype=np.float64) / divisor * octaves
    k0 = np.floor(c).astype(np.int64)
    grads = rng.uniform(-1.0, 1.0, size=(int(k0[-1]) + 2 if n_steps else 1, n_axes))
    d0 = c - k0  # distance to the lower lattice point, in [0, 1)
    d1 = d0 - 1.0
    w0 = _fade(1.0 - d0)[:, None]
    w1 = _fade(1.0 + d1)[:, None]
    return w0 * grads[k0] * d0[:, None] + w1 * grads[k0 + 1] * d1[:, None]


def action_noise(rng: np.random.Generator, n_steps: int, scale: float = NOISE_SCALE) -> np.ndarray:
    """The additive action noise of ReSkill's data collection: Perlin on xyz × scale, 0 on the
    gripper."""
    out = np.zeros((n_steps, 4))
    out[:, :3] = perlin_noise(rng, n_steps) * scale
    return out


def noise_key(noise: bool) -> dict[str, object] | None:
    """The noise's settings as a dataset key records them (None: noise-free demonstrations)."""
    if not noise:
        return None
    return {
        "kind": "perlin-1d",
        "octaves": NOISE_OCTAVES,
        "step_divisor": NOISE_STEP_DIVISOR,
        "scale": NOISE_SCALE,
        "axes": "xyz (none on the gripper)",
    }


# ---- shared pieces
# --------------------------------------------------------------------------------
def _move(
    grip: np.ndarray, target: np.ndarray, gain: float = 10.0, close: bool = False
) -> np.ndarray:
    out = np.empty(4)
    out[:3] = gain * (target - grip)
    out[3] = -1.0 if close else 0.0
    return out


def _sq(v: np.ndarray) -> float:
    return float(np.dot(v, v))


# ---- pick and place (block family)
# --------------------------------------------------------------------
def pick_and_place(
    obs: np.ndarray,
    grasp_offset: tuple[float, float, float] = (0.0, 0.0, -0.02),
    lift: float = 0.1,
    atol: float = 1e-3,
    gain: float = 10.0,
) -> tuple[np.ndarray, bool]:
    """Reach above the block, open, descend, close, carry above the goal, release."""
    grip = obs[_B_GRIP].astype(np.float64)
    block = obs[_B_BLOCK].astype(np.float64)
    goal = obs[_B_GOAL].astype(np.float64)
    finger = float(obs[_B_FINGERS])
    offset = np.asarray(grasp_offset)

    if _sq(block - goal) < atol:
        return np.array([0.0, 0.0, 0.01, 1.0]), True
    inside = _sq(grip - block - offset) < atol
    if inside and abs(finger - 0.024) < atol:  # grasped: carry to above the goal
        target = goal + offset
        target[2] += lift
        if _sq(block - target) < atol:
            return np.array([0.0, 0.0, 0.0, 1.0]), False
        return _move(grip, target, gain, close=True), False
    if inside:
        return np.array([0.0, 0.0, 0.0, -1.0]), False
    if (grip[0] - block[0]) ** 2 + (grip[1] - block[1]) ** 2 < atol:  # above the block
        if abs(finger - 0.05) >= atol:
            return np.array([0.0, 0.0, 0.0, 1.0]), False
        return _move(grip, block + offset, gain), False
    target = block + offset
    target[2] += lift
    return _move(grip, target, gain), False


# ---- push (block family)
# -----------------------------------------------------------------------------
def push(
    obs: np.ndarray, atol: float = 1e-4, block_width: float = 0.15, lift: float = 0.1
) -> tuple[np.ndarray, bool]:
    """Go above a point behind the block (seen from the goal), descend, push towards the goal."""
    grip = obs[_B_GRIP].astype(np.float64)
    block = obs[_B_BLOCK].astype(np.float64)
    goal = obs[_B_GOAL].astype(np.float64)

    block_angle = math.atan2(goal[0] - block[0], goal[1] - block[1])
    grip_angle = math.atan2(goal[0] - grip[0], goal[1] - grip[1])
    push_pos = block.copy()
    push_pos[0] -= math.sin(block_angle) * block_width / 2.0
    push_pos[1] -= math.cos(block_angle) * block_width / 2.0
    push_pos[2] += 0.005

    if _sq(block - goal) < atol:
        return np.zeros(4), True
    angle_diff = abs((block_angle - grip_angle + math.pi) % (2.0 * math.pi) - math.pi)
    grip_d = (grip[0] - goal[0]) ** 2 + (grip[1] - goal[1]) ** 2
    block_d = (block[0] - goal[0]) ** 2 + (block[1] - goal[1]) ** 2
    if (grip[2] - push_pos[2]) ** 2 < atol and angle_diff < math.pi / 4 and block_d < grip_d:
        target = goal.copy()
        target[2] = grip[2]
        return _move(grip, target, gain=5.0), False
    if (grip[0] - push_pos[0]) ** 2 + (grip[1] - push_pos[1]) ** 2 < atol:
        return _move(grip, push_pos), False
    target = push_pos.copy()
    target[2] += lift
    return _move(grip, target), False


# ---- hook
# ---------------------------------------------------------------------------------------------
def _pick_at(
    obs: np.ndarray,
    grip: np.ndarray,
    obj: np.ndarray,
    place: np.ndarray,
    offset: np.ndarray,
    lift: float = 0.1,
    atol: float = 1e-3,
) -> np.ndarray:
    finger = float(obs[_H_FINGERS])
    inside = _sq(grip - obj - offset) < atol
    if inside and abs(finger) - 0.024 <= atol:  # grasped
        if _sq(obj - place) < atol:
            return np.array([0.0, 0.0, 0.0, -1.0])
        target = place + offset
        target[2] += lift / 2.0
        return _move(grip, target, close=True)
    if inside:
        return np.array([0.0, 0.0, 0.0, -1.0])
    target = obj + offset
    if (grip[0] - target[0]) ** 2 + (grip[1] - target[1]) ** 2 < atol:
        if abs(finger - 0.05) > atol:
            return np.array([0.0, 0.0, 0.0, 1.0])
        return _move(grip, target)
    target[2] += lift
    return _move(grip, target)


def hook(obs: np.ndarray, atol: float = 1e-2) -> tuple[np.ndarray, bool]:
    """Grasp the hook's handle and lift it, put its head behind the block, sweep the block to the
    goal."""
    grip = obs[_H_GRIP].astype(np.float64)
    block = obs[_H_BLOCK].astype(np.float64)
    hook_pos = obs[_H_HOOK].astype(np.float64)
    goal = obs[_H_GOAL].astype(np.float64)
    finger = float(obs[_H_FINGERS])
    offset = np.array([0.0, 0.0, -0.05])

    if abs(block[0] - goal[0]) + abs(block[1] - goal[1]) <= 1e-2:
        return np.array([0.0, 0.0, 0.0, -1.0]), True
    grasped = _sq(grip - hook_pos - offset) < atol and abs(finger) - 0.024 <= atol
    if not grasped:
        target = hook_pos.copy()
        target[2] = 0.5
        return _pick_at(obs, grip, hook_pos, target, offset), False
    target = np.array([block[0] - 0.5, block[1] - 0.05, 0.45])
    if hook_pos[0] >= target[0] + 0.1 or hook_pos[1] + 0.1 <= target[1]:
        return _move(grip, target, close=True), False
    direction = (goal - block)[:2]
    direction /= np.linalg.norm(direction)
    return np.array([0.4 * direction[0], 0.4 * direction[1], 0.0, -1.0]), False


CONTROLLERS: dict[str, Controller] = {
    "pick_and_place": pick_and_place,
    "push": push,
    "hook": hook,
}
FAMILY_CONTROLLERS: dict[str, tuple[str, ...]] = {
    "blocks": ("pick_and_place", "push"),  # one of the two, chosen at random per episode
    "hook": ("hook",),
}
