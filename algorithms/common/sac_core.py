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

Speed on CPU (one update is ~16 matmuls of 256×256×256; the rest is overhead worth cutting):
- both critics run as one batched matmul per layer (`QEnsemble`), and every ReLU is in place;
- the actor loss backpropagates through the critics with their `requires_grad` off, so autograd
  computes only the gradient with respect to the action, not the critics' weight gradients;
- the actor and α losses share one `backward` (their graphs are disjoint, so the gradients are
  the same as with two calls);
- Adam is the fused kernel (one pass per tensor instead of ~10 elementwise ops), Polyak averaging
  is one `torch._foreach_lerp_` over all target tensors;
- nothing calls `.item()` or otherwise syncs: diagnostics are returned as tensors, and only when
  asked for (the caller logs every N updates); acting draws the action without its log-density.
On Pendulum-v1 with 256-256 networks and one update per env step this trains about 1.3-1.4× as
many env steps per second as Stable-Baselines3's SAC on one CPU thread
(`benchmarks/bench_sac_throughput.py`): both spend most of their time in the same large matmuls
(16 per update here, 18 in SB3, which also computes the critics' weight gradients in the actor
loss) and in the per-op dispatch overhead of eager PyTorch (~250 ops per update here).
A hand-written forward and backward without autograd (the same 16 matmuls, ~60 ops) measured only
about 10% faster: the non-matmul half of an update is mostly memory traffic of the [2, 256, 256]
activations (ReLU masks, bias sums, copies) and the three Adam steps, not autograd. It was not
adopted, since it would mean writing every network's backward by hand.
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


def _adam(params: Sequence[torch.Tensor], lr: float, device: torch.device) -> torch.optim.Adam:
    """Adam, with the fused kernel where torch has one for the device (CPU and CUDA)."""
    if device.type in ("cpu", "cuda"):
        return torch.optim.Adam(params, lr=lr, fused=True)
    return torch.optim.Adam(params, lr=lr, foreach=True)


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
        """Build the networks on `device`. The initial weights come from torch's global RNG (seed it
        before, or build inside `torch.random.fork_rng`); the policy noise from `self.generator`,
        seeded with `seed`."""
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

        self.actor_optimizer = _adam(list(self.actor.parameters()), policy_lr, self.device)
        self.critic_optimizer = _adam(list(self.critic.parameters()), q_lr, self.device)
        self.alpha_optimizer = _adam([self.log_alpha], alpha_lr, self.device) if autotune else None

        self.generator = torch.Generator(self.device).manual_seed(seed)
        """The policy noise, in training steps and in updates (its state is in `state_dict`)."""
        self.num_updates = 0

        self._critic_params: list[torch.Tensor] = list(self.critic.parameters())
        self._target_params: list[torch.Tensor] = list(self.critic_target.parameters())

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
        next_action, next_log_prob = self.actor.sample(batch.next_obs, self.generator)
        next_q = self.critic_target(batch.next_obs, next_action).amin(0)
        soft_value = next_q - self.alpha * next_log_prob
        return batch.reward + self.gamma * (1.0 - batch.terminated) * soft_value

    def critic_loss(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """Σ over the critics of the mean squared TD error, and the critics' Q(s, a) `[2, B]`."""
        target = self.compute_target(batch)
        q = self.critic(batch.obs, batch.action)
        return (q - target).square().mean(1).sum(), q

    def actor_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean(α·log π(ã|s) − min Q(s, ã)) and log π(ã|s) (for the α loss and diagnostics).

        Call with the critics' `requires_grad` off (as `update` does) unless their weight gradients
        are wanted.
        """
        action, log_prob = self.actor.sample(obs, self.generator)
        q = self.critic(obs, action).amin(0)
        return (self.alpha * log_prob - q).mean(), log_prob

    def update(self, batch: Batch, diagnostics: bool = False) -> dict[str, torch.Tensor] | None:
        """One gradient step of critics, actor, α and the targets; with `diagnostics`, also the
        losses, α, the policy entropy estimate and the mean Q as (unsynced) 0-d tensors."""
        q_loss, q = self.critic_loss(batch)
        self.critic_optimizer.zero_grad(set_to_none=True)
        q_loss.backward()
        self.critic_optimizer.step()
        # The targets are not used again in this update, so averaging them now is the same as at
        # the end, and it reads the critics' weights while they are still in cache.
        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._critic_params, self.tau)

        # Actor step through frozen critics: autograd then skips the critics' weight gradients.
        for p in self._critic_params:
            p.requires_grad_(False)
        try:
            pi_loss, log_prob = self.actor_loss(batch.obs)
        finally:
            for p in self._critic_params:
                p.requires_grad_(True)
        loss = pi_loss
        if self.alpha_optimizer is not None:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            loss = loss + alpha_loss  # disjoint graphs: one backward gives both gradients
            self.alpha_optimizer.zero_grad(set_to_none=True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_optimizer.step()
        if self.alpha_optimizer is not None:
            self.alpha_optimizer.step()
            self.alpha = self.log_alpha.detach().exp()

        self.num_updates += 1

        if not diagnostics:
            return None
        with torch.no_grad():
            info = {
                "q_loss": q_loss.detach(),
                "actor_loss": pi_loss.detach(),
                "alpha": self.alpha,
                "entropy": -log_prob.detach().mean(),
                "q_mean": q.detach().mean(),
            }
            if self.alpha_optimizer is not None:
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
