"""`SACCore.update` against a plain reference update written here (float32, autograd, two separate
critics, `torch.optim.Adam` with its default per-tensor loop), over a few updates from one seed.

The reference is the textbook math of `algorithms/common/sac_core.py`'s docstring, with none of the
core's speed-ups: twin critics as two independent MLPs, the target's min over them, the entropy
term, the actor loss through the just-updated critics, the α loss with the actor's log π, and the
Polyak average of the targets. It draws the policy noise from a copy of the core's generator in the
same order (a' for the target, then ã for the actor), so both see the same noise, and the test pins
the core's parameters, optimiser effect, targets, α and diagnostics to it within float32 tolerance.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import torch
from torch import nn

from algorithms.common.networks import EnsembleLinear
from algorithms.common.replay import Batch
from algorithms.common.sac_core import SACCore
from tests.helpers import assert_sac_close as _close
from tests.helpers import random_sac_batch as _batch

_LOG_2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _param(t: torch.Tensor) -> torch.Tensor:
    return t.detach().clone().requires_grad_(True)


class _ReferenceSAC:
    """SAC's update on plain tensors copied from a core: actor Linear layers as (W [out, in],
    b [out]), each critic member as its own list of (W [in, out], b [out])."""

    def __init__(self, core: SACCore, lrs: tuple[float, float, float]) -> None:
        actor = core.actor
        linears = [m for m in actor.trunk if isinstance(m, nn.Linear)] + [actor.head]
        self.actor = [(_param(m.weight), _param(m.bias)) for m in linears]
        self.n_members = core.critic.n_members
        layers = [layer for layer in core.critic.layers if isinstance(layer, EnsembleLinear)]
        self.critics = [
            [(_param(layer.weight[e]), _param(layer.bias[e, 0])) for layer in layers]
            for e in range(self.n_members)
        ]
        target_layers = list(core.critic_target.layers)
        self.targets = [
            [
                (layer.weight[e].detach().clone(), layer.bias[e, 0].detach().clone())
                for layer in target_layers
            ]
            for e in range(self.n_members)
        ]
        self.center, self.scale = actor.center.clone(), actor.scale.clone()
        self.log_std_min, self.log_std_max = actor.log_std_min, actor.log_std_max
        self.log_alpha = _param(core.log_alpha)
        self.autotune, self.gamma, self.tau = core.autotune, core.gamma, core.tau
        self.target_entropy = core.target_entropy
        self.generator = torch.Generator().manual_seed(0)
        self.generator.set_state(core.generator.get_state())
        policy_lr, q_lr, alpha_lr = lrs
        flat = lambda pairs: [t for pair in pairs for t in pair]  # noqa: E731
        self.actor_opt = torch.optim.Adam(flat(self.actor), lr=policy_lr, foreach=False)
        critic_params = [t for member in self.critics for t in flat(member)]
        self.critic_opt = torch.optim.Adam(critic_params, lr=q_lr, foreach=False)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=alpha_lr, foreach=False)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = obs
        for i, (w, b) in enumerate(self.actor):
            x = x @ w.T + b
            if i < len(self.actor) - 1:
                x = torch.relu(x)
        mean, log_std = x.chunk(2, dim=-1)
        log_std = log_std.clamp(self.log_std_min, self.log_std_max)
        noise = torch.randn(mean.shape, generator=self.generator)
        u = mean + log_std.exp() * noise
        # log N(u; mean, std) − Σ log(scale·(1 − tanh²u)), 1 − tanh²u = 4 / (e^u + e^−u)².
        log_normal = -0.5 * noise.square() - log_std - _HALF_LOG_2PI
        log_jacobian = self.scale.log() + 2.0 * _LOG_2 - 2.0 * torch.logaddexp(u, -u)
        log_prob = (log_normal - log_jacobian).sum(-1)
        return self.center + self.scale * torch.tanh(u), log_prob

    @staticmethod
    def q(
        member: list[tuple[torch.Tensor, torch.Tensor]], obs: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        x = torch.cat([obs, action], dim=-1)
        for i, (w, b) in enumerate(member):
            x = x @ w + b
            if i < len(member) - 1:
                x = torch.relu(x)
        return x.squeeze(-1)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_action, next_log_prob = self.sample(batch.next_obs)
            next_q = torch.stack([self.q(m, batch.next_obs, next_action) for m in self.targets])
            soft_value = next_q.min(0).values - alpha * next_log_prob
            y = batch.reward + self.gamma * (1.0 - batch.terminated) * soft_value
        qs = [self.q(m, batch.obs, batch.action) for m in self.critics]
        q_loss = sum(((q - y) ** 2).mean() for q in qs)
        assert isinstance(q_loss, torch.Tensor)
        self.critic_opt.zero_grad()
        q_loss.backward()
        self.critic_opt.step()
        with torch.no_grad():
            for member, target in zip(self.critics, self.targets, strict=True):
                for (w, b), (tw, tb) in zip(member, target, strict=True):
                    tw.mul_(1 - self.tau).add_(self.tau * w)
                    tb.mul_(1 - self.tau).add_(self.tau * b)

        action, log_prob = self.sample(batch.obs)
        # The critics just updated, detached: only the actor's parameters get this gradient.
        frozen = [[(w.detach(), b.detach()) for w, b in m] for m in self.critics]
        q_pi = torch.stack([self.q(m, batch.obs, action) for m in frozen]).min(0).values
        actor_loss = (alpha * log_prob - q_pi).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        info = {
            "q_loss": q_loss.detach(),
            "actor_loss": actor_loss.detach(),
            "entropy": -log_prob.detach().mean(),
            "q_mean": torch.stack([q.detach() for q in qs]).mean(),
        }
        if self.autotune:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad()
            alpha_loss.backward()
            self.alpha_opt.step()
            info["alpha_loss"] = alpha_loss.detach()
        info["alpha"] = self.log_alpha.detach().exp()
        return info


CASES = {
    # Pendulum's spaces and the benchmark's sizes.
    "pendulum": {"obs_dim": 3, "action_dim": 1, "hidden": (256, 256), "batch": 256},
    # Odd sizes (a transposed weight would not fit), three hidden layers, 2-d actions, fixed α.
    "odd": {"obs_dim": 5, "action_dim": 2, "hidden": (24, 40, 16), "batch": 36, "autotune": False},
}


@pytest.mark.parametrize("case", list(CASES))
def test_update_matches_the_plain_reference_update(case: str) -> None:
    spec: dict[str, Any] = CASES[case]
    obs_dim, action_dim = spec["obs_dim"], spec["action_dim"]
    lrs = (3e-4, 1e-3, 1e-3)
    torch.manual_seed(0)
    core = SACCore(
        obs_dim,
        -2.0 * np.ones(action_dim, np.float32),
        2.0 * np.ones(action_dim, np.float32),
        hidden_sizes=spec["hidden"],
        policy_lr=lrs[0],
        q_lr=lrs[1],
        alpha_lr=lrs[2],
        alpha=0.5,
        autotune=spec.get("autotune", True),
        seed=3,
    )
    reference = _ReferenceSAC(core, lrs)
    gen = torch.Generator().manual_seed(1)
    for step in range(5):
        batch = _batch(gen, spec["batch"], obs_dim, action_dim)
        info = core.update(batch, diagnostics=True)
        expected = reference.update(batch)
        assert info is not None and set(info) == set(expected), step
        for key, value in expected.items():
            _close(info[key], value, f"update {step}: {key}")
    actor = core.actor
    linears = [m for m in actor.trunk if isinstance(m, nn.Linear)] + [actor.head]
    for i, (m, (w, b)) in enumerate(zip(linears, reference.actor, strict=True)):
        _close(m.weight, w.detach(), f"actor layer {i} weight")
        _close(m.bias, b.detach(), f"actor layer {i} bias")
    for name, net, members in (
        ("critic", core.critic, reference.critics),
        ("target", core.critic_target, reference.targets),
    ):
        for e, member in enumerate(members):
            for k, (layer, (w, b)) in enumerate(zip(net.layers, member, strict=True)):
                _close(layer.weight[e], w.detach(), f"{name} {e} layer {k} weight")
                _close(layer.bias[e, 0], b.detach(), f"{name} {e} layer {k} bias")
    _close(core.log_alpha, reference.log_alpha.detach(), "log alpha")
    _close(core.alpha, reference.log_alpha.detach().exp(), "alpha")
    assert core.num_updates == 5
    # The same noise was drawn, in the same amounts.
    assert torch.equal(core.generator.get_state(), reference.generator.get_state())
    # The critics take gradients again after the actor step.
    assert all(p.requires_grad for p in core.critic.parameters())


def test_update_without_diagnostics_takes_the_same_step() -> None:
    """Skipping the diagnostics (all updates but one every log interval) changes nothing else."""
    cores = []
    for _ in range(2):
        torch.manual_seed(0)
        cores.append(SACCore(3, np.array([-2.0]), np.array([2.0]), hidden_sizes=(32, 32), seed=1))
    gen = torch.Generator().manual_seed(2)
    for step in range(3):
        batch = _batch(gen, 64, 3, 1)
        assert cores[0].update(batch, diagnostics=step == 1) is not None or step != 1
        assert cores[1].update(batch) is None
    for a, b in zip(
        cores[0].state_dict()["critic"].values(),
        cores[1].state_dict()["critic"].values(),
        strict=True,
    ):
        assert torch.equal(a, b)
    for a, b in zip(cores[0].actor.parameters(), cores[1].actor.parameters(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(cores[0].log_alpha, cores[1].log_alpha)
