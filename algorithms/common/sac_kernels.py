"""The speed of `SACCore`'s update: hand-written forward/backward kernels and a fused Adam step.

`SACKernels` is what `algorithms.common.sac_core` calls; each of its methods gives what the module
or optimiser it is handed gives (`critic(obs, action)`, `actor.sample(obs)`, `loss.backward()`,
`optimizer.step()`) with the same ops, and falls back to exactly that where no kernel covers the
module (`tests/test_sac_kernels_match_autograd.py` pins the states after a few updates to within
float32 rounding: on the AVX2 EPYC of 2026-12-24 the actor's weights differ in their last bits
after one update, before the head's change as after it).

Speed on CPU (one update is 16 matmuls of 256×256×256; the target is at most 2× their time,
through the same library, measured in one process by `benchmarks/bench_sac_throughput.py`):
- the critics (a `QEnsemble`, both members in one batched matmul per layer) run through
  `_EnsembleKernels` and the actor's trunk and head through `_ActorKernels`: their forward and
  backward written out with the same ops that autograd runs (`baddbmm`/`addmm`, the activation in
  place, `bmm`/`mm` with a transposed operand per gradient; the critics' one-output head is `addmv`
  per member, as `EnsembleLinear` computes it, with `mv` and an outer product for its gradients),
  into buffers kept from one update to the next; only the small `[B, A]` squash and log-density stay
  in autograd. The head was a `baddbmm` with one column until 2026-12-24: MKL's batched matmul runs
  that shape ~4x slower than a matrix-vector product (~250 µs against ~60 µs a call for `[2, 256,
  256] × [2, 256, 1]` on an AVX2 EPYC), which made one update ~8% slower (the numbers changed then:
  `tests/test_golden.py`, `NUMERICS`). The kernels' gain is mostly not autograd's but the
  allocator's: each fresh `[2, 256, 256]` tensor came from memory returned to the system, so the op
  that first wrote it paid its page faults (~170 per update before, none now); measured side by side
  on a busy machine, update / floor went from ~2.3 to ~1.95-2.05 (the actor kernels ~0.05 of it).
  Their products and the bias and activation fused with them go through `Gemm`
  (`algorithms.common.gemm`): oneDNN for the large ones where torch's kernels are AVX-512 (on an
  AMD EPYC there MKL runs them at about half oneDNN's speed), MKL's `baddbmm`/`addmm`/`bmm`/`mm`
  otherwise. Where a network is not one these cover (SPiRL's actor, a custom critic), or the
  critics' weight gradients are wanted, it runs through its module and autograd;
- the actor loss backpropagates through the critics without their weight gradients (`frozen`);
- Adam is the fused kernel (one pass per tensor), called directly (`_AdamStep`: torch.optim's
  per-step bookkeeping cost about as much as the kernel).
What is left beyond the matmuls (torch profiler, `scripts/sac_update_floor.py --profile`): the
bias broadcasts of `baddbmm`/`addmm` and the in-place activations and their backward over the
`[2, 256, 256]` activations (~10% of the floor), the three fused Adam steps and the Polyak average
(~5%), and ~150 small ops of a few µs each (the squash, the losses, α, Adam's step counters).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

import torch

from algorithms.common.gemm import Gemm
from algorithms.common.networks import (
    EnsembleLinear,
    QEnsemble,
    SquashedGaussianActor,
    SquashedGaussianPolicy,
    squash_gaussian,
)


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

    def __init__(self, critic: QEnsemble, slope: float, gemm: Gemm) -> None:
        self.critic = critic
        self.gemm = gemm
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
            h = self.gemm.linear(h, layer.weight, layer.bias, self.slope, out)
        self.generation[tag] = self.generation.get(tag, 0) + 1
        last = self.layers[-1]
        if last.out_dim != 1:
            return torch.baddbmm(last.bias, h, last.weight).squeeze(-1)
        q = h.new_empty(self.n_members, batch)
        for e in range(self.n_members):  # as `EnsembleLinear` computes a one-output layer
            torch.addmv(last.bias[e, 0], h[e], last.weight[e, :, 0], out=q[e])
        return q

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
        layer = self.layers[k]
        weight_t = layer.weight.transpose(1, 2)
        if layer.out_dim == 1:  # an outer product: what `addmv`'s backward computes
            out = torch.mul(grad, weight_t, out=buffers[k - 1])
        else:
            out = self.gemm.matmul(grad, weight_t, buffers[k - 1])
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
            if layer.out_dim == 1:  # a matrix-vector product per member, as `addmv`'s backward
                for e in range(self.n_members):
                    torch.mv(inputs[k][e].t(), grad[e, :, 0], out=weight_grad[e, :, 0])
            else:
                self.gemm.matmul(inputs[k].transpose(1, 2), grad, weight_grad)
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

    def __init__(self, actor: SquashedGaussianActor, slope: float, gemm: Gemm) -> None:
        self.actor = actor
        self.gemm = gemm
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
            h = self.gemm.linear(h, layer.weight.t(), layer.bias, self.slope, out)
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
            self.gemm.matmul(grad.t(), inputs[k], weight_grad)
            torch.sum(grad, 0, out=bias_grad)
            if k > 0:
                grad = self.gemm.matmul(grad, layer.weight, buffers[k - 1])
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


@contextlib.contextmanager
def frozen(params: Sequence[torch.Tensor]) -> Iterator[None]:
    """`requires_grad` off for `params` inside: autograd then skips their gradients, and
    `SACKernels.q_of_action` backpropagates to the action only."""
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class SACKernels:
    """A SAC core's networks and optimisers through the kernels where they cover them, else
    through the modules, autograd and `optimizer.step()`; the numbers are the same either way.

    Each method takes the module or optimiser itself, so that one replaced after the core was
    built (SPiRL swaps in its own actor and critics) gets kernels of its own. `enabled=False` runs
    everything the plain way (the reference the kernels are tested against).
    """

    def __init__(self, enabled: bool = True, gemm: Gemm | None = None) -> None:
        self.enabled = enabled
        self.gemm = Gemm() if gemm is None else gemm
        """Which library computes the kernels' matrix products (`algorithms.common.gemm`)."""
        # Built on first use, keyed by the object (so a replaced one is held until this goes).
        self._critics: dict[torch.nn.Module, _EnsembleKernels | None] = {}
        self._actors: dict[torch.nn.Module, _ActorKernels | None] = {}
        self._steps: dict[torch.optim.Optimizer, _AdamStep] = {}

    def for_critic(self, critic: torch.nn.Module) -> _EnsembleKernels | None:
        """The kernels of a critic ensemble, or None where they do not cover it."""
        if critic not in self._critics:
            slope = _ensemble_slope(critic)
            kernels = None
            if self.enabled and slope is not None and isinstance(critic, QEnsemble):
                kernels = _EnsembleKernels(critic, slope, self.gemm)
            self._critics[critic] = kernels
        return self._critics[critic]

    def for_actor(self, actor: torch.nn.Module) -> _ActorKernels | None:
        """The kernels of an actor's trunk and head, or None where they do not cover it."""
        if actor not in self._actors:
            slope = _actor_slope(actor)
            kernels = None
            if self.enabled and slope is not None and isinstance(actor, SquashedGaussianActor):
                kernels = _ActorKernels(actor, slope, self.gemm)
            self._actors[actor] = kernels
        return self._actors[actor]

    def sample(
        self, actor: SquashedGaussianPolicy, obs: torch.Tensor, generator: torch.Generator
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """`actor.sample(obs, generator)` (with autograd where grad mode is on): the same ops,
        the same noise. Through the kernels, backpropagate before the next call (it overwrites
        the activations the backward reads); that backward overwrites the actor's `.grad`."""
        kernels = self.for_actor(actor)
        if kernels is None:
            return actor.sample(obs, generator)
        if torch.is_grad_enabled():
            out = _ActorOutput.apply(kernels.layers[0].weight, kernels, obs)
        else:
            out = kernels.forward(obs, "target")
        mean, log_std = out.chunk(2, dim=-1)
        log_std = log_std.clamp(kernels.actor.log_std_min, kernels.actor.log_std_max)
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        action, log_prob, _ = squash_gaussian(
            mean, log_std, noise, kernels.actor.scale, kernels.actor.center
        )
        return action, log_prob

    def q(self, critic: torch.nn.Module, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """`critic(obs, action)`, through the kernels where grad mode is off."""
        kernels = self.for_critic(critic)
        if kernels is None or torch.is_grad_enabled():
            return critic(obs, action)
        return kernels.forward(obs, action, "no_grad")

    def q_of_action(
        self, critic: torch.nn.Module, obs: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        """`critic(obs, action)` differentiable in `action` only where the critic is `frozen`
        (through the kernels; backpropagate before the next call), else `critic(obs, action)`."""
        kernels = self.for_critic(critic)
        if kernels is None or kernels.layers[0].weight.requires_grad:
            return critic(obs, action)
        return _CriticOfAction.apply(action, kernels, obs)

    def squared_error_backward(
        self, critic: torch.nn.Module, obs: torch.Tensor, action: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        """Backpropagate Σ_e mean_b (Q_e(s, a) − y)² into the critic's `.grad` (accumulating, as
        `backward` does, unless the kernels cover it: then overwriting); Q(s, a) `[E, B]`."""
        kernels = self.for_critic(critic)
        if kernels is None:
            q = critic(obs, action)
            (q - target).square().mean(1).sum().backward()
            return q.detach()
        with torch.no_grad():
            q = kernels.forward(obs, action, "critic")
            # d/dq of Σ_e mean_b (q − y)²: 2·(q − y)/B (bit for bit what autograd computes).
            kernels.backward_params("critic", (q - target) * (2.0 / q.shape[1]))
        return q

    def zero_grad(
        self, optimizer: torch.optim.Optimizer, module: torch.nn.Module | None = None
    ) -> None:
        """`optimizer.zero_grad(set_to_none=True)`, skipped where the kernels of `module` (the
        network it steps) overwrite its `.grad` anyway, into buffers they keep."""
        if module is not None and self._overwrites_grads(module):
            return
        self._adam_step(optimizer).zero_grad()

    def step(self, optimizer: torch.optim.Optimizer) -> None:
        """`optimizer.step()`, through the fused kernel directly where it can be."""
        if not self.enabled:
            optimizer.step()
            return
        self._adam_step(optimizer).step()

    def _overwrites_grads(self, module: torch.nn.Module) -> bool:
        if isinstance(module, QEnsemble):
            return self.for_critic(module) is not None
        return self.for_actor(module) is not None

    def _adam_step(self, optimizer: torch.optim.Optimizer) -> _AdamStep:
        step = self._steps.get(optimizer)
        if step is None:
            step = self._steps[optimizer] = _AdamStep(optimizer)
        return step
