"""Network building blocks shared by the algorithms.

- `mlp`: the multi-layer perceptron builder of every algorithm and of the skill model.
- `SquashedGaussianActor`: the SAC policy, a Gaussian over pre-tanh actions whose sample is squashed
  by tanh and rescaled to the action box, with the exact change-of-variables log-density
  (`squash_gaussian` is the same computation as a free function of a given noise).
- `EnsembleLinear` / `QEnsemble`: E critics Q(s, a) with stacked weights, so that all members of
  a layer run in one batched matmul (`torch.baddbmm`) instead of E separate ones; SAC's twin critics
  are `QEnsemble(..., n_members=2)`.

Everything takes plain dimensions and `torch` tensors, nothing SAC specific, so that the
hierarchical algorithms (e.g. SPiRL's high-level SAC over skills) can reuse it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import nn

_LOG_2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

Activation = Callable[[], nn.Module]
"""A factory of activation modules, e.g. `nn.Tanh` or `relu_inplace`."""


def relu_inplace() -> nn.Module:
    """ReLU computed in place. Safe wherever it follows a linear layer (whose backward needs its
    input, not its output), and it saves one activation-sized allocation and memory pass per layer,
    which is a large part of a small MLP's cost on CPU."""
    return nn.ReLU(inplace=True)


def mlp(
    in_dim: int,
    hidden: Sequence[int],
    out_dim: int,
    activation: Activation = relu_inplace,
    output_activation: Activation | None = None,
    batch_norm: bool = False,
) -> nn.Sequential:
    """Linear layers `in_dim -> hidden[0] -> ... -> hidden[-1] -> out_dim`, with `activation()`
    after every hidden layer (preceded by `nn.BatchNorm1d` if `batch_norm`) and
    `output_activation()` (if given) after the last one. Parameters are created layer by layer in
    that order, so a seeded RNG gives every network built the same way the same weights."""
    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for d_in, d_out in itertools.pairwise(dims):
        layers.append(nn.Linear(d_in, d_out))
        if batch_norm:
            layers.append(nn.BatchNorm1d(d_out))
        layers.append(activation())
    layers.append(nn.Linear(dims[-1], out_dim))
    if output_activation is not None:
        layers.append(output_activation())
    return nn.Sequential(*layers)


def squash_gaussian(
    mean: torch.Tensor,
    log_std: torch.Tensor,
    noise: torch.Tensor,
    scale: torch.Tensor,
    center: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Reparameterised sample of `center + scale * tanh(u)`, `u ~ N(mean, exp(log_std)^2)`, from the
    standard normal `noise`; returns `(action, log_prob, u)`, `log_prob` summed over the last axis.

    Change of variables: log p(a) = log N(u; mean, std) − Σ log|da/du|, where
    - log N(u; mean, std) = −noise²/2 − log std − log(2π)/2, exact since u − mean = std·noise;
    - log|da/du| = log scale + log(1 − tanh²u) = log scale − 2·log cosh u, and
      log cosh u = logaddexp(u, −u) − log 2 is exact and finite where tanh(u) rounds to ±1.
    The terms that do not depend on the parameters (noise², the constants) are computed without
    autograd, which keeps the graph to a few nodes (each costs a dispatch on CPU).
    """
    u = torch.addcmul(mean, log_std.exp(), noise)
    with torch.no_grad():
        const = (-0.5 * noise.square()).sum(-1) - (
            (_HALF_LOG_2PI + 2.0 * _LOG_2) * mean.shape[-1] + scale.log().sum()
        )
    log_prob = (2.0 * torch.logaddexp(u, -u) - log_std).sum(-1) + const
    return torch.addcmul(center, torch.tanh(u), scale), log_prob, u


class SquashedGaussianPolicy(nn.Module):
    """What every tanh-squashed Gaussian policy shares: given `forward(obs) -> (mean, log_std)` of
    the pre-tanh Gaussian and the `center`/`scale` buffers of the box, sampling with and without
    the log-density, and the deterministic (squashed-mean) action. SAC's actor and SPiRL's
    high-level policy are both one."""

    center: torch.Tensor
    scale: torch.Tensor

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def sample(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised action in the box and its log-density (summed over action dims);
        the noise comes from `generator` (torch's global RNG if None)."""
        mean, log_std = self(obs)
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        action, log_prob, _ = squash_gaussian(mean, log_std, noise, self.scale, self.center)
        return action, log_prob

    def sample_action(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """The action of `sample` (same noise draw) without its log-density: cheaper, for acting."""
        mean, log_std = self(obs)
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        return torch.addcmul(
            self.center, torch.tanh(torch.addcmul(mean, log_std.exp(), noise)), self.scale
        )

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """The squashed mean, `center + scale * tanh(mean)` (the evaluation action)."""
        mean, _ = self(obs)
        return torch.tanh(mean) * self.scale + self.center


class SquashedGaussianActor(SquashedGaussianPolicy):
    """A tanh-squashed diagonal Gaussian policy over a box, as in SAC.

    The trunk `mlp(obs_dim, hidden)` ends in one linear head giving the mean and the log-std of the
    pre-tanh Gaussian (the log-std is clamped to `log_std_bounds`). `sample` draws a reparameterised
    action (differentiable in the parameters) with its log-density; `deterministic` is the squashed
    mean. Actions are rescaled from (-1, 1) to [low, high].
    """

    def __init__(
        self,
        obs_dim: int,
        action_low: np.ndarray | torch.Tensor,
        action_high: np.ndarray | torch.Tensor,
        hidden: Sequence[int] = (256, 256),
        activation: Activation = relu_inplace,
        log_std_bounds: tuple[float, float] = (-20.0, 2.0),
    ) -> None:
        super().__init__()
        if not hidden:
            raise ValueError("the actor needs at least one hidden layer")
        low = torch.as_tensor(np.asarray(action_low), dtype=torch.float32).flatten()
        high = torch.as_tensor(np.asarray(action_high), dtype=torch.float32).flatten()
        if not (torch.isfinite(low).all() and torch.isfinite(high).all() and (high > low).all()):
            raise ValueError("the action space must be a bounded box with high > low")
        self.action_dim = low.numel()
        self.log_std_min, self.log_std_max = log_std_bounds
        self.trunk = mlp(obs_dim, hidden[:-1], hidden[-1], activation, output_activation=activation)
        # One head for mean and log-std (one matmul instead of two; same function class).
        self.head = nn.Linear(hidden[-1], 2 * self.action_dim)
        self.register_buffer("center", (high + low) / 2)
        self.register_buffer("scale", (high - low) / 2)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The pre-tanh Gaussian's mean and clamped log-std."""
        mean, log_std = self.head(self.trunk(obs)).chunk(2, dim=-1)
        return mean, log_std.clamp(self.log_std_min, self.log_std_max)


class EnsembleLinear(nn.Module):
    """`n_members` independent linear layers with stacked weights: input `[E, B, in]` (or `[B, in]`,
    shared by every member), output `[E, B, out]`, one `torch.baddbmm` for all members; a layer of
    one output (a critic's head) is one `torch.addmv` per member instead (a batched matmul with
    one column runs a general kernel ~4x slower than the matrix-vector product on CPU).

    `weight[e]` is member e's `nn.Linear.weight` transposed (`[in, out]`); `bias[e, 0]` is its bias.
    Initialised like `nn.Linear` (uniform in ±1/sqrt(in) for weight and bias).
    """

    def __init__(self, n_members: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.n_members, self.in_dim, self.out_dim = n_members, in_dim, out_dim
        self.weight = nn.Parameter(torch.empty(n_members, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(n_members, 1, out_dim))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_dim)
        with torch.no_grad():
            self.weight.uniform_(-bound, bound)
            self.bias.uniform_(-bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            x = x.expand(self.n_members, *x.shape)
        if self.out_dim == 1:
            columns = [
                torch.addmv(self.bias[e, 0], x[e], self.weight[e, :, 0])
                for e in range(self.n_members)
            ]
            return torch.stack(columns).unsqueeze(-1)
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"n_members={self.n_members}, in_dim={self.in_dim}, out_dim={self.out_dim}"


class QEnsemble(nn.Module):
    """`n_members` independent critics Q_e(s, a) = MLP_e([s, a]) computed together.

    `forward(obs [B, obs_dim], action [B, action_dim]) -> [E, B]`. Member e equals
    `mlp(obs_dim + action_dim, hidden, 1, activation)` with layer k's weight `layers[k].weight[e].T`
    and bias `layers[k].bias[e, 0]` (a unit test checks it).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: Sequence[int] = (256, 256),
        n_members: int = 2,
        activation: Activation = relu_inplace,
    ) -> None:
        super().__init__()
        dims = [obs_dim + action_dim, *hidden, 1]
        self.n_members = n_members
        self.layers = nn.ModuleList(
            EnsembleLinear(n_members, d_in, d_out) for d_in, d_out in itertools.pairwise(dims)
        )
        self.activation = activation()

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, action], dim=-1)
        for layer in self.layers[:-1]:
            x = self.activation(layer(x))
        return self.layers[-1](x).squeeze(-1)
