"""robosuite tasks keep the benchmark's task contract: gymnasium's checker passes, a reset seed
alone fixes the episode, the horizon is a truncation (never a termination), success is robosuite's
own `_check_success`, every task's objects sit in the shared slot layout, and registering the
family (or its data family) does not import robosuite."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from benchmark.tasks import get_task
from benchmark.tasks.robosuite.controllers import CONTROLLERS, object_position
from benchmark.tasks.robosuite.tasks import (
    OBJECT_SLOTS,
    OBS_DIM,
    PROPRIO_DIM,
    ROBOSUITE_TASKS,
    SLOT_DIM,
    RobosuiteEnv,
    make_robosuite_env,
)

pytest.importorskip("robosuite")


def rollout(env, seed: int, steps: int) -> np.ndarray:
    """Observations of `steps` fixed actions after `reset(seed=seed)`."""
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(123).uniform(-1, 1, size=(steps, *env.action_space.shape))
    observations = [obs]
    for action in actions:
        obs, *_ = env.step(action.astype(np.float32))
        observations.append(obs)
    return np.stack(observations)


@pytest.mark.parametrize("env_name", sorted(ROBOSUITE_TASKS))
def test_every_task_passes_gymnasiums_env_checker(env_name):
    env = make_robosuite_env(env_name)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (OBS_DIM,)
    assert env.action_space.shape == (7,)
    spec = get_task(f"robosuite/{env_name}")
    assert spec.horizon == ROBOSUITE_TASKS[env_name].horizon and spec.score is not None


@pytest.mark.parametrize("env_name", sorted(ROBOSUITE_TASKS))
def test_each_slot_holds_one_of_the_tasks_objects_and_the_rest_are_zero(env_name):
    env = make_robosuite_env(env_name)
    obs, _ = env.reset(seed=3)
    sim_env = env.unwrapped.sim_env
    raw = sim_env._get_observations(force_update=True)
    objects = ROBOSUITE_TASKS[env_name].objects
    for slot, name in enumerate(objects):
        np.testing.assert_allclose(object_position(obs, slot), raw[f"{name}_pos"])
        start = PROPRIO_DIM + slot * SLOT_DIM
        np.testing.assert_allclose(obs[start + 3 : start + 7], raw[f"{name}_quat"])
        np.testing.assert_allclose(obs[start + 7 : start + 10], raw[f"{name}_pos"] - obs[21:24])
    assert not obs[PROPRIO_DIM + len(objects) * SLOT_DIM :].any()
    assert len(objects) <= OBJECT_SLOTS
    assert get_task(f"robosuite/{env_name}").data_family == "robosuite"


@pytest.mark.parametrize("env_name", ["Lift", "PickPlace"])
def test_a_reset_seed_alone_fixes_the_first_observation_and_the_trajectory(env_name):
    used = make_robosuite_env(env_name)
    first = rollout(used, seed=7, steps=15)
    rollout(used, seed=8, steps=5)  # the env has lived through another episode since
    again = rollout(used, seed=7, steps=15)
    fresh = rollout(make_robosuite_env(env_name), seed=7, steps=15)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, fresh)
    other, _ = make_robosuite_env(env_name).reset(seed=9)
    assert not np.array_equal(first[0], other), "another seed must place the objects elsewhere"


def test_the_horizon_truncates_and_nothing_terminates():
    env = make_robosuite_env("Lift")
    env.reset(seed=0)
    horizon = ROBOSUITE_TASKS["Lift"].horizon
    zero = np.zeros(7, dtype=np.float32)
    for step in range(1, horizon + 1):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated
        assert truncated == (step == horizon), step


def test_success_and_reward_come_from_robosuites_check_success():
    env = make_robosuite_env("Lift")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert info["success"] == 0.0 and reward == 0.0
    unwrapped = env.unwrapped
    assert isinstance(unwrapped, RobosuiteEnv)
    sim_env = unwrapped.sim_env
    cube_joint = sim_env.cube.joints[0]
    lifted = sim_env.sim.data.get_joint_qpos(cube_joint).copy()
    lifted[2] += 0.2  # 20 cm up: above robosuite's 4 cm margin while it falls for one step
    sim_env.sim.data.set_joint_qpos(cube_joint, lifted)
    sim_env.sim.forward()
    _, reward, terminated, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert info["success"] == 1.0 == float(sim_env._check_success())
    assert reward == pytest.approx(1.0) and not terminated


def test_listing_the_tasks_does_not_import_robosuite():
    code = (
        "import sys; from benchmark.tasks import task_names; "
        "from benchmark.datasets.families import data_family_names; "
        "names = task_names(); assert 'robosuite/Lift' in names, names; "
        "assert 'robosuite' in data_family_names(); "
        "assert 'robosuite' not in sys.modules, 'robosuite imported at registration'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("env_name", sorted(CONTROLLERS))
def test_scripted_controllers_solve_at_least_eight_in_ten_noiseless_episodes(env_name):
    """(`scripts/measure_scripted_policies.py robosuite` measures them over 100 episodes.)"""
    env = make_robosuite_env(env_name)
    solved = 0
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        for _ in range(ROBOSUITE_TASKS[env_name].horizon):
            action, done = CONTROLLERS[env_name](obs)
            obs, _, _, _, info = env.step(action.astype(np.float32))
            if info["success"]:
                solved += 1
                break
            if done:
                break
    assert solved >= 8, f"{env_name}: {solved}/10"
