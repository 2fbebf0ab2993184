"""The evaluation protocol, the same for every algorithm.

At each evaluation the harness runs `episodes` episodes of the algorithm's deterministic policy on
an eval env of its own. Episode i of every evaluation of a run starts from the seed
`derive_seed(run_seed, EVAL_RESET_STREAM, i)`: every evaluation of a run sees the same start states
(less noise between evaluation points), and no evaluation touches the training env or any RNG
the training uses. An episode counts as a success if `info["success"]` was true at any step
(MetaWorld's convention); tasks without success report 0.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from algorithms.base import Policy
from benchmark.seeding import EVAL_RESET_STREAM, derive_seed, preserved_rng


def evaluate(policy: Policy, env: gym.Env, episodes: int, run_seed: int) -> dict[str, float]:
    """Mean return, its standard deviation, success rate and mean episode length."""
    returns, successes, lengths = [], [], []
    with preserved_rng(), torch.no_grad():
        for i in range(episodes):
            obs, _ = env.reset(seed=derive_seed(run_seed, EVAL_RESET_STREAM, i))
            policy.reset()
            episode_return, success, length = 0.0, False, 0
            done = False
            while not done:
                obs, reward, terminated, truncated, info = env.step(policy.act(obs))
                episode_return += float(reward)
                success = success or _succeeded(info)
                length += 1
                done = terminated or truncated
            returns.append(episode_return)
            successes.append(float(success))
            lengths.append(length)
    return {
        "return": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success": float(np.mean(successes)),
        "episode_length": float(np.mean(lengths)),
    }


def _succeeded(info: dict[str, Any]) -> bool:
    value = info.get("success", info.get("is_success", False))
    return bool(value)
