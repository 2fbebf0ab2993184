"""The on-policy pieces shared by ReSkill and DSR: a Gaussian policy, a value function, GAE with a
per-transition discount, and the PPO-clip and value updates.

The policy and update follow OpenAI Spinning Up's PPO, which ReSkill's agents are built on
(krishanrana/reskill `reskill/rl/agents/ppo.py`, `ppo_core.py`; see `docs/fidelity.md`): an MLP mean
with a state-independent log-std parameter whose std is clipped, full-batch gradient steps on the
clipped surrogate with early stopping once the approximate KL passes 1.5 × target_kl, then a fixed
number of full-batch value steps on the rewards-to-go. No code is taken from either project.

GAE takes a discount per transition, so one function serves every case: per env step (ReSkill's
residual), per skill step with a constant γ (ReSkill's high level), and the TA-MDP's γ^h for a skill
of h env steps (DSR).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from algorithms.common.networks import mlp

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class GaussianPolicy(nn.Module):
    """π(a|x) = N(μ(x), σ) with an MLP mean and a state-independent σ = clip(exp(log_std)).

    ReSkill (Spinning Up's `MLPGaussianActor`, as ReSkill changed it): tanh MLP, log_std initialised
    to −0.5, std clipped to [0.2, 1]. The action is not squashed."""

    def __init__(
        self,
        in_dim: int,
        act_dim: int,
        hidden_sizes: Sequence[int],
        init_log_std: float,
        std_bounds: tuple[float, float],
    ) -> None:
        super().__init__()
        self.mean_net = mlp(in_dim, hidden_sizes, act_dim, activation=nn.Tanh)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        self.std_min, self.std_max = std_bounds

    def distribution(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, std) for inputs x (..., in_dim); std broadcasts over the rows."""
        # clamp passes no gradient outside the bounds, as ReSkill's torch.clip does.
        return self.mean_net(x), self.log_std.exp().clamp(self.std_min, self.std_max)

    def log_prob(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """log π(action | x) per row."""
        mean, std = self.distribution(x)
        # The Gaussian density written out: torch.distributions adds checks and several ops per
        # call, which matters over 180 full-batch iterations.
        log_std = std.log()
        return (-0.5 * ((action - mean) / std).square() - log_std).sum(-1) - (
            _HALF_LOG_2PI * action.shape[-1]
        )

    def entropy(self) -> torch.Tensor:
        """The entropy (state-independent: σ does not depend on x)."""
        std = self.log_std.exp().clamp(self.std_min, self.std_max)
        return torch.distributions.Normal(torch.zeros_like(std), std).entropy().sum()

    @torch.no_grad()
    def sample(
        self, x: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """An action per row of x and its log-probability."""
        mean, std = self.distribution(x)
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        action = mean + std * noise
        log_prob = (-0.5 * noise.square() - std.log()).sum(-1) - _HALF_LOG_2PI * mean.shape[-1]
        return action, log_prob

    @torch.no_grad()
    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        """The mean action (evaluation)."""
        return self.mean_net(x)


class ValueFunction(nn.Module):
    """V(x): a tanh MLP with one output (Spinning Up's `MLPCritic`, as ReSkill uses it)."""

    def __init__(self, in_dim: int, hidden_sizes: Sequence[int]) -> None:
        super().__init__()
        self.net = mlp(in_dim, hidden_sizes, 1, activation=nn.Tanh)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    discounts: np.ndarray,
    last_value: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """GAE(λ) advantages and discounted rewards-to-go of one trajectory.

    `rewards[i]`, `values[i]` = V(x_i) and `discounts[i]`, the discount from transition i to i+1
    (γ per env step, or γ^h for a skill of h steps); `last_value` is V of the state after the last
    transition (0 if the episode terminated there, V(s_T) if a time limit cut it):

        δ_i = r_i + d_i·V_{i+1} − V_i,   A_i = δ_i + d_i·λ·A_{i+1},   G_i = r_i + d_i·G_{i+1},

    with V_T = G_T = last_value. The rewards-to-go G are the value targets (as in Spinning Up)."""
    n = len(rewards)
    advantages = np.zeros(n, dtype=np.float64)
    returns = np.zeros(n, dtype=np.float64)
    next_value, next_advantage, next_return = float(last_value), 0.0, float(last_value)
    for i in range(n - 1, -1, -1):
        delta = rewards[i] + discounts[i] * next_value - values[i]
        next_advantage = delta + discounts[i] * lam * next_advantage
        next_return = rewards[i] + discounts[i] * next_return
        advantages[i], returns[i] = next_advantage, next_return
        next_value = values[i]
    return advantages, returns


def normalize(advantages: torch.Tensor) -> torch.Tensor:
    """Shift to mean 0 and scale to std 1 (Spinning Up's advantage normalisation)."""
    return (advantages - advantages.mean()) / (advantages.std(unbiased=False) + 1e-8)


def ppo_policy_update(
    policy: GaussianPolicy,
    optimizer: torch.optim.Optimizer,
    x: torch.Tensor,
    actions: torch.Tensor,
    advantages: torch.Tensor,
    log_prob_old: torch.Tensor,
    clip_ratio: float,
    iterations: int,
    target_kl: float,
) -> dict[str, float]:
    """Up to `iterations` full-batch steps on the PPO-clip loss
    −mean(min(ρ·A, clip(ρ, 1 ± ε)·A)), ρ = π(a|x) / π_old(a|x); stops early (before the step) once
    the approximate KL mean(log π_old − log π) exceeds 1.5·target_kl (Spinning Up's rule)."""
    steps, loss_before, kl, clip_fraction = 0, float("nan"), 0.0, 0.0
    for _ in range(iterations):
        log_prob = policy.log_prob(x, actions)
        ratio = torch.exp(log_prob - log_prob_old)
        clipped = torch.clamp(ratio, 1.0 - clip_ratio, 1.0 + clip_ratio) * advantages
        loss = -torch.min(ratio * advantages, clipped).mean()
        with torch.no_grad():
            kl = float((log_prob_old - log_prob).mean())
            clip_fraction = float(((ratio - 1.0).abs() > clip_ratio).float().mean())
        if steps == 0:
            loss_before = float(loss.detach())
        if kl > 1.5 * target_kl:
            break
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        steps += 1
    return {
        "loss": loss_before,
        "approx_kl": kl,
        "clip_fraction": clip_fraction,
        "iterations": float(steps),
        "entropy": float(policy.entropy().detach()),
    }


def value_update(
    value_fn: ValueFunction,
    optimizer: torch.optim.Optimizer,
    x: torch.Tensor,
    returns: torch.Tensor,
    iterations: int,
) -> dict[str, float]:
    """`iterations` full-batch steps on the squared error mean((V(x) − G)²)."""
    loss_before = float("nan")
    for i in range(iterations):
        loss = (value_fn(x) - returns).square().mean()
        if i == 0:
            loss_before = float(loss.detach())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return {"loss": loss_before}


def gae_over_episodes(
    rewards: np.ndarray,
    values: np.ndarray,
    discounts: np.ndarray,
    ends: np.ndarray,
    bootstrap: np.ndarray,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """`gae` over consecutive whole episodes of transitions, split where `ends[i]` is not 0:
    1 = terminated after transition i (last value 0), 2 = truncated by a time limit (last value
    `bootstrap[i]`, V of the state it stopped in). The final transition must end an episode."""
    if len(ends) and ends[-1] == 0:
        raise ValueError("the last transition must end an episode (ends[-1] is 0)")
    advantages = np.zeros(len(rewards), dtype=np.float64)
    returns = np.zeros(len(rewards), dtype=np.float64)
    start = 0
    for stop in np.flatnonzero(ends) + 1:
        last = bootstrap[stop - 1] if ends[stop - 1] == 2 else 0.0
        part = slice(start, stop)
        advantages[part], returns[part] = gae(
            rewards[part], values[part], discounts[part], float(last), lam
        )
        start = int(stop)
    return advantages, returns
