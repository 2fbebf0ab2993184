"""The soft actor-critic update, reusable by every algorithm that learns with SAC.

`SACCore` holds a tanh-squashed Gaussian actor, twin critics (one `QEnsemble` of two members),
their Polyak-averaged target copies, the entropy coefficient α = exp(log α) with its optimiser,
and a `torch.Generator` for the policy noise. `update(batch)` is one gradient step of all of them:

1. critics: y = r + γ·(1 − terminated)·(min_e Q̄_e(s', a') − α·log π(a'|s')), a' ~ π(·|s'); loss
   Σ_e mean((Q_e(s, a) − y)²). Only `terminated` stops the bootstrap: a time-limit truncation is
   stored as not terminated, so the target bootstraps through it.
2. actor (with the critics just updated): mean(α·log π(ã|s) − min_e Q_e(s, ã)), ã ~ π(·|s).
3. α (if tuned): loss −mean(log α · (log π(ã|s) + target_entropy)), target entropy −dim(A) by
   default, with the log π(ã|s) of step 2 (as SB3; CleanRL draws a fresh ã). Steps 1 and 2 use
   α before this update (as CleanRL).
4. targets: Q̄ ← (1 − τ)·Q̄ + τ·Q (done right after step 1: step 2 does not read the targets).

The algorithm subclasses or wraps it: a different policy regulariser (e.g. SPiRL's KL to a skill
prior in place of the entropy) overrides `compute_target` and `actor_loss`.

The networks and optimisers run through `self.kernels` (`algorithms.common.sac_kernels`:
hand-written forward/backward kernels and the fused Adam step, the same numbers as the modules and
autograd, where their speed is explained). Besides: the actor and α losses share one `backward`
(their graphs are disjoint, so the gradients are the same as with two calls); the Polyak average
is one `torch._foreach_lerp_`; nothing calls `.item()` or otherwise syncs (diagnostics are
returned as tensors, only when asked for, and the critics' loss is computed only then); acting
draws the action without its log-density.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from algorithms.common.networks import QEnsemble, SquashedGaussianActor
from algorithms.common.replay import Batch
from algorithms.common.sac_kernels import SACKernels, frozen, make_adam

__all__ = ["SACCore", "make_adam"]


class SACCore:
    """Networks, optimisers and the update of SAC over a continuous (box) action space."""

    def __init__(
        self,
        obs_dim: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
        *,
        hidden_sizes: Sequence[int] = (256, 256),
        gamma: float = 0.99,
        tau: float = 0.005,
        policy_lr: float = 3e-4,
        q_lr: float = 3e-4,
        alpha_lr: float = 3e-4,
        alpha: float = 1.0,
        autotune: bool = True,
        target_entropy: float | None = None,
        log_std_bounds: tuple[float, float] = (-20.0, 2.0),
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        """Build the networks on `device`. The initial weights come from torch's global RNG (seed
        it before, or build inside `algorithms.common.seeding.seeded_init`); the policy noise from
        `self.generator`, seeded with `seed`."""
        self.device = torch.device(device)
        self.gamma, self.tau, self.autotune = gamma, tau, autotune
        action_dim = int(np.prod(np.shape(action_low)))
        self.target_entropy = float(-action_dim if target_entropy is None else target_entropy)

        self.actor = SquashedGaussianActor(
            obs_dim, action_low, action_high, hidden_sizes, log_std_bounds=log_std_bounds
        ).to(self.device)
        self.critic = QEnsemble(obs_dim, action_dim, hidden_sizes, n_members=2).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(alpha), device=self.device, requires_grad=autotune)
        self.alpha = self.log_alpha.detach().exp()
        """α as a detached tensor, refreshed after each α step (no sync to read it)."""

        self.actor_optimizer = make_adam(list(self.actor.parameters()), policy_lr, self.device)
        self.critic_optimizer = make_adam(list(self.critic.parameters()), q_lr, self.device)
        self.alpha_optimizer = (
            make_adam([self.log_alpha], alpha_lr, self.device) if autotune else None
        )

        self.generator = torch.Generator(self.device).manual_seed(seed)
        """The policy noise, in training steps and in updates (its state is in `state_dict`)."""
        self.num_updates = 0

        self._critic_params: list[torch.Tensor] = list(self.critic.parameters())
        self._target_params: list[torch.Tensor] = list(self.critic_target.parameters())
        self.kernels = SACKernels()
        """How the networks and optimisers run (`SACKernels(enabled=False)`: plain torch)."""

    # -- acting ------------------------------------------------------------------------------

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """The policy's action for one observation (a sample, or the squashed mean), as numpy."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        if deterministic:
            action = self.actor.deterministic(x)
        else:
            action = self.actor.sample_action(x, self.generator)
        return action[0].cpu().numpy()

    # -- the update --------------------------------------------------------------------------

    @torch.no_grad()
    def compute_target(self, batch: Batch) -> torch.Tensor:
        """The soft TD target y for each transition (bootstrapped unless `terminated`)."""
        next_action, next_log_prob = self.kernels.sample(self.actor, batch.next_obs, self.generator)
        next_q = self.kernels.q(self.critic_target, batch.next_obs, next_action).amin(0)
        soft_value = next_q - self.alpha * next_log_prob
        return batch.reward + self.gamma * (1.0 - batch.terminated) * soft_value

    def actor_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean(α·log π(ã|s) − min Q(s, ã)) and log π(ã|s) (for the α loss and diagnostics).

        Call with the critics `frozen` (as `update` does) unless their weight gradients are
        wanted. Backpropagate the loss before the next call (the kernels keep the activations for
        the backward in buffers that the next call overwrites); where they cover the actor, that
        backward overwrites the actor's `.grad` (it does not accumulate).
        """
        action, log_prob = self.kernels.sample(self.actor, obs, self.generator)
        q = self.kernels.q_of_action(self.critic, obs, action)
        return (self.alpha * log_prob - q.amin(0)).mean(), log_prob

    def update(self, batch: Batch, diagnostics: bool = False) -> dict[str, torch.Tensor] | None:
        """One gradient step of critics, actor, α and the targets; with `diagnostics`, also the
        losses, α, the policy entropy estimate and the mean Q as (unsynced) 0-d tensors."""
        kernels = self.kernels
        # Critics: Σ_e mean((Q_e(s, a) − y)²).
        target = self.compute_target(batch)
        kernels.zero_grad(self.critic_optimizer, self.critic)
        q = kernels.squared_error_backward(self.critic, batch.obs, batch.action, target)
        kernels.step(self.critic_optimizer)

        # Targets, now rather than at the end: the actor step does not read them, and the
        # critics' weights are still in cache.
        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._critic_params, self.tau)

        # Actor, through the critics just updated (frozen: they get no gradient from it).
        with frozen(self._critic_params):
            actor_loss, log_prob = self.actor_loss(batch.obs)
        loss = actor_loss
        # α, with the actor's log π; disjoint graphs, so one backward gives both gradients.
        alpha_loss = None
        if self.alpha_optimizer is not None:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            loss = loss + alpha_loss
            kernels.zero_grad(self.alpha_optimizer)
        kernels.zero_grad(self.actor_optimizer, self.actor)
        loss.backward()
        kernels.step(self.actor_optimizer)
        if self.alpha_optimizer is not None:
            kernels.step(self.alpha_optimizer)
            self.alpha = self.log_alpha.detach().exp()

        self.num_updates += 1

        if not diagnostics:
            return None
        return self._diagnostics(q, target, actor_loss, log_prob, alpha_loss)

    def _diagnostics(
        self,
        q: torch.Tensor,
        target: torch.Tensor,
        actor_loss: torch.Tensor,
        log_prob: torch.Tensor,
        alpha_loss: torch.Tensor | None,
    ) -> dict[str, torch.Tensor]:
        """The update's losses, α, the policy entropy estimate and the mean Q (0-d, unsynced)."""
        with torch.no_grad():
            info = {
                "q_loss": (q - target).square().mean(1).sum(),
                "actor_loss": actor_loss.detach(),
                "alpha": self.alpha,
                "entropy": -log_prob.detach().mean(),
                "q_mean": q.mean(),
            }
            if alpha_loss is not None:
                info["alpha_loss"] = alpha_loss.detach()
        return info

    # -- state -------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep-copied, so that further training does not change it) of everything
        the updates depend on."""
        state = {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "log_alpha": self.log_alpha.detach(),
            "alpha_optimizer": (
                None if self.alpha_optimizer is None else self.alpha_optimizer.state_dict()
            ),
            "generator": self.generator.get_state(),
            "num_updates": self.num_updates,
        }
        return copy.deepcopy(state)

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what `state_dict` returned."""
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha = self.log_alpha.detach().exp()
        if self.alpha_optimizer is not None:
            self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
        self.generator.set_state(state["generator"].cpu())
        self.num_updates = int(state["num_updates"])
