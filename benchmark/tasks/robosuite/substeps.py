"""robosuite's env step, with the arm's OSC torques of the in-between physics substeps computed
directly: the same numbers, a third of the time.

A robosuite policy step runs 25 physics substeps, and at each one robosuite's robot, composite
controller and OSC controller objects refresh their state and recompute the arm's torques; ~73%
of a step goes to that bookkeeping (`docs/long-horizon.md`, "Step rate"). `FastStep` runs the
first substep of every policy step through robosuite's own code (which sets the controller's goal
from the action and does the robot's per-action bookkeeping) and the other substeps with the same
arithmetic in the same order on the same arrays, calling robosuite's own compiled OSC functions
(`opspace_matrices`, `nullspace_torques`, `orientation_error`). The gripper's command does not
change between substeps (its controller has no interpolator: it rescales the action once), so it
stays where the first substep wrote it. Everything else of `MujocoEnv.step` (observables at every
substep, the reward, the observations) is robosuite's.

The result is the same simulation bit for bit (`tests/test_robosuite_substeps.py` compares every
state, observation and reward against robosuite's own step), so this is no deviation from
robosuite. `FastStep.unsupported` names any configuration it does not reproduce (another
controller, an interpolator, robosuite's full physics), and the env then uses robosuite's step.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

ARM, GRIPPER = "right", "right_gripper"
ROBOSUITE_VERSION = "1.5.2"
"""The robosuite whose step and OSC controller `FastStep` reproduces."""


def unsupported(sim_env: Any) -> str | None:
    """Why `FastStep` cannot reproduce `sim_env.step`, or None where it can.

    Args:
        sim_env: a robosuite environment.

    Returns:
        A sentence naming the first setting it does not reproduce, or None.
    """
    import robosuite

    if robosuite.__version__ != ROBOSUITE_VERSION:
        return f"robosuite {robosuite.__version__} (its code was read at {ROBOSUITE_VERSION})"
    if sim_env.has_renderer or sim_env.viewer is not None:
        return "a renderer (its viewer is updated at every step)"
    if not sim_env.lite_physics:
        return "robosuite's full physics (lite_physics=False)"
    if len(sim_env.robots) != 1:
        return f"{len(sim_env.robots)} robots"
    composite = sim_env.robots[0].composite_controller
    if type(composite).__name__ != "CompositeController":
        return f"the composite controller {type(composite).__name__}"
    if set(composite.part_controllers) != {ARM, GRIPPER}:
        return f"the controller parts {sorted(composite.part_controllers)}"
    arm, gripper = composite.part_controllers[ARM], composite.part_controllers[GRIPPER]
    settings = {
        "arm controller": (type(arm).__name__, "OperationalSpaceController"),
        "gripper controller": (type(gripper).__name__, "SimpleGripController"),
        "arm input_ref_frame": (arm.input_ref_frame, "base"),
        "arm uncoupling": (arm.uncoupling, True),
        "arm interpolator": (arm.interpolator_pos or arm.interpolator_ori, None),
        "gripper interpolator": (gripper.interpolator, None),
        "arm reference sites": (arm.num_ref_sites, 1),
    }
    for name, (value, needed) in settings.items():
        if value != needed:
            return f"{name} {value!r} (reproduced: {needed!r})"
    return None


class FastStep:
    """`sim_env.step(action)` with the arm's torques of substeps 2-25 computed directly.

    Args:
        sim_env: a robosuite environment for which `unsupported` is None.
    """

    def __init__(self, sim_env: Any) -> None:
        reason = unsupported(sim_env)
        if reason is not None:
            raise ValueError(f"FastStep does not reproduce {reason}")
        from robosuite.utils import control_utils

        self.env = sim_env
        arm = self.arm
        self._opspace = control_utils.opspace_matrices
        self._nullspace = control_utils.nullspace_torques
        self._orientation_error = control_utils.orientation_error
        model = sim_env.sim.model
        self._eef = model.site_name2id(arm.ref_name)
        self._centre = model.site_name2id(f"{arm.naming_prefix}{arm.part_name}_center")
        self._qvel = list(arm.qvel_index)
        self._qpos = list(arm.qpos_index)
        self._actuators = sim_env.robots[0]._ref_actuators_indexes_dict[ARM]
        self._substeps = int(sim_env.control_timestep / sim_env.model_timestep)
        ranges = model.actuator_ctrlrange[self._actuators]
        self._ctrl_low, self._ctrl_high = ranges[:, 0], ranges[:, 1]
        nv = model.nv
        self._jacobians = tuple(np.zeros((3, nv)) for _ in range(4))
        self._full_mass = np.zeros((nv, nv))

    @property
    def arm(self) -> Any:
        """The arm's OSC controller (a reset makes a new one, so it is looked up each time)."""
        return self.env.robots[0].composite_controller.part_controllers[ARM]

    def __call__(self, action: np.ndarray) -> tuple[Any, float, bool, dict[str, Any]]:
        """One policy step, as `MujocoEnv.step` (robosuite 1.5.2) takes it without a viewer."""
        env = self.env
        if env.done:
            raise ValueError("executing action in terminated episode")
        env.timestep += 1
        for substep in range(self._substeps):
            env.sim.step1()
            if substep == 0:
                env._pre_action(action, True)
            else:
                self._arm_torques()
            env.sim.step2()
            env._update_observables()
        env.cur_time += env.control_timestep
        reward, done, info = env._post_action(action)
        return env._get_observations(), reward, done, info

    def _arm_torques(self) -> None:
        """Write the arm's OSC torques for the current substep, as robosuite's controller would.

        The same operations in the same order as `Robot.control(policy_step=False)` with
        `OperationalSpaceController.run_controller` (input frame "base", uncoupled, no
        interpolator), so the result is identical to the last bit.
        """
        arm, sim = self.arm, self.env.sim
        model, data = sim.model._model, sim.data._data
        jacp, jacr, centre_jacp, centre_jacr = self._jacobians
        mujoco.mj_jacSite(model, data, jacp, jacr, self._eef)
        mujoco.mj_jacSite(model, data, centre_jacp, centre_jacr, self._centre)
        mujoco.mj_fullM(model, self._full_mass, data.qM)
        qvel, index = data.qvel, self._qvel
        # the memory layouts of robosuite's arrays (C; the mass matrix F, from its fancy
        # indexing): numba compiles each layout separately, and their kernels differ in the
        # last bits
        j_pos, j_ori = np.ascontiguousarray(jacp[:, index]), np.ascontiguousarray(jacr[:, index])
        j_full = np.vstack([j_pos, j_ori])
        mass = self._full_mass[index, :][:, index]
        origin_ori = data.site_xmat[self._centre].reshape([3, 3])

        desired_pos = data.site_xpos[self._centre] + np.dot(origin_ori, arm.goal_pos)
        ori_error = self._orientation_error(
            np.dot(origin_ori, arm.goal_ori), data.site_xmat[self._eef].reshape([3, 3])
        )
        vel_pos_error = -(np.dot(jacp, qvel) - np.dot(centre_jacp, qvel))
        vel_ori_error = -(np.dot(jacr, qvel) - np.dot(centre_jacr, qvel))
        kp, kd = arm.kp, arm.kd
        force = (desired_pos - data.site_xpos[self._eef]) * kp[0:3] + vel_pos_error * kd[0:3]
        torque = ori_error * kp[3:6] + vel_ori_error * kd[3:6]
        _, lambda_pos, lambda_ori, nullspace = self._opspace(mass, j_full, j_pos, j_ori)
        wrench = np.concatenate([np.dot(lambda_pos, force), np.dot(lambda_ori, torque)])
        torques = np.dot(j_full.T, wrench) + data.qfrc_bias[index]
        torques += self._nullspace(
            mass, nullspace, arm.initial_joint, data.qpos[self._qpos], qvel[index]
        )
        arm.torques = torques
        data.ctrl[self._actuators] = np.clip(torques, self._ctrl_low, self._ctrl_high)
