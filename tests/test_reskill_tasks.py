"""The ReSkill Fetch tasks: env contract, observation layout, rewards, physics differences,
seeding."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from gymnasium.utils.env_checker import check_env

from benchmark.tasks import get_task
from benchmark.tasks.reskill import envs
from benchmark.tasks.reskill.tasks import TASK_CLASSES

NAMES = sorted(TASK_CLASSES)
_CACHE: dict[str, envs.FetchEnv] = {}


def env_for(name: str) -> envs.FetchEnv:
    if name not in _CACHE:
        _CACHE[name] = TASK_CLASSES[name]()
    return _CACHE[name]


def settle(env: envs.FetchEnv, steps: int = 1) -> tuple[np.ndarray, float, dict]:
    mujoco.mj_forward(env.model, env.data)
    out = None
    for _ in range(steps):
        out = env.step(np.zeros(4, dtype=np.float32))
    assert out is not None
    return out[0], out[1], out[4]


@pytest.mark.parametrize("name", NAMES)
def test_registered_metadata(name: str) -> None:
    spec = get_task(name)
    cls = TASK_CLASSES[name]
    assert spec.horizon == cls.horizon
    assert spec.version == ("2" if name == "reskill/complex_hook" else "1")
    assert spec.data_family == ("hook" if "hook" in name else "blocks")
    assert spec.score is not None and spec.score.kind == "return"
    low, high = {"reskill/hook": (-100.0, 0.0)}.get(name, (0.0, float(cls.horizon)))
    assert (spec.score.low, spec.score.high) == (low, high)
    env = spec.make_env()
    assert isinstance(env, cls)


@pytest.mark.parametrize("name", NAMES)
def test_gymnasium_env_checker(name: str) -> None:
    check_env(TASK_CLASSES[name](), skip_render_check=True)


@pytest.mark.parametrize("name", NAMES)
def test_truncates_at_horizon_and_never_terminates(name: str) -> None:
    env = env_for(name)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert "success" in info
    rng = np.random.default_rng(0)
    for t in range(env.horizon):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, 4).astype(np.float32)
        )
        assert not terminated
        assert truncated == (t == env.horizon - 1)
        assert isinstance(reward, float) and "success" in info
        assert np.isfinite(obs).all()


@pytest.mark.parametrize("name", NAMES)
def test_reset_seed_alone_determines_the_episode(name: str) -> None:
    a, b = env_for(name), TASK_CLASSES[name]()
    obs_a, _ = a.reset(seed=7)
    for _ in range(5):
        a.step(np.ones(4, dtype=np.float32))
    obs_a2, _ = a.reset(seed=7)
    obs_b, _ = b.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_a2)
    np.testing.assert_array_equal(obs_a, obs_b)
    acts = np.random.default_rng(3).uniform(-1, 1, (10, 4)).astype(np.float32)
    ra = [a.step(x)[0] for x in acts]
    rb = [b.step(x)[0] for x in acts]
    np.testing.assert_array_equal(np.array(ra), np.array(rb))
    other, _ = b.reset(seed=8)
    assert not np.array_equal(other, obs_a)


# ---- observation layouts --------------------------------------------------------------------
def _site(env: envs.FetchEnv, name: str) -> np.ndarray:
    return env.data.site_xpos[env._site(name)].copy()


@pytest.mark.parametrize(
    "name", ["reskill/place_multigoal", "reskill/slippery_push", "reskill/table_cleanup"]
)
def test_block_layout(name: str) -> None:
    env = env_for(name)
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(4):
        obs, *_ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    grip, block = _site(env, "robot0:grip"), _site(env, "object0")
    np.testing.assert_allclose(obs[0:3], grip, atol=1e-6)
    r = env.model.joint("robot0:r_gripper_finger_joint")
    l_ = env.model.joint("robot0:l_gripper_finger_joint")
    np.testing.assert_allclose(obs[3:5], env.data.qpos[[r.qposadr[0], l_.qposadr[0]]], atol=1e-6)
    np.testing.assert_allclose(
        obs[8:10], env.data.qvel[[r.dofadr[0], l_.dofadr[0]]] * env.dt, atol=1e-6
    )
    np.testing.assert_allclose(obs[10:13], block, atol=1e-6)
    np.testing.assert_allclose(obs[13:16], block - grip, atol=1e-6)
    # velocities: site Jacobian × qvel × dt; the block's relative to the gripper's
    jac = np.zeros((3, env.model.nv))
    mujoco.mj_jacSite(env.model, env.data, jac, None, env._site("robot0:grip"))
    gv = jac @ env.data.qvel * env.dt
    mujoco.mj_jacSite(env.model, env.data, jac, None, env._site("object0"))
    bv = jac @ env.data.qvel * env.dt
    np.testing.assert_allclose(obs[5:8], gv, atol=1e-6)
    np.testing.assert_allclose(obs[16:19], bv - gv, atol=1e-6)
    np.testing.assert_allclose(obs[19:22], env.goal, atol=1e-6)
    np.testing.assert_array_equal(obs[22:25], 0.0)


def test_pyramid_layout_uses_the_big_block_as_goal() -> None:
    env = env_for("reskill/pyramid_stack")
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(obs[10:13], _site(env, "object0"), atol=1e-6)
    np.testing.assert_allclose(obs[19:22], _site(env, "object1"), atol=1e-6)
    np.testing.assert_array_equal(obs[22:25], 0.0)


@pytest.mark.parametrize("name", ["reskill/hook", "reskill/complex_hook"])
def test_hook_layout(name: str) -> None:
    env = env_for(name)
    env.reset(seed=4)
    obs, *_ = env.step(np.array([0.3, -0.2, 0.1, 1.0], dtype=np.float32))
    grip, block, hook = _site(env, "robot0:grip"), _site(env, "object0"), _site(env, "hook")
    np.testing.assert_allclose(obs[0:3], grip, atol=1e-6)
    np.testing.assert_allclose(obs[3:6], block, atol=1e-6)
    np.testing.assert_allclose(obs[6:9], block - grip, atol=1e-6)
    np.testing.assert_allclose(obs[25:28], hook, atol=1e-6)
    np.testing.assert_allclose(obs[37:40], hook - grip, atol=1e-6)
    np.testing.assert_allclose(obs[40:43], envs.HOOK_GOAL, atol=1e-6)
    np.testing.assert_allclose(
        obs[28:31], envs.mat2euler(env.data.site_xmat[env._site("hook")]), atol=1e-6
    )
    np.testing.assert_allclose(
        obs[11:14], envs.mat2euler(env.data.site_xmat[env._site("object0")]), atol=1e-6
    )
    jac, jacr = np.zeros((3, env.model.nv)), np.zeros((3, env.model.nv))
    mujoco.mj_jacSite(env.model, env.data, jac, None, env._site("robot0:grip"))
    gv = jac @ env.data.qvel * env.dt
    np.testing.assert_allclose(obs[20:23], gv, atol=1e-6)
    mujoco.mj_jacSite(env.model, env.data, jac, jacr, env._site("hook"))
    np.testing.assert_allclose(obs[31:34], jac @ env.data.qvel * env.dt - gv, atol=1e-6)
    np.testing.assert_allclose(obs[34:37], jacr @ env.data.qvel * env.dt, atol=1e-6)


def test_mat2euler_convention() -> None:
    c, s_ = math.cos(0.3), math.sin(0.3)
    assert envs.mat2euler(np.array([c, -s_, 0, s_, c, 0, 0, 0, 1.0])) == pytest.approx((0, 0, 0.3))
    assert envs.mat2euler(np.array([1, 0, 0, 0, c, -s_, 0, s_, c])) == pytest.approx((0.3, 0, 0))
    assert envs.mat2euler(np.array([c, 0, s_, 0, 1, 0, -s_, 0, c])) == pytest.approx((0, 0.3, 0))


# ---- rewards in constructed states ----------------------------------------------------------
@pytest.mark.parametrize("name", ["reskill/place_multigoal", "reskill/slippery_push"])
def test_place_reward(name: str) -> None:
    env = env_for(name)
    env.reset(seed=5)
    g = env.goal
    env._set_object_xyz(0, (g[0] + 0.01, g[1] - 0.01, 0.4247))
    _, reward, info = settle(env)
    assert reward == 1.0 and info["success"]
    env.reset(seed=5)
    env._set_object_xyz(0, (g[0] + 0.03, g[1] + 0.01, 0.4247))  # 3.2 cm away
    _, reward, info = settle(env)
    assert reward == 0.0 and not info["success"]


def test_cleanup_reward() -> None:
    env = env_for("reskill/table_cleanup")
    env.reset(seed=6)
    env._set_object_xyz(0, (1.4, 1.06, 0.4435))  # resting on the tray base
    obs, reward, info = settle(env, 2)
    assert env.tray_force()[2] > envs.CLEANUP_FORCE_Z
    assert info["success"]
    assert reward == pytest.approx(min(1.0, math.exp(10 * float(obs[2]) - 5)), abs=1e-5)
    # gripper lowered: the reward shrinks with its height
    env.reset(seed=6)
    env._set_object_xyz(0, (1.4, 1.06, 0.4435))
    for _ in range(6):
        obs, reward, *_ = env.step(np.array([0.0, 0.0, -0.4, 0.0], dtype=np.float32))
    assert obs[2] < 0.5
    assert 0.0 < reward < 1.0 and reward == pytest.approx(math.exp(10 * float(obs[2]) - 5), 1e-3)
    # in the tray region but not resting on the base (falling): no reward
    env.reset(seed=6)
    env._set_object_xyz(0, (1.4, 1.06, 0.65))
    _, reward, info = settle(env)
    assert env.tray_force()[2] < envs.CLEANUP_FORCE_Z
    assert reward == 0.0 and not info["success"]
    # on the table outside the tray
    env.reset(seed=6)
    _, reward, info = settle(env)
    assert reward == 0.0 and not info["success"]


def test_pyramid_reward() -> None:
    env = env_for("reskill/pyramid_stack")
    env.reset(seed=7)
    env._set_object_xyz(1, (1.30, 0.75, 0.435))
    env._set_object_xyz(0, (1.30, 0.75, 0.4951))
    _, reward, info = settle(env)
    assert abs(env.block_force().mean()) > 1e-7  # still settling: the sensor reads the motion
    assert reward == 1.0 and info["success"]
    _, reward, info = settle(env, 8)  # settled: the free joint carries (almost) nothing
    assert abs(env.block_force().mean()) <= 1e-7
    assert reward == 0.75 and info["success"]
    # not on top: red block on the table next to the big one
    env.reset(seed=7)
    env._set_object_xyz(1, (1.30, 0.75, 0.435))
    env._set_object_xyz(0, (1.30, 0.81, 0.425))
    _, reward, info = settle(env)
    assert reward == 0.0 and not info["success"]


@pytest.mark.parametrize("name", ["reskill/hook", "reskill/complex_hook"])
def test_hook_rewards(name: str) -> None:
    env = env_for(name)
    env.reset(seed=8)
    adr = env._object_qadr[0]
    z = float(env.data.qpos[adr + 2])
    hit = 1.0 if name == "reskill/complex_hook" else 0.0
    env._set_object_xyz(0, (1.65 + 0.02, 0.75, z))
    _, reward, info = settle(env)
    assert reward == hit and info["success"]
    env.reset(seed=8)
    env._set_object_xyz(0, (1.65 + 0.07, 0.75, z))
    _, reward, info = settle(env)
    assert reward == (0.0 if name == "reskill/complex_hook" else -1.0) and not info["success"]


def test_complex_hook_clips_nan_actions_and_varies_the_scene() -> None:
    env = env_for("reskill/complex_hook")
    env.reset(seed=0)
    obs, *_ = env.step(np.array([np.nan, 20.0, -20.0, np.nan], dtype=np.float32))
    assert np.isfinite(obs).all()
    shapes = set()
    sizes = set()
    for seed in range(8):
        env.reset(seed=seed)
        shapes.add(env.scene_params["shape"])
        sizes.add(tuple(np.round(env.scene_params["size"], 6)))
    assert shapes == {"box", "cylinder"} and len(sizes) == 8


# ---- physics differences ----------------------------------------------------------------------
def test_substeps_and_timestep() -> None:
    for name, cls in TASK_CLASSES.items():
        env = env_for(name)
        assert env.model.opt.timestep == 0.002
        assert cls.n_substeps == (50 if name == "reskill/pyramid_stack" else 20)
        assert env.dt == pytest.approx(cls.n_substeps * 0.002)


def test_slippery_push_friction_and_blocked_gripper() -> None:
    env = env_for("reskill/slippery_push")
    np.testing.assert_allclose(
        env.model.geom_friction, np.tile([0.25, 5e-3, 1e-4], (env.model.ngeom, 1))
    )
    other = env_for("reskill/place_multigoal")
    assert other.model.geom_friction[other.model.geom("object0").id][0] == 1.0
    env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32))  # "open"
    np.testing.assert_array_equal(obs[3:5], 0.0)
    other.reset(seed=0)
    for _ in range(5):
        obs, *_ = other.step(np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32))
    assert obs[3] > 0.02  # the free gripper opens


def test_block_masses_and_sizes() -> None:
    m = env_for("reskill/pyramid_stack").model
    assert m.body("object0").mass[0] == pytest.approx(2.0)
    assert m.body("object1").mass[0] == pytest.approx(10.0)
    np.testing.assert_allclose(m.geom("object0").size, [0.025] * 3)
    np.testing.assert_allclose(m.geom("object1").size, [0.035] * 3)
    assert m.sensor("force_sensor").objid[0] == m.site("object1").id
    for name in ("reskill/place_multigoal", "reskill/table_cleanup", "reskill/slippery_push"):
        mm = env_for(name).model
        assert mm.body("object0").mass[0] == pytest.approx(2.0)
        np.testing.assert_allclose(mm.geom(mm.body("table0").geomadr[0]).size, [0.35, 0.55, 0.2])


def test_tray_geometry_and_sensor() -> None:
    env = env_for("reskill/table_cleanup")
    m = env.model
    env.reset(seed=0)
    np.testing.assert_allclose(env.data.xpos[m.body("tray").id], [1.4, 1.2, 0.45])
    np.testing.assert_allclose(env.data.xpos[m.body("tray_base").id], [1.4, 1.06, 0.41])
    for side, sign in (("tray_side1", 1), ("tray_side2", -1)):
        q = m.body(side).quat
        assert 2 * math.atan2(q[1], q[0]) == pytest.approx(sign * 0.84, abs=1e-6)
    assert m.sensor("force_sensor").objid[0] == m.site("tray_sensor").id
    # the base's own weight, as the reward's threshold assumes
    assert env.tray_force()[2] == pytest.approx(2000 * 9.81, rel=1e-6)


def test_complex_hook_keeps_the_settled_orientation_unless_random_yaw() -> None:
    def yaws(env: envs.ComplexHookEnv) -> list[float]:
        out = []
        for seed in range(6):
            env.reset(seed=seed)
            adr = env._object_qadr[0]
            w, x, y, z = env.data.qpos[adr + 3 : adr + 7]
            assert x == 0.0 and y == 0.0  # upright either way
            out.append(2 * math.atan2(z, w))
        return out

    default = env_for("reskill/complex_hook")
    assert isinstance(default, envs.ComplexHookEnv) and not default.random_yaw
    assert yaws(default) == [0.0] * 6  # as the original's _reset_sim: orientation untouched
    random = yaws(envs.ComplexHookEnv(random_yaw=True))
    assert len(set(random)) == 6 and all(-math.pi <= v <= math.pi for v in random)


def test_complex_hook_table_and_goal() -> None:
    env = env_for("reskill/complex_hook")
    m = env.model
    assert m.body("table0").mass[0] == pytest.approx(20000)
    np.testing.assert_allclose(env.goal, [1.65, 0.75, 0.42])
    env.reset(seed=3)
    assert env.scene_params["n_clutter"] in (8, 9)
