"""Soft actor-critic, the flat baseline (Haarnoja et al. 2018, with automatic entropy tuning).

Defaults follow CleanRL `cleanrl/sac_continuous_action.py` and Stable-Baselines3
`stable_baselines3/sac/sac.py` (each config field names its source); the update is
`algorithms.common.sac_core.SACCore`. The training loop follows the harness's checkpoint-at-reset
rule (see `algorithms.base`): everything that outlives an episode is in `state_dict()`, and the loop
keeps only the current observation in locals.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from algorithms.base import (
    Algorithm,
    AlgorithmConfig,
    FunctionPolicy,
    TrainContext,
)
from algorithms.common.replay import ReplayBuffer
from algorithms.common.sac_core import SACCore
from algorithms.common.seeding import seed_streams, seeded_init
from algorithms.configs import SACConfig


class SAC(Algorithm):
    """Soft actor-critic with twin critics and automatic entropy tuning (flat baseline)."""

    config_class = SACConfig
    config: SACConfig

    def __init__(
        self,
        config: AlgorithmConfig,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        seed: int,
        device: torch.device,
    ) -> None:
        super().__init__(config, observation_space, action_space, seed, device)
        assert isinstance(config, SACConfig)
        obs_dim = int(np.prod(observation_space.shape))
        self.action_low = np.asarray(action_space.low, dtype=np.float32)
        self.action_high = np.asarray(action_space.high, dtype=np.float32)

        # The seed's streams (`algorithms.common.seeding`): initial weights, policy noise, numpy
        # (random actions and minibatch indices).
        streams = seed_streams(seed)
        with seeded_init(streams.init):
            self.core = SACCore(
                obs_dim,
                self.action_low,
                self.action_high,
                hidden_sizes=config.hidden_sizes,
                gamma=config.gamma,
                tau=config.tau,
                policy_lr=config.policy_lr,
                q_lr=config.q_lr,
                alpha_lr=config.alpha_lr,
                alpha=config.alpha,
                autotune=config.autotune,
                target_entropy=config.target_entropy,
                log_std_bounds=config.log_std_bounds,
                device=device,
                seed=streams.noise,
            )
        self.rng = np.random.default_rng(streams.numpy)
        self.replay = ReplayBuffer(obs_dim, self.action_low.size, config.buffer_size, rng=self.rng)

    def train(self, ctx: TrainContext) -> None:
        cfg = self.config
        while not ctx.done:
            # Checkpoints happen here (see `algorithms.base`); only `obs` lives in the loop.
            obs, _ = ctx.env.reset()
            episode_over = False
            while not (episode_over or ctx.done):
                # Uniform random actions for the first `learning_starts` env steps; an update after
                # every later step (as SB3: the first after step learning_starts + 1).
                if ctx.steps < cfg.learning_starts:
                    action = self.rng.uniform(self.action_low, self.action_high).astype(np.float32)
                else:
                    action = self.core.act(obs)
                next_obs, reward, terminated, truncated, _ = ctx.env.step(action)
                # Only `terminated` is stored: the update bootstraps through truncations.
                self.replay.add(obs, action, float(reward), next_obs, bool(terminated))
                obs = next_obs
                episode_over = bool(terminated or truncated)

                if ctx.steps > cfg.learning_starts:
                    for _ in range(cfg.updates_per_step):
                        self._update(ctx)

    def _update(self, ctx: TrainContext) -> None:
        batch = self.replay.sample(self.config.batch_size, self.rng, self.core.device)
        log_now = (self.core.num_updates + 1) % self.config.log_interval == 0
        info = self.core.update(batch, diagnostics=log_now)
        if info is not None:
            ctx.log({key: value.item() for key, value in info.items()})

    def eval_policy(self) -> FunctionPolicy:
        """The squashed mean of a snapshot of the current actor (no RNG use, no gradients)."""
        actor = copy.deepcopy(self.core.actor).eval()
        device = self.core.device

        @torch.no_grad()
        def act(obs: np.ndarray) -> np.ndarray:
            x = torch.as_tensor(obs, dtype=torch.float32, device=device).unsqueeze(0)
            return actor.deterministic(x)[0].cpu().numpy()

        return FunctionPolicy(act)

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimisers, log α, replay, RNG states, update count (a snapshot)."""
        return {
            "core": self.core.state_dict(),
            "replay": self.replay.state_dict(),
            "numpy_rng": copy.deepcopy(self.rng.bit_generator.state),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.core.load_state_dict(state["core"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = copy.deepcopy(dict(state["numpy_rng"]))
