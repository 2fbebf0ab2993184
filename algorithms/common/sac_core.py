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

Speed on CPU (one update is 16 matmuls of 256×256×256; the target is at most 2× their time,
measured in one process by `benchmarks/bench_sac_throughput.py`):
- the critics (a `QEnsemble`, both members in one batched matmul per layer) run through
  `_EnsembleKernels` and the actor's trunk and head through `_ActorKernels`: their forward and
  backward written out with the same ops that autograd runs (`baddbmm`/`addmm`, the activation
  in place, `bmm`/`mm` with a transposed operand per gradient; the update's results are bit for
  bit those of the autograd version), into buffers kept from one update to the next; only the
  small `[B, A]` squash and log-density stay in autograd. The gain is mostly not autograd's but
  the allocator's: each fresh `[2, 256, 256]` tensor came from memory returned to the system, so
  the op that first wrote it paid its page faults (~170 per update before, none now); measured
  side by side on a busy machine, update / floor went from ~2.3 to ~1.95-2.05 (the actor
  kernels ~0.05 of it). Where a network is not one these cover (SPiRL's actor, a custom critic),
  or the critics' weight gradients are wanted, it runs through its module and autograd;
- the actor loss backpropagates through the critics without their weight gradients;
- the actor and α losses share one `backward` (their graphs are disjoint, so the gradients are
  the same as with two calls);
- Adam is the fused kernel (one pass per tensor), called directly (`_AdamStep`: torch.optim's
  per-step bookkeeping cost about as much as the kernel), Polyak averaging is one
  `torch._foreach_lerp_`;
- nothing calls `.item()` or otherwise syncs: diagnostics are returned as tensors, and only when
  asked for (the caller logs every N updates), and the critics' loss is computed only then;
  acting draws the action without its log-density.
What is left beyond the matmuls (torch profiler, `scripts/sac_update_floor.py --profile`): the
bias broadcasts of `baddbmm`/`addmm` and the in-place activations and their backward over the
`[2, 256, 256]` activations (~10% of the floor), the three fused Adam steps and the Polyak average
(~5%), and ~150 small ops of a few µs each (the squash, the losses, α, Adam's step counters).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from algorithms.common.networks import (
    EnsembleLinear,
    QEnsemble,
    SquashedGaussianActor,
    squash_gaussian,
)
from algorithms.common.replay import Batch


def make_adam(params: Sequence[torch.Tensor], lr: float, device: torch.device) -> torch.optim.Adam:
    """Adam, with the fused kernel where torch has one for the device (CPU and CUDA)."""
    if device.type in ("cpu", "cuda"):
        return torch.optim.Adam(params, lr=lr, fused=True)
    return torch.optim.Adam(params, lr=lr, foreach=True)


class _AdamStep:
    """`optimizer.step()` and `zero_grad(set_to_none=True)` of one of `make_adam`'s fused Adams,
    without torch.optim's per-step bookkeeping (~0.1 ms a step on CPU, as much as the kernel).

    The step is what `torch.optim.Adam(fused=True).step()` runs: `step += 1` on the state's step
    tensors, then `torch._fused_adam_` with the group's hyper-parameters, read at each step (so a
    changed learning rate applies), on the optimiser's own state tensors (so `state_dict` and
    `load_state_dict` see the same state). Anything else (several groups, amsgrad, a tensor lr,
    state not yet created, a parameter without gradient) goes through `optimizer.step()`, which also
    creates the state on the first step. Optimiser step hooks are not run on the fast path.
    """

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        self.optimizer = optimizer
        self._params: list[torch.Tensor] = []
        self._exp_avgs: list[torch.Tensor] = []
        self._exp_avg_sqs: list[torch.Tensor] = []
        self._steps: list[torch.Tensor] = []

    def zero_grad(self) -> None:
        for group in self.optimizer.param_groups:
            for p in group["params"]:
                p.grad = None

    def _state_is_cached(self) -> bool:
        state = self.optimizer.state
        try:
            return all(
                state[p]["exp_avg"] is m and state[p]["exp_avg_sq"] is v and state[p]["step"] is t
                for p, m, v, t in zip(
                    self._params, self._exp_avgs, self._exp_avg_sqs, self._steps, strict=True
                )
            )
        except KeyError:
            return False

    def _cache_state(self) -> bool:
        groups = self.optimizer.param_groups
        if len(groups) != 1:
            return False
        group = groups[0]
        plain = not (
            group.get("amsgrad")
            or group.get("maximize")
            or group.get("capturable")
            or group.get("differentiable")
            or group.get("decoupled_weight_decay")
        )
        if not (group.get("fused") and plain and isinstance(group["lr"], float)):
            return False
        params = list(group["params"])
        states = [self.optimizer.state.get(p) for p in params]
        if not all(s and {"exp_avg", "exp_avg_sq", "step"} <= s.keys() for s in states):
            return False
        self._params = params
        self._exp_avgs = [s["exp_avg"] for s in states if s]
        self._exp_avg_sqs = [s["exp_avg_sq"] for s in states if s]
        self._steps = [s["step"] for s in states if s]
        return True

    def step(self) -> None:
        if not (self._params and self._state_is_cached()) and not self._cache_state():
            self.optimizer.step()
            return
        grads = [p.grad for p in self._params]
        if any(g is None for g in grads):
            self.optimizer.step()
            return
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        torch._foreach_add_(self._steps, 1)
        torch._fused_adam_(
            self._params,
            grads,  # type: ignore[arg-type]
            self._exp_avgs,
            self._exp_avg_sqs,
            [],
            self._steps,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            amsgrad=False,
            maximize=False,
        )


def _activation_slope(module: torch.nn.Module) -> float | None:
    """0 for ReLU, the slope for LeakyReLU(slope >= 0), else None."""
    if type(module) is torch.nn.ReLU:
        return 0.0
    if type(module) is torch.nn.LeakyReLU and module.negative_slope >= 0:
        return float(module.negative_slope)
    return None


def _activate(h: torch.Tensor, slope: float) -> None:
    if slope == 0.0:
        torch.relu_(h)
    else:
        torch.nn.functional.leaky_relu_(h, slope)


def _activation_backward(grad: torch.Tensor, result: torch.Tensor, slope: float) -> None:
    """grad ← grad · activation'(pre-activation), from the activation's output (in place)."""
    if slope == 0.0:
        torch.ops.aten.threshold_backward.grad_input(grad, result, 0.0, grad_input=grad)
    else:
        torch.ops.aten.leaky_relu_backward.grad_input(grad, result, slope, True, grad_input=grad)


def _grad_buffers(weight: torch.Tensor, bias: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A layer's weight and bias `.grad` tensors, allocated once and then written in place."""
    for p in (weight, bias):
        if p.grad is None or p.grad.shape != p.shape:
            p.grad = torch.empty_like(p)
    assert weight.grad is not None and bias.grad is not None
    return weight.grad, bias.grad


def _ensemble_slope(critic: torch.nn.Module) -> float | None:
    """The negative slope of the critic's activation (0 for ReLU) where `_EnsembleKernels` covers
    the critic (a plain `QEnsemble` of `EnsembleLinear` layers with ReLU or LeakyReLU(slope >= 0)),
    else None."""
    if type(critic) is not QEnsemble:
        return None
    if not all(type(layer) is EnsembleLinear for layer in critic.layers):
        return None
    return _activation_slope(critic.activation)


class _EnsembleKernels:
    """A `QEnsemble`'s forward and backward written out, into buffers kept from one update to the
    next: the same ops as autograd runs (`baddbmm` per layer, the activation in place, `bmm` with
    the transposed operand for each gradient), with no allocation of the `[E, B, width]`
    activations and gradients (each fresh allocation of that size costs page faults on CPU, more
    than the op that fills it) and no graph.

    `forward(obs, action, tag)` computes Q `[E, B]` and keeps the layer inputs in the buffers of
    `tag` (one set per tag and batch size). Then `backward_params(tag, dq)` writes the gradients of
    Σ dq·Q with respect to the weights and biases into their `.grad` (overwriting them), and
    `backward_action(tag, dq, n_obs)` returns the gradient with respect to the action `[B, A]`
    (the input columns after the first `n_obs`). Either uses the buffers of the last forward of
    that tag.
    """

    def __init__(self, critic: QEnsemble, slope: float) -> None:
        self.critic = critic
        self.layers: list[EnsembleLinear] = [
            layer for layer in critic.layers if isinstance(layer, EnsembleLinear)
        ]
        self.slope = slope
        self.n_members = critic.n_members
        self._saved: dict[tuple[str, int], list[torch.Tensor]] = {}
        self._grads: dict[int, list[torch.Tensor]] = {}
        self.generation: dict[str, int] = {}
        """Forwards run per tag (for `_CriticOfAction` to check that its buffers are its own)."""

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tag: str) -> torch.Tensor:
        batch, width = obs.shape[0], obs.shape[1] + action.shape[1]
        saved = self._saved.get((tag, batch))
        if saved is None or saved[0].shape[1] != width:
            w = self.layers[0].weight
            saved = [w.new_empty(batch, width)]
            saved += [w.new_empty(self.n_members, batch, la.out_dim) for la in self.layers[:-1]]
            self._saved[(tag, batch)] = saved
        x = torch.cat((obs, action), dim=-1, out=saved[0])
        h = x.expand(self.n_members, batch, width)
        for layer, out in zip(self.layers[:-1], saved[1:], strict=True):
            h = torch.baddbmm(layer.bias, h, layer.weight, out=out)
            _activate(h, self.slope)
        self.generation[tag] = self.generation.get(tag, 0) + 1
        last = self.layers[-1]
        return torch.baddbmm(last.bias, h, last.weight).squeeze(-1)

    def _layer_inputs(self, tag: str, batch: int) -> list[torch.Tensor]:
        saved = self._saved[(tag, batch)]
        x = saved[0]
        return [x.expand(self.n_members, *x.shape), *saved[1:]]

    def _grad_buffers(self, batch: int) -> list[torch.Tensor]:
        """One `[E, B, width]` buffer per hidden layer, shared by every tag."""
        buffers = self._grads.get(batch)
        if buffers is None:
            w = self.layers[0].weight
            buffers = [w.new_empty(self.n_members, batch, la.out_dim) for la in self.layers[:-1]]
            self._grads[batch] = buffers
        return buffers

    def _backprop_hidden(
        self, inputs: list[torch.Tensor], grad: torch.Tensor, k: int, buffers: list[torch.Tensor]
    ) -> torch.Tensor:
        """From the gradient of layer k's output to that of layer k − 1's pre-activation."""
        out = torch.bmm(grad, self.layers[k].weight.transpose(1, 2), out=buffers[k - 1])
        _activation_backward(out, inputs[k], self.slope)
        return out

    def backward_params(self, tag: str, dq: torch.Tensor) -> None:
        batch = dq.shape[1]
        inputs = self._layer_inputs(tag, batch)
        buffers = self._grad_buffers(batch)
        grad = dq.unsqueeze(-1)
        for k in range(len(self.layers) - 1, -1, -1):
            layer = self.layers[k]
            weight_grad, bias_grad = _grad_buffers(layer.weight, layer.bias)
            torch.bmm(inputs[k].transpose(1, 2), grad, out=weight_grad)
            torch.sum(grad, 1, keepdim=True, out=bias_grad)
            if k > 0:
                grad = self._backprop_hidden(inputs, grad, k, buffers)

    def backward_action(self, tag: str, dq: torch.Tensor, n_obs: int) -> torch.Tensor:
        batch = dq.shape[1]
        inputs = self._layer_inputs(tag, batch)
        buffers = self._grad_buffers(batch)
        grad = dq.unsqueeze(-1)
        for k in range(len(self.layers) - 1, 0, -1):
            grad = self._backprop_hidden(inputs, grad, k, buffers)
        w_action = self.layers[0].weight[:, n_obs:, :]
        return torch.bmm(grad, w_action.transpose(1, 2)).sum(0)


def _actor_slope(actor: torch.nn.Module) -> float | None:
    """The activation slope where `_ActorKernels` covers the actor (a `SquashedGaussianActor` whose
    trunk alternates `nn.Linear` and one kind of ReLU/LeakyReLU), else None."""
    if type(actor) is not SquashedGaussianActor or type(actor.head) is not torch.nn.Linear:
        return None
    trunk = list(actor.trunk)
    if len(trunk) % 2 or not all(type(m) is torch.nn.Linear for m in trunk[::2]):
        return None
    slopes = {_activation_slope(m) for m in trunk[1::2]}
    if len(slopes) != 1 or None in slopes:
        return None
    return slopes.pop()


class _ActorKernels:
    """The forward and backward of a `SquashedGaussianActor`'s trunk and head (its Linear layers,
    the activation in place) written out into reused buffers, as `_EnsembleKernels` for the
    critics: `forward(obs, tag)` gives the head's output `[B, 2·A]` (mean and raw log-std) and
    keeps the layer inputs of `tag`; `backward_params(tag, grad)` writes the gradients of
    Σ grad·output with respect to every weight and bias into their `.grad` (overwriting them).
    The same ops as `nn.Linear` under autograd (`addmm` forward, `mm` backward)."""

    def __init__(self, actor: SquashedGaussianActor, slope: float) -> None:
        self.actor = actor
        self.layers: list[torch.nn.Linear] = [
            m for m in [*actor.trunk, actor.head] if isinstance(m, torch.nn.Linear)
        ]
        self.slope = slope
        self._saved: dict[tuple[str, int], list[torch.Tensor]] = {}
        self._grads: dict[int, list[torch.Tensor]] = {}
        self.generation: dict[str, int] = {}

    def forward(self, obs: torch.Tensor, tag: str) -> torch.Tensor:
        batch = obs.shape[0]
        saved = self._saved.get((tag, batch))
        if saved is None:
            w = self.layers[0].weight
            saved = [obs, *(w.new_empty(batch, m.out_features) for m in self.layers[:-1])]
            self._saved[(tag, batch)] = saved
        saved[0] = obs
        h = obs
        for layer, out in zip(self.layers[:-1], saved[1:], strict=True):
            h = torch.addmm(layer.bias, h, layer.weight.t(), out=out)
            _activate(h, self.slope)
        self.generation[tag] = self.generation.get(tag, 0) + 1
        head = self.layers[-1]
        return torch.addmm(head.bias, h, head.weight.t())

    def backward_params(self, tag: str, grad: torch.Tensor) -> None:
        batch = grad.shape[0]
        inputs = self._saved[(tag, batch)]
        buffers = self._grads.get(batch)
        if buffers is None:
            w = self.layers[0].weight
            buffers = [w.new_empty(batch, m.out_features) for m in self.layers[:-1]]
            self._grads[batch] = buffers
        for k in range(len(self.layers) - 1, -1, -1):
            layer = self.layers[k]
            weight_grad, bias_grad = _grad_buffers(layer.weight, layer.bias)
            torch.mm(grad.t(), inputs[k], out=weight_grad)
            torch.sum(grad, 0, out=bias_grad)
            if k > 0:
                grad = torch.mm(grad, layer.weight, out=buffers[k - 1])
                _activation_backward(grad, inputs[k], self.slope)


class _ActorOutput(torch.autograd.Function):
    """The actor head's output `[B, 2·A]` through `_ActorKernels`, differentiable in the actor's
    parameters: the backward writes their gradients into `.grad` itself (so it returns none; pass
    one parameter as `anchor`, so that autograd calls it)."""

    @staticmethod
    def forward(
        ctx: Any, anchor: torch.Tensor, kernels: _ActorKernels, obs: torch.Tensor
    ) -> torch.Tensor:
        ctx.kernels = kernels
        out = kernels.forward(obs, "actor")
        ctx.generation = kernels.generation["actor"]
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[None, None, None]:
        kernels: _ActorKernels = ctx.kernels
        if kernels.generation["actor"] != ctx.generation:
            raise RuntimeError(
                "the actor ran again before this backward: its saved activations are overwritten "
                "(backpropagate each actor loss before computing the next)"
            )
        kernels.backward_params("actor", grad)
        return None, None, None


class _CriticOfAction(torch.autograd.Function):
    """Q_e(s, a) `[E, B]` of an `_EnsembleKernels`' critic as a function of the action only (the
    critics' weights get no gradient, as with their `requires_grad` off)."""

    @staticmethod
    def forward(
        ctx: Any, action: torch.Tensor, kernels: _EnsembleKernels, obs: torch.Tensor
    ) -> torch.Tensor:
        ctx.kernels, ctx.n_obs = kernels, obs.shape[-1]
        q = kernels.forward(obs, action, "actor")
        ctx.generation = kernels.generation["actor"]
        return q

    @staticmethod
    def backward(ctx: Any, dq: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        kernels: _EnsembleKernels = ctx.kernels
        if kernels.generation["actor"] != ctx.generation:
            raise RuntimeError(
                "the critics ran again on an action before this backward: its saved activations "
                "are overwritten (backpropagate each actor loss before computing the next)"
            )
        return kernels.backward_action("actor", dq, ctx.n_obs), None, None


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
        # Built on first use, and again if a subclass or a caller replaces the module or optimiser.
        self._kernel_cache: dict[str, tuple[torch.nn.Module, _EnsembleKernels | None]] = {}
        self._actor_cache: tuple[torch.nn.Module, _ActorKernels | None] | None = None
        self._step_cache: dict[str, _AdamStep] = {}

    def _kernels(self, name: str) -> _EnsembleKernels | None:
        """The hand-written forward/backward of `self.<name>` (critic or critic_target), or None
        where it does not cover that module (which then runs through autograd)."""
        module = getattr(self, name)
        cached = self._kernel_cache.get(name)
        if cached is None or cached[0] is not module:
            slope = _ensemble_slope(module)
            kernels = None if slope is None else _EnsembleKernels(module, slope)
            cached = self._kernel_cache[name] = (module, kernels)
        return cached[1]

    def _actor_kernels(self) -> _ActorKernels | None:
        """The hand-written trunk and head of `self.actor`, or None where they do not cover it."""
        cached = self._actor_cache
        if cached is None or cached[0] is not self.actor:
            slope = _actor_slope(self.actor)
            kernels = None
            if slope is not None:
                assert isinstance(self.actor, SquashedGaussianActor)
                kernels = _ActorKernels(self.actor, slope)
            cached = self._actor_cache = (self.actor, kernels)
        return cached[1]

    def _sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`self.actor.sample(obs, self.generator)` (with autograd where grad mode is on), through
        `_ActorKernels` where they apply: the same ops, the same noise."""
        kernels = self._actor_kernels()
        if kernels is None:
            return self.actor.sample(obs, self.generator)
        if torch.is_grad_enabled():
            out = _ActorOutput.apply(kernels.layers[0].weight, kernels, obs)
        else:
            out = kernels.forward(obs, "target")
        actor = kernels.actor
        mean, log_std = out.chunk(2, dim=-1)
        log_std = log_std.clamp(actor.log_std_min, actor.log_std_max)
        noise = torch.randn(
            mean.shape, generator=self.generator, device=mean.device, dtype=mean.dtype
        )
        action, log_prob, _ = squash_gaussian(mean, log_std, noise, actor.scale, actor.center)
        return action, log_prob

    def _adam_step(self, name: str) -> _AdamStep:
        """The fast step of `self.<name>` (an optimiser)."""
        optimizer = getattr(self, name)
        step = self._step_cache.get(name)
        if step is None or step.optimizer is not optimizer:
            step = self._step_cache[name] = _AdamStep(optimizer)
        return step

    def _q(self, name: str, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """`self.<name>(obs, action)` without autograd (through the kernels where they apply)."""
        kernels = self._kernels(name)
        if kernels is None:
            return getattr(self, name)(obs, action)
        return kernels.forward(obs, action, name)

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
        next_action, next_log_prob = self._sample(batch.next_obs)
        next_q = self._q("critic_target", batch.next_obs, next_action).amin(0)
        soft_value = next_q - self.alpha * next_log_prob
        return batch.reward + self.gamma * (1.0 - batch.terminated) * soft_value

    def critic_loss(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """Σ over the critics of the mean squared TD error, and the critics' Q(s, a) `[2, B]`
        (through autograd: `update` computes the same loss's gradient by hand where it can)."""
        target = self.compute_target(batch)
        q = self.critic(batch.obs, batch.action)
        return (q - target).square().mean(1).sum(), q

    def actor_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean(α·log π(ã|s) − min Q(s, ã)) and log π(ã|s) (for the α loss and diagnostics).

        Call with the critics' `requires_grad` off (as `update` does) unless their weight gradients
        are wanted. The loss must be backpropagated before the next call (the activations for the
        backward are kept in buffers that the next call overwrites), and where `_ActorKernels`
        cover the actor, that backward overwrites the actor's `.grad` (it does not accumulate).
        """
        action, log_prob = self._sample(obs)
        kernels = self._kernels("critic")
        if kernels is None or self._critic_params[0].requires_grad:
            q = self.critic(obs, action)
        else:
            q = _CriticOfAction.apply(action, kernels, obs)
        return (self.alpha * log_prob - q.amin(0)).mean(), log_prob

    def _critic_step(
        self, batch: Batch, diagnostics: bool
    ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Gradient step of the critics; their loss (if `diagnostics`, else None) and Q(s, a)."""
        kernels = self._kernels("critic")
        q_loss: torch.Tensor | None
        if kernels is None:
            q_loss, q = self.critic_loss(batch)
            self.critic_optimizer.zero_grad(set_to_none=True)
            q_loss.backward()
        else:
            target = self.compute_target(batch)
            with torch.no_grad():
                q = kernels.forward(batch.obs, batch.action, "critic")
                diff = q - target
                # d/dq of Σ_e mean_b (q − y)²: 2·(q − y)/B (bit for bit what autograd computes).
                kernels.backward_params("critic", diff * (2.0 / q.shape[1]))
                q_loss = diff.square().mean(1).sum() if diagnostics else None
        self._adam_step("critic_optimizer").step()
        return q_loss, q

    def update(self, batch: Batch, diagnostics: bool = False) -> dict[str, torch.Tensor] | None:
        """One gradient step of critics, actor, α and the targets; with `diagnostics`, also the
        losses, α, the policy entropy estimate and the mean Q as (unsynced) 0-d tensors."""
        q_loss, q = self._critic_step(batch, diagnostics)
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
        actor_step = self._adam_step("actor_optimizer")
        loss = pi_loss
        if self.alpha_optimizer is not None:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            loss = loss + alpha_loss  # disjoint graphs: one backward gives both gradients
            self.log_alpha.grad = None
        if self._actor_kernels() is None:
            actor_step.zero_grad()  # (else the backward overwrites every actor gradient)
        loss.backward()
        actor_step.step()
        if self.alpha_optimizer is not None:
            self._adam_step("alpha_optimizer").step()
            self.alpha = self.log_alpha.detach().exp()

        self.num_updates += 1

        if not diagnostics:
            return None
        assert q_loss is not None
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
