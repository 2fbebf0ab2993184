"""ReSkill: residual skill refinement (Rana et al., CoRL 2022), on the shared on-policy core.

Facts from krishanrana/reskill (`reskill/train_reskill_agent.py`, `rl/agents/ppo*.py`,
`configs/rl/*`; `docs/fidelity.md` lists each setting against them); no code is taken from it.

- High level: PPO whose Gaussian action n lives in the flow prior's base space, z =
  prior.inverse(n, s), acting every H env steps. Its reward is the undiscounted sum of the H env
  rewards, discounted by γ per skill step (not γ^H), with its own value function V^h(s).
- Residual: a second PPO on x = (s, z, a_dec) with its own value function V^r(x) and the per-step
  env rewards (γ per env step), so the two levels optimise different returns.
- The executed action is a_dec + w·a_res with the gate w = 1 / (1 + exp(−k·(step − C))) on the
  env-step count, held for a skill (ReSkill recomputes it after each skill for the next one,
  starting at 0; we take the count at the skill's start, which is the same value except for the
  run's first skill: σ(−kC) ≈ 1.5e-8 rather than 0). At test time the weight is 1.
- Both levels are updated at each epoch's end, the high level first, from the same rollout.
- C and k are per task, on the env steps of one of ReSkill's 15 MPI workers: each worker
  gates on its own count, while its epoch (3000 high-level steps) is the sum over all 15. Our
  single process sees every env step, so the gate reads step / `gate_workers` (15): the gate then
  opens after the same number of epochs and the same experience as in ReSkill's runs (C = 18000
  per worker is 270,000 env steps in all, 9 epochs of 30,000). With `gate_workers: 1` the gate
  would open after 18,000 env steps, before the first epoch ends.

The core (`algorithms.hierarchical`) does the acting and the rollout; GAE and the PPO
updates are `algorithms.common.ppo`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from algorithms.base import TrainContext
from algorithms.common.ppo import ValueFunction, gae_over_episodes, normalize, value_update
from algorithms.configs import ReSkillConfig
from algorithms.hierarchical import HierarchicalPPO, WeightFn


def residual_gate(step: float, c: float, k: float) -> float:
    """ReSkill's logistic gate 1 / (1 + exp(−k·(step − C))), computed without overflow."""
    x = -k * (step - c)
    if x >= 0:
        return math.exp(-x) / (1.0 + math.exp(-x))
    return 1.0 / (1.0 + math.exp(x))


class ReSkill(HierarchicalPPO):
    """ReSkill: PPO over a flow prior's base space + a gated residual PPO on the decoded actions."""

    config_class = ReSkillConfig
    config: ReSkillConfig

    def build_networks(self) -> None:
        super().build_networks()
        self.modules["residual_value"] = ValueFunction(
            self.residual_in_dim, self.config.hidden_sizes
        )

    def residual_weight(self, s: np.ndarray, z: np.ndarray, skill_start: int) -> float:
        cfg = self.config
        return residual_gate(skill_start / cfg.gate_workers, cfg.gate_c, cfg.gate_k)

    def eval_weight(self) -> WeightFn:
        weight = self.config.test_weight
        return lambda s, z: weight

    @torch.no_grad()
    def residual_mean_rms(self, inputs: np.ndarray) -> float:
        """The size of what the residual adds before its gate: the RMS over `inputs` of its mean
        action, per action dimension, averaged over the dimensions (a bias the gate then lets
        through; measured before the epoch's update, i.e. of the residual that acted)."""
        assert self.residual is not None
        mean, _ = self.residual.distribution(self.tensor(inputs))
        return float(mean.square().mean(0).sqrt().mean())

    def update(self, ctx: TrainContext) -> None:
        cfg, data = self.config, self.rollout.arrays()
        # High level: the undiscounted H-step reward sum, γ per skill step.
        skill_rewards = np.add.reduceat(data["reward"].astype(np.float64), data["start"])
        hl_adv, hl_ret = self.high_level_advantages(
            data, skill_rewards, np.full(len(skill_rewards), cfg.gamma)
        )
        info: dict[str, float] = {"epoch": self.epochs_done + 1}
        info.update(self.update_high_level(data, normalize(self.tensor(hl_adv)), hl_ret))

        # Residual: per-step rewards, γ per env step, its own value function. A step ends the
        # episode where its skill did and is the skill's last step; a truncated episode
        # bootstraps from V^r(s_T, z, decoder(s_T, z)) with the last skill's z.
        value_fn = self.modules["residual_value"]
        assert isinstance(value_fn, ValueFunction)
        step_ends = np.zeros(len(data["reward"]), dtype=np.int64)
        last_steps = data["start"] + data["length"] - 1
        step_ends[last_steps] = data["end"]
        with torch.no_grad():
            s_last, z_last = self.tensor(data["next_obs"]), self.tensor(data["z"])
            x_last = torch.cat([s_last, z_last, self.skill_model.decode(s_last, z_last)], -1)
            bootstrap = np.zeros(len(step_ends))
            bootstrap[last_steps] = value_fn(x_last).double().cpu().numpy()
        res_adv, res_ret = gae_over_episodes(
            data["reward"].astype(np.float64),
            self.values(value_fn, data["residual_input"]),
            np.full(len(step_ends), cfg.gamma),
            step_ends,
            bootstrap,
            cfg.lam,
        )
        info["residual_mean_rms"] = self.residual_mean_rms(data["residual_input"])
        info.update(self.update_residual(data, normalize(self.tensor(res_adv))))
        info["residual_value_loss"] = value_update(
            value_fn,
            self.optimizers["residual_value"],
            self.tensor(data["residual_input"]),
            self.tensor(res_ret),
            cfg.train_v_iters,
        )["loss"]
        info["skill_return_mean"] = float(skill_rewards.mean())
        ctx.log(info)
