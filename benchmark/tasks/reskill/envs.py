"""ReSkill's Fetch tasks (Rana et al., CoRL 2022), ported to the `mujoco` bindings and gymnasium.

Every env: 4-d action in [-1, 1]; a flat float32 observation (observation + goal, the agent's view
in
ReSkill's scripts); `terminated` is always False and `truncated` becomes True at the horizon;
`info["success"]` says whether the step's success condition held: here always the condition the
reward pays for. The original's `info["is_success"]` is its `_is_success` instead (block tasks:
every block's 3-d distance to its goal at most `DISTANCE_THRESHOLD` = 4 cm, fetch_stack_env.py
and envs.py; hook tasks: gym's 3-d distance under 5 cm), which on some tasks measures something
else than the reward; each task's docstring says how its success differs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from benchmark.tasks.lazy import lazy_module
from benchmark.tasks.reskill.fetch import FetchEnv, mat2euler

if TYPE_CHECKING:
    import mujoco
else:  # imported when the first env is built: registering the tasks imports no simulator
    mujoco = lazy_module("mujoco")

__all__ = [
    "ComplexHookEnv",
    "FetchEnv",
    "HookEnv",
    "PlaceMultiGoalEnv",
    "PyramidStackEnv",
    "SlipperyPushEnv",
    "TableCleanupEnv",
    "mat2euler",
]

PLACE_THRESHOLD = 0.03
"""`compute_reward` 'place': the block's xy within 3 cm of the goal."""
CLEANUP_TRAY_X = (1.30, 1.50)
CLEANUP_TRAY_Y = (0.96, 1.16)
CLEANUP_FORCE_Z = 19625.0
"""The tray base weighs about 19620 N; a block resting on it lifts the sensor's z reading above
this."""
STACK_Z = (0.492, 0.498)
HOOK_GOAL = (1.65, 0.75, 0.42)
HOOK_THRESHOLD = 0.05


# ---------------------------------------------------------------------------------------------
# Block family (obs 25 = 19-d state + 6-d goal)
# ---------------------------------------------------------------------------------------------
class _OneBlockEnv(FetchEnv):
    """One block, ReSkill's block observation layout:

    ```
    [0:3]   gripper (grip site) position
    [3:5]   finger joint positions (r, l)
    [5:8]   gripper linear velocity × dt
    [8:10]  finger joint velocities × dt
    [10:13] block position
    [13:16] block position − gripper position
    [16:19] block velocity − gripper velocity (× dt)
    [19:22] goal position
    [22:25] zeros (the goal's gripper slot)
    ```
    """

    obs_dim = 25
    obj_range: ClassVar[float] = 0.15
    target_range: ClassVar[float] = 0.15
    fixed_goal: ClassVar[tuple[float, float, float] | None] = None

    def _sample_goal(self, rng: np.random.Generator) -> np.ndarray:
        if self.fixed_goal is not None:
            return np.array(self.fixed_goal)
        goal = self.initial_gripper_xpos + rng.uniform(
            -self.target_range, self.target_range, size=3
        )
        goal[2] = self.height_offset
        goal[1] += rng.uniform(-0.35, 0.35)
        return goal

    def _reset_task(self, rng: np.random.Generator) -> None:
        self.goal = self._sample_goal(rng)
        xy = self._sample_block_xy(rng, self.obj_range, [self.goal[:2].copy()])
        self._set_object_xyz(0, (xy[0], xy[1], 0.425))

    def _build_obs_map(self) -> None:
        self._map_block_state(1)
        self._map(19, (self._col_extra, 1.0))  # the goal; [22:25] stay zero

    def _fill_extra(self, extra: np.ndarray) -> None:
        extra[:] = self.goal

    def _place_reward(self) -> tuple[float, bool]:
        p = self._site_xpos[self._object_sids[0]]
        ok = math.hypot(p[0] - self.goal[0], p[1] - self.goal[1]) < PLACE_THRESHOLD
        return (1.0 if ok else 0.0), ok


class PlaceMultiGoalEnv(_OneBlockEnv):
    """Data collection for the block family (ReSkill's `FetchPlaceMultiGoal-v0`): one block, a
    random goal
    on the table; reward 1 while the block's xy is within 3 cm of the goal. Horizon 50, 20
    substeps.

    Success vs the original: ours is the reward's condition (xy within 3 cm); the original's
    `_is_success` is the block's 3-d distance to the goal ≤ 4 cm (the goal's z is the block's
    resting height, so it is ~4 cm in xy for a block on the table: a slightly wider region)."""

    scene = "place.xml"
    horizon = 50

    def _reward(self) -> tuple[float, bool]:
        return self._place_reward()


class SlipperyPushEnv(_OneBlockEnv):
    """SlipperyPush (`FetchSlipperyPush-v0`): push the block to a fixed goal with the gripper
    blocked closed;
    every geom's friction is (0.25, 5e-3, 1e-4) (set after setup, as the original does). Reward as
    Place.
    Horizon 50 (ReSkill trains with 50 steps per episode; its gym registration says 100).

    Success vs the original: ours is the reward's condition (xy within 3 cm of the fixed goal);
    the original's `_is_success` is the block's 3-d distance to that goal ≤ 4 cm."""

    scene = "slippery_push.xml"
    horizon = 50
    block_gripper = True
    fixed_goal = (1.316193226, 0.7074910037, 0.4245288)
    friction = (0.25, 5e-3, 1e-4)

    def _after_setup(self) -> None:
        self.model.geom_friction[:] = self.friction

    def _reward(self) -> tuple[float, bool]:
        return self._place_reward()


class TableCleanupEnv(_OneBlockEnv):
    """TableCleanup (`FetchCleanUp-v0`): put the block into the tray at (1.4, 1.2, 0.45) and lift
    the
    gripper away. Reward clip(exp(10·gripper_z − 5), 0, 1) while the block is in the tray region
    x ∈ (1.30, 1.50), y ∈ (0.96, 1.16) and the tray base's force sensor reads z > 19625 N; success
    is that
    condition. The goal in the observation is fixed (1.416, 1.075, 0.425).

    Success vs the original: ours is the reward's condition (block in the tray region, sensor
    above threshold, whatever the gripper's height); the original's `_is_success` is the block's
    3-d distance to the fixed goal (1.416, 1.075, 0.4245) ≤ 4 cm, a smaller region inside the
    tray that ignores the sensor."""

    scene = "table_cleanup.xml"
    horizon = 50
    fixed_goal = (1.416193226, 1.074910037, 0.4245288)

    def __init__(self) -> None:
        super().__init__()
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "force_sensor")
        self._force_adr = int(self.model.sensor_adr[sid])

    def tray_force(self) -> np.ndarray:
        return self._sensordata[self._force_adr : self._force_adr + 3].copy()

    def _reward(self) -> tuple[float, bool]:
        p = self._site_xpos[self._object_sids[0]]
        inside = (
            CLEANUP_TRAY_X[0] < p[0] < CLEANUP_TRAY_X[1]
            and CLEANUP_TRAY_Y[0] < p[1] < CLEANUP_TRAY_Y[1]
            and self._sensordata[self._force_adr + 2] > CLEANUP_FORCE_Z
        )
        if not inside:
            return 0.0, False
        z = self._site_xpos[self._grip_sid, 2]
        return float(min(max(math.exp(10.0 * z - 5.0), 0.0), 1.0)), True


class PyramidStackEnv(FetchEnv):
    """PyramidStack (`FetchPyramidStack-v0`): put the red block (half-size 0.025, mass 2) on the
    large blue
    block (half-size 0.035, mass 10). 50 substeps per step, horizon 50.

    Observation: the agent's view `observation[:-6] + desired_goal[-3:]` of the original:
    ```
    [0:19]  gripper and red block, as in the one-block layout
    [19:22] blue block position (stands in for the goal)
    [22:25] zeros
    ```
    Reward: 1.0 when the red block is within 4 cm in xy of the blue block, its z ∈ (0.492, 0.498)
    and the
    blue block's force sensor reads non-zero (|mean| > 1e-7); 0.75 within 8 cm and z in range
    otherwise;
    else 0. Success: the red block within 4 cm and z in range (stacked), whatever the sensor says.

    Note (as in the original, whose MuJoCo computes the same sensor): a force sensor on a free
    body's site
    reads the force through the free joint (≈ its damping × velocity), not the contact force; it is
    non-zero while the stack still moves and falls below 1e-7 within a few steps once it rests, so a
    settled stack earns 0.75. Both blocks start at z = 0.425 as in the original (the blue one
    1 cm into the table, from which the contact lifts it in the first step).

    Success vs the original: ours is the stacking condition above (red within 4 cm in xy of the
    blue block, z in range). The original's `_is_success` compares each block's position with
    the two random table goals its `_sample_goal` draws (`use_fixed_goal=False`), which nothing
    else uses (the reward looks at the blue block): both blocks within 4 cm (3-d) of those goals,
    unrelated to stacking. We draw those goals too (to keep the blocks' start positions as the
    original's) but judge success by the stack.
    """

    scene = "pyramid_stack.xml"
    horizon = 50
    n_substeps = 50
    obs_dim = 25
    object_sites = ("object0", "object1")
    extra_initial_qpos: ClassVar[Mapping[str, Sequence[float]]] = {
        "object0:joint": (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0),
        "object1:joint": (1.25, 0.53, 0.46, 1.0, 0.0, 0.0, 0.0),
    }
    obj_range = 0.10
    target_range = 0.10

    obs_extra = 0

    def __init__(self) -> None:
        super().__init__()
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "force_sensor")
        self._force_adr = int(self.model.sensor_adr[sid])

    def _reset_task(self, rng: np.random.Generator) -> None:
        # The original samples two table goals (used only to keep the blocks apart from the first)
        # ...
        home = self.initial_gripper_xpos
        goal0 = home + rng.uniform(-self.target_range, self.target_range, size=3)
        goal0[2] = self.height_offset
        goal0[1] += rng.uniform(-0.35, 0.35)
        while True:
            goal1 = home + rng.uniform(-self.target_range, self.target_range, size=3)
            if np.linalg.norm(goal1[:2] - goal0[:2]) >= 0.06:
                break
        self.goal = goal0
        avoid = [goal0[:2].copy()]
        for i in range(2):
            xy = self._sample_block_xy(rng, self.obj_range, avoid)
            self._set_object_xyz(i, (xy[0], xy[1], 0.425))

    def _build_obs_map(self) -> None:
        self._map_block_state(1)  # the red block
        self._map(19, (self._pos(2), 1.0))  # the blue block's position; [22:25] stay zero

    def _fill_extra(self, extra: np.ndarray) -> None:
        pass

    def block_force(self) -> np.ndarray:
        return self._sensordata[self._force_adr : self._force_adr + 3].copy()

    def _reward(self) -> tuple[float, bool]:
        sx = self._site_xpos
        red, blue = sx[self._object_sids[0]], sx[self._object_sids[1]]
        dist = math.hypot(red[0] - blue[0], red[1] - blue[1])
        if dist < 0.08 and STACK_Z[0] < red[2] < STACK_Z[1]:
            f = self._sensordata[self._force_adr : self._force_adr + 3]
            if abs((f[0] + f[1] + f[2]) / 3.0) > 1e-7 and dist < 0.04:
                return 1.0, True
            return 0.75, dist < 0.04
        return 0.0, False


# ---------------------------------------------------------------------------------------------
# Hook family (obs 43 = gym's 25-d Fetch observation + 15 hook features + 3-d goal)
# ---------------------------------------------------------------------------------------------
class HookEnv(FetchEnv):
    """Data collection for the hook family (ReSkill's `FetchHook-v0`): the block lies out of reach
    at
    x ∈ 1.8 + [-0.05, 0.10], y ∈ 0.75 ± 0.05; an L-shaped hook lies on the table; the goal is fixed
    at
    (1.65, 0.75, 0.42). Horizon 100, 20 substeps. Reward gym's sparse −(d > 0.05) with d the
    block's 3-d
    distance to the goal (0 at the goal, −1 elsewhere); success d ≤ 0.05 (the reward's condition;
    the original's gym `_is_success` is d < 0.05, different only at exactly 5 cm).

    Observation (gym's FetchEnv layout, then the hook, then the goal):
    ```
    [0:3]   gripper position          [3:6]   block position        [6:9]   block − gripper
    [9:11]  finger positions (r, l)   [11:14] block Euler angles    [14:17] block vel − gripper vel
    (× dt)
    [17:20] block angular vel × dt    [20:23] gripper vel × dt      [23:25] finger vels × dt
    [25:28] hook position             [28:31] hook Euler angles     [31:34] hook vel − gripper vel
    (× dt)
    [34:37] hook angular vel × dt     [37:40] hook − gripper        [40:43] goal
    ```
    """

    scene = "hook.xml"
    horizon = 100
    obs_dim = 43
    object_sites = ("object0", "hook")
    extra_initial_qpos: ClassVar[Mapping[str, Sequence[float]]] = {
        "object0:joint": (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0),
        "hook:joint": (1.35, 0.35, 0.4, 1.0, 0.0, 0.0, 0.0),
    }
    object_x = (1.8 - 0.05, 1.8 + 0.10)

    def __init__(self) -> None:
        super().__init__()
        self.goal = np.array(HOOK_GOAL)

    def _reset_task(self, rng: np.random.Generator) -> None:
        self.goal = np.array(HOOK_GOAL)
        rng.uniform(-0.05, 0.05)  # the original draws (and discards) one number first
        while True:
            x = self.object_x[0] + rng.uniform(0.0, self.object_x[1] - self.object_x[0])
            y = 0.75 + rng.uniform(-0.05, 0.05)
            if (x - HOOK_GOAL[0]) ** 2 + (y - HOOK_GOAL[1]) ** 2 >= 0.01:
                break
        self._set_object_xyz(0, (x, y))

    obs_rot = True
    obs_extra = 9  # goal 3, block Euler angles 3, hook Euler angles 3

    def _build_obs_map(self) -> None:
        dt, x = self.dt, self._col_extra
        grip, block, hook = self._pos(0), self._pos(1), self._pos(2)
        self._map(0, (grip, 1.0))
        self._map(3, (block, 1.0))
        self._map(6, (block, 1.0), (grip, -1.0))
        self._map(9, (self._col_finger, 1.0), n=2)
        self._map(11, (x + 3, 1.0))
        self._map(14, (self._lin(1), dt), (self._lin(0), -dt))
        self._map(17, (self._ang(1), dt))
        self._map(20, (self._lin(0), dt))
        self._map(23, (self._col_finger_vel, dt), n=2)
        self._map(25, (hook, 1.0))
        self._map(28, (x + 6, 1.0))
        self._map(31, (self._lin(2), dt), (self._lin(0), -dt))
        self._map(34, (self._ang(2), dt))
        self._map(37, (hook, 1.0), (grip, -1.0))
        self._map(40, (x, 1.0))

    def _fill_extra(self, extra: np.ndarray) -> None:
        xm, sids = self._site_xmat, self._object_sids
        extra[0:3] = self.goal
        extra[3:6] = mat2euler(xm[sids[0]])
        extra[6:9] = mat2euler(xm[sids[1]])

    def _goal_distance(self) -> float:
        p = self._site_xpos[self._object_sids[0]]
        g = self.goal
        return math.sqrt((p[0] - g[0]) ** 2 + (p[1] - g[1]) ** 2 + (p[2] - g[2]) ** 2)

    def _reward(self) -> tuple[float, bool]:
        far = self._goal_distance() > HOOK_THRESHOLD
        return (-1.0 if far else 0.0), not far


class ComplexHookEnv(HookEnv):
    """ComplexHook (`FetchComplexHook-v0`), primitive-shape port.

    The original draws one of residual-policy-learning's `train_scene_hook_*.xml` scenes per
    episode: a mesh
    object (a tree, a rook, ...; random density and joint damping) and 8-9 flat boxes of clutter on
    a
    heavier table (mass 20000). This port keeps one compiled scene and samples the scene per episode
    instead: the object is a box or an upright cylinder (primitive shapes instead of the meshes) of
    random
    size, density and damping; 8 or 9 clutter boxes (half-sizes x, y ∈ [0.0015, 0.05], z ∈ [0.0001,
    0.005])
    lie on the table top within ±0.3 m of its centre. The object starts resting upright on the
    table at
    x ∈ 1.8 ± 0.05, y ∈ 0.75 ± 0.05 (the original's single-object env). Goal fixed (1.65, 0.75,
    0.42).
    Reward 1 when the object's 3-d distance to the goal is ≤ 0.05, else 0 (the original maps gym's
    sparse
    reward 0 → 1 and −1 → 0). Actions are clipped to ±10 and NaNs zeroed; if the simulator diverges
    (MuJoCo's bad-qacc warning, the counterpart of mujoco_py's exception) the step returns the
    episode's
    first observation as the backup observation, reward 0 and no success. Horizon 100, 20 substeps.

    The object's orientation: the original's `_reset_sim` (complex_hook_env.py) restores the
    state saved after setup and moves only the object's x and y, so every episode starts with the
    object in its settled orientation; here it starts upright with yaw 0 (the primitive's settled
    pose). `random_yaw=True` (ours, off by default; not the original) draws a yaw uniformly in
    [-π, π) per episode instead.

    Success vs the original: the original's `info["is_success"]` is gym's `_is_success`, the
    block's 3-d distance to the goal < 0.05 (0.0 after a simulator failure); here
    `info["success"]` is the reward's condition, distance ≤ 0.05 (they differ only at exactly
    5 cm), and False after a divergence.
    """

    scene = "complex_hook.xml"
    extra_initial_qpos: ClassVar[Mapping[str, Sequence[float]]] = {
        "object0:joint": (1.25, 0.53, 0.6, 1.0, 0.0, 0.0, 0.0),
        "hook:joint": (1.35, 0.35, 0.6, 1.0, 0.0, 0.0, 0.0),
    }
    object_x = (1.8 - 0.05, 1.8 + 0.05)
    n_clutter = 9
    table_top = 0.4
    table_centre = (1.65, 0.75)

    def __init__(self, random_yaw: bool = False) -> None:
        super().__init__()
        self.random_yaw = random_yaw
        """Draw the object's yaw per episode (ours; the original keeps its settled orientation)."""
        m = self.model
        self._obj_gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object0")
        self._obj_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object0")
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object0:joint")
        self._obj_dadr = int(m.jnt_dofadr[jid])
        self._clutter_bids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"clutter{i}")
            for i in range(self.n_clutter)
        ]
        self._clutter_gids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"clutter{i}")
            for i in range(self.n_clutter)
        ]
        self._backup_obs = np.zeros(self.obs_dim, dtype=np.float32)
        self._bad_qacc = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        self.scene_params: dict[str, Any] = {}

    def _randomise_scene(self, rng: np.random.Generator) -> None:
        m = self.model
        shape = "box" if rng.uniform() < 0.5 else "cylinder"
        g = self._obj_gid
        if shape == "box":
            hx, hy, hz = rng.uniform(0.015, 0.03, size=3)
            m.geom_type[g] = mujoco.mjtGeom.mjGEOM_BOX
            m.geom_size[g] = (hx, hy, hz)
            volume = 8.0 * hx * hy * hz
        else:
            r, hz = rng.uniform(0.015, 0.03), rng.uniform(0.015, 0.03)
            hx = hy = r
            m.geom_type[g] = mujoco.mjtGeom.mjGEOM_CYLINDER
            m.geom_size[g] = (r, hz, 0.0)
            volume = math.pi * r * r * 2.0 * hz
        density = rng.uniform(200.0, 250.0)
        mass = density * volume
        if shape == "box":
            inertia = (
                mass / 3.0 * (hy * hy + hz * hz),
                mass / 3.0 * (hx * hx + hz * hz),
                mass / 3.0 * (hx * hx + hy * hy),
            )
        else:
            i_xy = mass * (3.0 * hx * hx + 4.0 * hz * hz) / 12.0
            inertia = (i_xy, i_xy, mass * hx * hx / 2.0)
        b = self._obj_bid
        m.body_mass[b] = mass
        m.body_inertia[b] = inertia
        damping = rng.uniform(1.5, 2.0)
        m.dof_damping[self._obj_dadr : self._obj_dadr + 6] = damping
        n = 8 + int(rng.integers(2))
        cx, cy = self.table_centre
        for i, (bid, gid) in enumerate(zip(self._clutter_bids, self._clutter_gids, strict=True)):
            if i < n:
                sx, sy = rng.uniform(0.0015, 0.05, size=2)
                sz = rng.uniform(0.0001, 0.005)
                px, py = rng.uniform(-0.3, 0.3, size=2)
                m.geom_size[gid] = (sx, sy, sz)
                m.body_pos[bid] = (cx + px, cy + py, self.table_top + sz)
            else:
                m.body_pos[bid] = (cx, cy, -1.0)  # parked under the floor, out of play
        mujoco.mj_setConst(m, self.data)
        self._obj_half_height = hz
        self.scene_params = {
            "shape": shape,
            "size": m.geom_size[g].tolist(),
            "mass": mass,
            "damping": damping,
            "n_clutter": n,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._np_random, self._np_random_seed = _seeded(seed)
        self._randomise_scene(self.np_random)
        obs, info = super().reset(seed=None, options=options)
        self._backup_obs = obs.copy()
        return obs, info

    def _reset_task(self, rng: np.random.Generator) -> None:
        super()._reset_task(rng)
        yaw = rng.uniform(-math.pi, math.pi) if self.random_yaw else 0.0
        adr = self._object_qadr[0]
        self._qpos[adr + 2] = self.table_top + self._obj_half_height
        self._qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self._qvel[self._obj_dadr : self._obj_dadr + 6] = 0.0

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        # clip to ±10 and zero NaNs (as the original; the base then clips to ±1)
        a = np.array(
            [0.0 if v != v else min(max(v, -10.0), 10.0) for v in np.ravel(action).tolist()]
        )
        bad = self._bad_qacc
        before = bad.number
        out = super().step(a)
        if bad.number != before or not np.isfinite(out[0]).all():
            return self._backup_obs.copy(), 0.0, out[2], out[3], {"success": False}
        return out

    def _reward(self) -> tuple[float, bool]:
        ok = self._goal_distance() <= HOOK_THRESHOLD
        return (1.0 if ok else 0.0), ok


def _seeded(seed: int) -> tuple[np.random.Generator, int]:
    from gymnasium.utils import seeding

    return seeding.np_random(seed)
