"""Hill climbing over linear policies: the smallest useful algorithm, as a worked example.

Each episode plays the current best weights plus Gaussian noise; if the episode's return beats the
best so far, the perturbed weights become the best. Everything that outlives an episode is in
`state_dict()`, so the harness can checkpoint at any reset and resume identically.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from algorithms.base import Algorithm, AlgorithmConfig, FunctionPolicy, Policy, TrainContext
from algorithms.registry import register_algorithm


class HillClimbConfig(AlgorithmConfig):
    noise_std: float = 0.5
    """Standard deviation of the weight perturbation tried each episode."""
    decay: float = 0.99
    """The noise shrinks by this factor after each improvement."""


@register_algorithm("hillclimb")
class HillClimb(Algorithm):
    """Hill climbing over linear policies (example of an external algorithm)."""

    config_class = HillClimbConfig

    def __init__(self, config: HillClimbConfig, observation_space, action_space, seed, device):
        super().__init__(config, observation_space, action_space, seed, device)
        self.config: HillClimbConfig = config
        self.rng = np.random.default_rng(seed)
        obs_dim, act_dim = observation_space.shape[0], action_space.shape[0]
        self.best = np.zeros((act_dim, obs_dim + 1))
        self.best_return = -np.inf
        self.noise_std = config.noise_std

    def _act(self, weights: np.ndarray, obs: np.ndarray) -> np.ndarray:
        raw = np.tanh(weights @ np.append(obs, 1.0))  # in [-1, 1], rescaled to the action box
        low, high = self.action_space.low, self.action_space.high
        return (low + (raw + 1.0) * 0.5 * (high - low)).astype(self.action_space.dtype)

    def train(self, ctx: TrainContext) -> None:
        while not ctx.done:
            obs, _ = ctx.env.reset()  # the harness may checkpoint here: draw after it
            candidate = self.best + self.noise_std * self.rng.standard_normal(self.best.shape)
            episode_return, done = 0.0, False
            while not done and not ctx.done:
                obs, reward, terminated, truncated, _ = ctx.env.step(self._act(candidate, obs))
                episode_return += float(reward)
                done = terminated or truncated
            if done and episode_return > self.best_return:
                self.best, self.best_return = candidate, episode_return
                self.noise_std *= self.config.decay
            ctx.log({"episode_return": episode_return, "noise_std": self.noise_std})

    def eval_policy(self) -> Policy:
        weights = self.best.copy()
        return FunctionPolicy(lambda obs: self._act(weights, obs))

    def state_dict(self) -> dict[str, Any]:
        return {
            "best": self.best,
            "best_return": self.best_return,
            "noise_std": self.noise_std,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.best = np.array(state["best"])
        self.best_return = float(state["best_return"])
        self.noise_std = float(state["noise_std"])
        self.rng.bit_generator.state = state["rng"]
