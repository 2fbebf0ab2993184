"""Skill priors p(z | s): SPiRL's Gaussian MLP and ReSkill's state-conditioned Real-NVP flow.

Both are invertible maps between a skill z and a base variable n ~ N(0, I), conditioned on the
segment's first state s, with one interface:

- `forward(z, s) -> (n, log_det)`: the normalising direction, log_det = log |det ∂n/∂z|;
- `inverse(n, s) -> z`: the sampling direction (ReSkill's high level acts in the base space:
  z = prior.inverse(n, s));
- `log_prob(z, s) = log N(n; 0, I) + log_det` (change of variables), `sample(s)`;
- `numpy_inverse()`: a frozen numpy copy of `inverse` for one row at a time (ReSkill's and DSR's
  high level maps a skill every H env steps, where torch's per-op overhead on a 512-wide flow
  costs about 1 ms; see `algorithms.common.numpy_mlp`).

For the Gaussian prior n = (z - μ(s)) / σ(s); `distribution(s)` gives (μ, log σ), and `net` is the
MLP SPiRL initialises its high-level policy from (its output is [μ, log σ]).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from algorithms.common.networks import mlp
from algorithms.common.numpy_mlp import NumpyMLP
from algorithms.skills.config import SkillConfig
from algorithms.skills.mlp import skill_mlp

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

_LOG_STD_BOUNDS = (-10.0, 2.0)
"""The Gaussian prior's log σ is clamped to this range."""

NumpyInverse = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""z = inverse(n, s) on float32 numpy rows (1-d, or 2-d batches)."""


def standard_normal_log_prob(n: torch.Tensor) -> torch.Tensor:
    """log N(n; 0, I) per row."""
    return -(0.5 * n.pow(2) + _HALF_LOG_2PI).sum(dim=-1)


class SkillPrior(nn.Module):
    """An invertible map z <-> n conditioned on s; subclasses define `forward` and `inverse`."""

    latent_dim: int

    def forward(self, z: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def inverse(self, n: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def numpy_inverse(self) -> NumpyInverse:
        """`inverse` as a numpy function of the current weights (a snapshot)."""
        raise NotImplementedError

    def log_prob(self, z: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """log p(z | s) per row."""
        n, log_det = self(z, s)
        return standard_normal_log_prob(n) + log_det

    def nll(self, z: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """Mean negative log-likelihood of the rows (the prior's training loss)."""
        return -self.log_prob(z, s).mean()

    def sample(self, s: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """One z per row of s."""
        n = torch.randn(
            (*s.shape[:-1], self.latent_dim), generator=generator, dtype=s.dtype, device=s.device
        )
        return self.inverse(n, s)


class GaussianMLPPrior(SkillPrior):
    """SPiRL's learned prior: an MLP s -> (μ, log σ) of a diagonal Gaussian over z."""

    def __init__(self, obs_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.latent_dim = cfg.latent_dim
        self.net = skill_mlp(
            cfg,
            obs_dim,
            [cfg.prior_hidden] * cfg.prior_layers,
            2 * cfg.latent_dim,
            batch_norm=cfg.prior_batch_norm,
        )

    def distribution(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, log σ) of p(z | s)."""
        mean, log_std = self.net(s).chunk(2, dim=-1)
        return mean, log_std.clamp(*_LOG_STD_BOUNDS)

    def forward(self, z: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.distribution(s)
        return (z - mean) * torch.exp(-log_std), -log_std.sum(dim=-1)

    def inverse(self, n: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        mean, log_std = self.distribution(s)
        return mean + log_std.exp() * n

    def numpy_inverse(self) -> NumpyInverse:
        net, d = NumpyMLP.from_torch(self.net), self.latent_dim

        def inverse(n: np.ndarray, s: np.ndarray) -> np.ndarray:
            out = net(s)
            return out[..., :d] + np.exp(np.clip(out[..., d:], *_LOG_STD_BOUNDS)) * n

        return inverse


class AffineCoupling(nn.Module):
    """One Real-NVP coupling (ours, `flow_coupling: shared_net`): the entries where `mask` is 1
    pass through and, with s, condition an affine map of the others through one ReLU net that
    gives both the log-scale and the shift: n = z·exp(log_s) + t there, with
    log_s = 3·tanh(raw / 3) (so e^±3 per coupling); the last layer starts at zero (identity)."""

    mask: torch.Tensor

    def __init__(self, latent_dim: int, obs_dim: int, hidden: int, mask: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("mask", mask)
        self.net = mlp(latent_dim + obs_dim, [hidden, hidden], 2 * latent_dim, nn.ReLU)
        last = self.net[-1]
        assert isinstance(last, nn.Linear)
        nn.init.zeros_(last.weight)  # start as the identity map
        nn.init.zeros_(last.bias)

    def _params(self, kept: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raw_scale, shift = self.net(torch.cat([kept, s], dim=-1)).chunk(2, dim=-1)
        free = 1.0 - self.mask
        return 3.0 * torch.tanh(raw_scale / 3.0) * free, shift * free

    def forward(self, z: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        log_s, t = self._params(z * self.mask, s)
        return z * torch.exp(log_s) + t, log_s.sum(dim=-1)

    def inverse(self, n: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        log_s, t = self._params(n * self.mask, s)  # masked entries are equal in n and z
        return (n - t) * torch.exp(-log_s)

    def numpy_inverse(self) -> NumpyInverse:
        """`inverse` in numpy (as `_params`: the free entries' log-scale and shift)."""
        net = NumpyMLP.from_torch(self.net)
        mask = self.mask.cpu().numpy().astype(np.float32)
        free, d = 1.0 - mask, len(mask)

        def inverse(n: np.ndarray, s: np.ndarray) -> np.ndarray:
            out = net(np.concatenate([n * mask, s], axis=-1))
            log_s = 3.0 * np.tanh(out[..., :d] / 3.0) * free
            return (n - out[..., d:] * free) * np.exp(-log_s)

        return inverse


class HalfSplitCoupling(nn.Module):
    """One coupling as ReSkill's `R_NVP` (`reskill/models/rnvp.py`): z splits into its first k
    entries and the rest (the halves swap roles when `flip`); the kept half x1 and s condition two
    separate networks, a log-scale net ending in tanh (so each coupling scales by e^±1 at most)
    and a shift net, and the other half maps as x2 -> x2·exp(log_s) + t. Default init."""

    def __init__(self, latent_dim: int, obs_dim: int, hidden: int, flip: bool) -> None:
        super().__init__()
        k = latent_dim // 2  # ReSkill's configs: k = d / 2
        self.split, self.flip = k, flip
        kept, free = (latent_dim - k, k) if flip else (k, latent_dim - k)
        widths = [hidden, hidden]
        self.scale_net = mlp(kept + obs_dim, widths, free, nn.LeakyReLU, nn.Tanh)
        self.shift_net = mlp(kept + obs_dim, widths, free, nn.LeakyReLU)

    def _halves(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(kept, transformed) halves of x."""
        first, second = x[..., : self.split], x[..., self.split :]
        return (second, first) if self.flip else (first, second)

    def _join(self, kept: torch.Tensor, moved: torch.Tensor) -> torch.Tensor:
        return torch.cat([moved, kept] if self.flip else [kept, moved], dim=-1)

    def forward(self, z: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        kept, moved = self._halves(z)
        h = torch.cat([kept, s], dim=-1)
        log_s = self.scale_net(h)
        return self._join(kept, moved * torch.exp(log_s) + self.shift_net(h)), log_s.sum(dim=-1)

    def inverse(self, n: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        kept, moved = self._halves(n)  # the kept half is equal in n and z
        h = torch.cat([kept, s], dim=-1)
        return self._join(kept, (moved - self.shift_net(h)) * torch.exp(-self.scale_net(h)))

    def numpy_inverse(self) -> NumpyInverse:
        """`inverse` in numpy."""
        scale_net = NumpyMLP.from_torch(self.scale_net)
        shift_net = NumpyMLP.from_torch(self.shift_net)
        k, flip = self.split, self.flip

        def inverse(n: np.ndarray, s: np.ndarray) -> np.ndarray:
            first, second = n[..., :k], n[..., k:]
            kept, moved = (second, first) if flip else (first, second)
            h = np.concatenate([kept, s], axis=-1)
            moved = (moved - shift_net(h)) * np.exp(-scale_net(h))
            return np.concatenate([moved, kept] if flip else [kept, moved], axis=-1)

        return inverse


Coupling = AffineCoupling | HalfSplitCoupling


class ConditionalRealNVP(SkillPrior):
    """ReSkill's skill prior: `flow_couplings` affine couplings conditioned on the state over a
    standard normal base. `flow_coupling` picks the coupling: `reskill` (`HalfSplitCoupling`, the
    original's: halves flipped every other layer) or `shared_net` (`AffineCoupling`, ours:
    parity masks alternating)."""

    def __init__(self, obs_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.latent_dim = cfg.latent_dim
        couplings: list[nn.Module] = []
        for i in range(cfg.flow_couplings):
            if cfg.flow_coupling == "reskill":
                couplings.append(
                    HalfSplitCoupling(cfg.latent_dim, obs_dim, cfg.flow_hidden, flip=i % 2 == 1)
                )
            else:
                parity = torch.arange(cfg.latent_dim) % 2
                mask = (parity == (i % 2)).to(torch.float32)
                couplings.append(AffineCoupling(cfg.latent_dim, obs_dim, cfg.flow_hidden, mask))
        self.couplings = nn.ModuleList(couplings)

    def _couplings(self) -> list[Coupling]:
        out = []
        for coupling in self.couplings:
            assert isinstance(coupling, AffineCoupling | HalfSplitCoupling)
            out.append(coupling)
        return out

    def forward(self, z: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        log_det = torch.zeros(z.shape[:-1], dtype=z.dtype, device=z.device)
        for coupling in self._couplings():
            z, ld = coupling(z, s)
            log_det = log_det + ld
        return z, log_det

    def inverse(self, n: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        for coupling in reversed(self._couplings()):
            n = coupling.inverse(n, s)
        return n

    def numpy_inverse(self) -> NumpyInverse:
        steps = [coupling.numpy_inverse() for coupling in reversed(self._couplings())]

        def inverse(n: np.ndarray, s: np.ndarray) -> np.ndarray:
            for step in steps:
                n = step(n, s)
            return n

        return inverse


def make_prior(obs_dim: int, cfg: SkillConfig) -> SkillPrior:
    if cfg.prior == "flow":
        return ConditionalRealNVP(obs_dim, cfg)
    return GaussianMLPPrior(obs_dim, cfg)
