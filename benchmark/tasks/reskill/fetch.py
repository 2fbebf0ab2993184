"""A lean Fetch arm env on the `mujoco` bindings, with the control and setup of ReSkill's Fetch
envs.

What it keeps from the original (`reskill/rl/envs/fetch_stack_env.py`, `robot_env.py`, gym's
`fetch_env.py`):
- Action: 4-d in [-1, 1], clipped; xyz × 0.05 m added to the gripper body's current position
through the
  mocap body (orientation fixed: the quaternion delta (1, 0, 1, 0) is added to the body's
  quaternion, as the
  original does); the gripper value is added to both fingers' current positions as the target of
  their
  position servos (ctrlrange [0, 0.2]); zero when the gripper is blocked.
- `n_substeps` physics steps of 0.002 s per env step; after them the blocked gripper's fingers are
set to 0
  and the model is forwarded; observations read the simulator as the original did (positions from
  the last
  substep's forward pass, velocities as site Jacobian × qvel, scaled by the env step's duration).
- Setup: the initial joint positions, the mocap welds reset, the gripper moved to its start pose
  ([-0.498, 0.005, -0.431 + 0.2] from the grip site) by 10 env steps; the initial gripper position
  and the
  block's height are read after them.

What differs: the whole integration state after setup is restored at every reset (the original
restored
qpos/qvel/time only and left the solver's warm start and the controls of the previous episode), so
that
`reset(seed=s)` alone determines the episode. Observations are flat float32 arrays (the agent's
view,
observation + goal, as ReSkill's training and data scripts concatenate them), not dicts.
"""

from __future__ import annotations

import copy
import importlib.util
import math
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium as gym
import numpy as np

from benchmark.tasks.lazy import lazy_module

if TYPE_CHECKING:
    import mujoco
else:  # imported when the first env is built: registering the tasks imports no simulator
    mujoco = lazy_module("mujoco")

ASSETS = Path(__file__).resolve().parent / "assets"
ACTION_SCALE = 0.05
"""Metres of end-effector motion per unit of action (`_set_action`: pos_ctrl *= 0.05)."""
GRIPPER_EXTRA_HEIGHT = 0.2
_GRIPPER_START_OFFSET = (-0.498, 0.005, -0.431)
_QUAT_DELTA = np.array([1.0, 0.0, 1.0, 0.0])
_SETUP_STEPS = 10

ROBOT_INITIAL_QPOS: dict[str, float] = {
    "robot0:slide0": 0.405,
    "robot0:slide1": 0.48,
    "robot0:slide2": 0.0,
}


def fetch_assets_dir() -> Path:
    """gymnasium-robotics' shipped Fetch assets (robot.xml, shared.xml, meshes), found without
    importing it."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            "the ReSkill tasks include gymnasium-robotics' Fetch robot model: "
            "pip install gymnasium-robotics==1.4.2"
        )
    return Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"


def scene_xml(scene: str) -> str:
    """The scene's XML with the asset paths filled in."""
    text = (ASSETS / scene).read_text()
    return text.replace("@FETCH@", str(fetch_assets_dir())).replace("@HERE@", str(ASSETS))


@cache
def _compiled(scene: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(scene_xml(scene))


def load_model(scene: str) -> mujoco.MjModel:
    """A private copy of the compiled scene (compiling once per process; envs may edit their
    copy)."""
    return copy.copy(_compiled(scene))


_EPS4 = float(np.finfo(np.float64).eps) * 4.0


def mat2euler(m: np.ndarray) -> tuple[float, float, float]:
    """Euler angles of a row-major 3×3 rotation (9 values), the convention of gym's
    `rotations.mat2euler`."""
    m00, m01, m02, m10, m11, m12, _m20, _m21, m22 = m.tolist()
    cy = math.sqrt(m22 * m22 + m12 * m12)
    if cy > _EPS4:
        return (-math.atan2(m12, m22), -math.atan2(-m02, cy), -math.atan2(m01, m00))
    return (0.0, -math.atan2(-m02, cy), -math.atan2(-m10, m11))


class FetchEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base: model, setup, control and the per-step loop. Subclasses define the scene, the
    initial-state
    sampling (`_reset_task`), the observation (`_write_obs`) and the reward (`_reward`)."""

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's Env declares it per instance)

    scene: ClassVar[str]
    horizon: ClassVar[int]
    n_substeps: ClassVar[int] = 20
    obs_dim: ClassVar[int]
    block_gripper: ClassVar[bool] = False
    obs_rot: ClassVar[bool] = False
    """Whether the observation uses the sites' angular velocities."""
    obs_extra: ClassVar[int] = 3
    """Entries of the observation source that `_fill_extra` writes (the goal, angles)."""
    object_sites: ClassVar[Sequence[str]] = ("object0",)
    extra_initial_qpos: ClassVar[Mapping[str, Sequence[float]]] = {
        "object0:joint": (1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0),
    }

    def __init__(self) -> None:
        super().__init__()
        self.model = load_model(self.scene)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        self.dt = self.n_substeps * m.opt.timestep
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(self.obs_dim,), dtype=np.float32
        )

        # ids and addresses, resolved once
        self._grip_sid = self._site("robot0:grip")
        self._gripper_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot0:gripper_link")
        robot_joints = [
            j
            for j in range(m.njnt)
            if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "").startswith("robot")
        ]
        # gripper_state = the last two robot joints' qpos (r then l finger, as in gym's
        # robot_get_obs)
        self._finger_qadr = np.array([m.jnt_qposadr[j] for j in robot_joints[-2:]])
        self._finger_dadr = np.array([m.jnt_dofadr[j] for j in robot_joints[-2:]])
        self._act_qadr = np.array(
            [m.jnt_qposadr[m.actuator_trnid[a, 0]] for a in range(m.nu)], dtype=np.int64
        )
        self._act_qadr_list = [int(a) for a in self._act_qadr]
        self._object_sids = [self._site(s) for s in self.object_sites]
        self._vel_sids = [self._grip_sid, *self._object_sids]
        self._object_qadr = [
            m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{s}:joint")]
            for s in self.object_sites
        ]
        # views into the simulator (stable for the data's lifetime)
        self._qpos = d.qpos
        self._qvel = d.qvel
        self._ctrl = d.ctrl
        self._site_xpos = d.site_xpos
        self._site_xmat = d.site_xmat
        self._mocap_pos = d.mocap_pos
        self._mocap_quat = d.mocap_quat
        self._xpos = d.xpos
        self._xquat = d.xquat
        self._sensordata = d.sensordata
        self._mocap_pos0 = d.mocap_pos[0]
        self._mocap_quat0 = d.mocap_quat[0]
        self._gripper_xpos = d.xpos[self._gripper_bid]
        self._gripper_xquat = d.xquat[self._gripper_bid]
        self._init_observation()
        self.goal = np.zeros(3)
        self._t = 0

        self._env_setup()
        self.initial_gripper_xpos = self._site_xpos[self._grip_sid].copy()
        self.height_offset = float(self._site_xpos[self._object_sids[0], 2])
        self._after_setup()
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._init_state = np.empty(mujoco.mj_stateSize(m, self._state_spec))
        mujoco.mj_getState(m, d, self._init_state, self._state_spec)

    # ---- setup -------------------------------------------------------------------------------
    def _site(self, name: str) -> int:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            raise KeyError(f"site {name!r} not in {self.scene}")
        return int(sid)

    def set_joint_qpos(self, name: str, value: Sequence[float] | float) -> None:
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        adr = self.model.jnt_qposadr[jid]
        vals = np.atleast_1d(np.asarray(value, dtype=np.float64))
        self.data.qpos[adr : adr + len(vals)] = vals

    def _env_setup(self) -> None:
        m, d = self.model, self.data
        qpos0: dict[str, Sequence[float] | float] = {
            **ROBOT_INITIAL_QPOS,
            **self.extra_initial_qpos,
        }
        for name, value in qpos0.items():
            self.set_joint_qpos(name, value)
        for i in range(m.neq):  # reset the mocap weld: no offset, identity relative rotation
            if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                m.eq_data[i, 0:6] = 0.0
                m.eq_data[i, 6:10] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(m, d)
        target = np.array(_GRIPPER_START_OFFSET)
        target[2] += GRIPPER_EXTRA_HEIGHT
        d.mocap_pos[0] = target + d.site_xpos[self._grip_sid]
        d.mocap_quat[0] = (1.0, 0.0, 1.0, 0.0)
        for _ in range(_SETUP_STEPS):
            mujoco.mj_step(m, d, nstep=self.n_substeps)

    def _after_setup(self) -> None:
        """Model edits the original made after its setup (e.g. SlipperyPush's friction)."""

    # ---- task hooks ----------------------------------------------------------------------------
    def _reset_task(self, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def _build_obs_map(self) -> None:
        """Fill `self._obs_map` (obs_dim × source length) with `_map` (see `_init_observation`)."""
        raise NotImplementedError

    def _fill_extra(self, extra: np.ndarray) -> None:
        """Write the non-physics entries of the observation source (the goal, Euler angles)."""
        raise NotImplementedError

    def _reward(self) -> tuple[float, bool]:
        raise NotImplementedError

    def _set_object_xyz(self, i: int, xyz: Sequence[float]) -> None:
        adr = self._object_qadr[i]
        self._qpos[adr : adr + len(xyz)] = xyz

    # ---- gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, self._init_state, self._state_spec)
        self._reset_task(self.np_random)
        mujoco.mj_forward(m, d)
        self._t = 0
        obs = self._observe()
        _, success = self._reward()
        return obs, {"success": success}

    def _apply_action(self, action: np.ndarray) -> None:
        ax, ay, az, ag = (min(max(v, -1.0), 1.0) for v in action.tolist())
        qpos, ctrl = self._qpos, self._ctrl
        g = 0.0 if self.block_gripper else ag
        for i, adr in enumerate(self._act_qadr_list):
            ctrl[i] = qpos[adr] + g
        x, y, z = self._gripper_xpos.tolist()
        self._mocap_pos0[:] = (x + ax * ACTION_SCALE, y + ay * ACTION_SCALE, z + az * ACTION_SCALE)
        np.add(self._gripper_xquat, _QUAT_DELTA, out=self._mocap_quat0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._apply_action(np.asarray(action, dtype=np.float64))
        m, d = self.model, self.data
        mujoco.mj_step(m, d, nstep=self.n_substeps)
        if self.block_gripper:
            self._finger_q[:] = 0.0
            mujoco.mj_forward(m, d)
        self._t += 1
        obs = self._observe()
        reward, success = self._reward()
        return obs, reward, False, self._t >= self.horizon, {"success": success}

    def _observe(self) -> np.ndarray:
        """The observation, as one matrix-vector product of a fixed map and the source vector.

        Source: [every site's position (`site_xpos`, 3 per site), the observed sites' linear
        velocities (Jacobian × qvel; the grip site, then the objects), their angular velocities
        (with `obs_rot`), finger qpos 2, finger qvel 2, extra (`obs_extra`, written by
        `_fill_extra`)]. The map (built once) copies, differences
        and scales (× dt) these into the task's layout; the per-step cost is a few calls into
        MuJoCo and numpy, without allocations except the float32 result.
        """
        m, d = self.model, self.data
        self._src_pos[:] = self._site_xpos_flat
        views, k, rot = self._jac_views, self._n_sites, self.obs_rot
        for i, sid in enumerate(self._vel_sids):
            mujoco.mj_jacSite(m, d, views[i], views[k + i] if rot else None, sid)
        np.dot(self._jac, self._qvel, out=self._src_vel)
        self._src_finger[:] = self._finger_q
        self._src_finger_vel[:] = self._finger_v
        self._fill_extra(self._src_extra)
        np.dot(self._obs_map, self._src, out=self._buf)
        return self._buf.astype(np.float32)

    # ---- observation map -----------------------------------------------------------------------
    def _init_observation(self) -> None:
        k = self._n_sites = len(self._vel_sids)
        nv_rows = 6 * k if self.obs_rot else 3 * k
        npos = 3 * self.model.nsite
        self._jac = np.zeros((nv_rows, self.model.nv))
        self._jac_views = [self._jac[3 * i : 3 * i + 3] for i in range(nv_rows // 3)]
        self._site_xpos_flat = self._site_xpos.reshape(-1)  # a view: no copy per step
        q0, q1 = (int(a) for a in self._finger_qadr)
        v0, v1 = (int(a) for a in self._finger_dadr)
        if (q1, v1) != (q0 + 1, v0 + 1):
            raise ValueError("the finger joints are expected to be adjacent")
        self._finger_q = self._qpos[q0 : q0 + 2]
        self._finger_v = self._qvel[v0 : v0 + 2]
        self._col_vel = npos
        self._col_rot = npos + 3 * k
        self._col_finger = npos + nv_rows
        self._col_finger_vel = self._col_finger + 2
        self._col_extra = self._col_finger + 4
        src = self._src = np.zeros(self._col_extra + self.obs_extra)
        self._src_pos = src[:npos]
        self._src_vel = src[npos : npos + nv_rows]
        self._src_finger = src[self._col_finger : self._col_finger + 2]
        self._src_finger_vel = src[self._col_finger_vel : self._col_finger_vel + 2]
        self._src_extra = src[self._col_extra :]
        self._obs_map = np.zeros((self.obs_dim, len(src)))
        self._buf = np.zeros(self.obs_dim)
        self._build_obs_map()

    def _map(self, row: int, *terms: tuple[int, float], n: int = 3) -> None:
        """Observation rows [row, row + n) += Σ coef × source[col : col + n]."""
        for col, coef in terms:
            for j in range(n):
                self._obs_map[row + j, col + j] += coef

    def _pos(self, i: int) -> int:
        """Source column of observed site i's position (0: the grip site, then the objects)."""
        return 3 * self._vel_sids[i]

    def _lin(self, i: int) -> int:
        return self._col_vel + 3 * i

    def _ang(self, i: int) -> int:
        return self._col_rot + 3 * i

    def _map_block_state(self, n_blocks: int) -> None:
        """ReSkill's block layout: grip pos 3, finger state 2, grip vel 3, finger vel 2, then per
        block pos 3, pos relative to the gripper 3, velocity relative to the gripper 3 (velocities
        × dt)."""
        dt = self.dt
        self._map(0, (self._pos(0), 1.0))
        self._map(3, (self._col_finger, 1.0), n=2)
        self._map(5, (self._lin(0), dt))
        self._map(8, (self._col_finger_vel, dt), n=2)
        for b in range(n_blocks):
            row = 10 + 9 * b
            self._map(row, (self._pos(1 + b), 1.0))
            self._map(row + 3, (self._pos(1 + b), 1.0), (self._pos(0), -1.0))
            self._map(row + 6, (self._lin(1 + b), dt), (self._lin(0), -dt))

    def _sample_block_xy(
        self, rng: np.random.Generator, obj_range: float, avoid: list[np.ndarray]
    ) -> np.ndarray:
        """A block position as ReSkill samples it: around the initial gripper position shifted by
        -0.05,
        at least 0.1 from the gripper and 0.05 from `avoid` (which it extends)."""
        home = self.initial_gripper_xpos[:2]
        while True:
            xy = home + rng.uniform(-obj_range, obj_range, size=2) - 0.05
            if np.linalg.norm(xy - home) >= 0.1 and all(
                np.linalg.norm(xy - other) >= 0.05 for other in avoid
            ):
                avoid.append(xy)
                return xy
