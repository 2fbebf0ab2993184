"""The skill VAE over H-step segments (SPiRL, ReSkill).

- `SkillEncoder`: an LSTM over the segment (actions, or [s_t, a_t] pairs); its final hidden state
  goes through an optional MLP head to (μ, log σ) of q(z | segment).
- `ClosedLoopDecoder`: an MLP (s_t, z) -> a_t, run at every step of the skill (ReSkill, SPiRL v2).
- `OpenLoopDecoder`: an LSTM fed z at every step, giving a_1..a_H without looking at the states
  (SPiRL v1).
- `SkillVAE.loss`: reconstruction (MSE or unit-variance Gaussian NLL) + β·KL(q ‖ N(0, I)), the
  NLL and the KL summed or averaged over their entries (`loss_reduction`).

Shapes: states (B, H, obs_dim), actions (B, H, act_dim), z (B, n_z). Observations are expected
already normalised (`SkillModel` does it).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from algorithms.common.networks import mlp
from algorithms.skills.config import SkillConfig
from algorithms.skills.mlp import HIDDEN_ACTIVATIONS, skill_mlp


class SkillEncoder(nn.Module):
    """q(z | segment): LSTM over the steps, final hidden state -> [MLP head] -> (μ, log σ)."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.use_states = cfg.encoder_input == "state_actions"
        in_dim = act_dim + (obs_dim if self.use_states else 0)
        self.lstm = nn.LSTM(in_dim, cfg.encoder_hidden, cfg.encoder_layers, batch_first=True)
        # Always the plain builder: SPiRL's encoder ends in a torch-initialised nn.Linear.
        self.head = mlp(
            cfg.encoder_hidden,
            cfg.encoder_head,
            2 * cfg.latent_dim,
            HIDDEN_ACTIVATIONS[cfg.activation],
            batch_norm=cfg.batch_norm,
        )

    def forward(
        self, states: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, log σ), each (B, n_z)."""
        x = torch.cat([states, actions], dim=-1) if self.use_states else actions
        _, (h, _) = self.lstm(x)
        mean, log_std = self.head(h[-1]).chunk(2, dim=-1)
        return mean, log_std.clamp(-10.0, 2.0)


class ClosedLoopDecoder(nn.Module):
    """π_dec(a_t | s_t, z): an MLP over [s_t, z]."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.net = skill_mlp(
            cfg,
            obs_dim + cfg.latent_dim,
            cfg.decoder_hidden,
            act_dim,
            nn.Tanh if cfg.decoder_output == "tanh" else None,
            batch_norm=cfg.batch_norm,
        )

    def forward(self, states: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Actions for states (..., obs_dim) and latents (..., n_z) with the same leading shape."""
        lead = states.shape[:-1]
        x = torch.cat([states, z], dim=-1).reshape(-1, states.shape[-1] + z.shape[-1])
        return self.net(x).reshape(*lead, -1)


class OpenLoopDecoder(nn.Module):
    """a_1..a_H from z alone: an LSTM fed z at every step, then a linear map (SPiRL v1)."""

    def __init__(self, act_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.horizon = cfg.horizon
        self.lstm = nn.LSTM(cfg.latent_dim, cfg.decoder_hidden[0], batch_first=True)
        self.out = nn.Linear(cfg.decoder_hidden[0], act_dim)
        self.tanh = cfg.decoder_output == "tanh"

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """(B, H, act_dim) actions of the skill z (B, n_z)."""
        hidden, _ = self.lstm(z.unsqueeze(1).expand(-1, self.horizon, -1))
        actions = self.out(hidden)
        return torch.tanh(actions) if self.tanh else actions


@dataclass
class VAELoss:
    """One minibatch's loss and its parts (all scalars)."""

    total: torch.Tensor
    reconstruction: torch.Tensor
    """The configured reconstruction term (MSE or Gaussian NLL)."""
    mse: torch.Tensor
    """Mean squared error per action entry (the comparable reconstruction error)."""
    kl: torch.Tensor
    """KL(q ‖ N(0, I)) per segment, summed over latent dims, averaged over the batch, whatever the
    loss uses (`loss_reduction: mean` divides it by n_z, `kl_reduction: batch_sum` sums the
    batch)."""


class SkillVAE(nn.Module):
    """Encoder + decoder over H-step segments."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: SkillConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = SkillEncoder(obs_dim, act_dim, cfg)
        self.closed_loop = cfg.decoder == "closed_loop"
        self.decoder: nn.Module = (
            ClosedLoopDecoder(obs_dim, act_dim, cfg)
            if self.closed_loop
            else OpenLoopDecoder(act_dim, cfg)
        )

    def decode(self, states: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Reconstructed actions (B, H, act_dim) of a segment's states (B, H, obs_dim) (teacher
        forcing: the closed-loop decoder reads the recorded states)."""
        if self.closed_loop:
            return self.decoder(states, z.unsqueeze(1).expand(-1, states.shape[1], -1))
        return self.decoder(z)

    def loss(
        self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[VAELoss, torch.Tensor]:
        """The loss of a minibatch and the posterior sample z (B, n_z) it decoded."""
        mean, log_std = self.encoder(states, actions)
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
        z = mean + log_std.exp() * noise
        recon = self.decode(states, z)
        sq = (recon - actions).pow(2)
        mse = sq.mean()
        per_segment = gaussian_kl(mean, log_std)
        kl = per_segment.mean()
        # the reduction over a segment's entries: H·A actions, n_z latent dims
        if self.cfg.loss_reduction == "mean":
            rec_per_segment, kl_per_segment = sq.mean(dim=(1, 2)), per_segment / mean.shape[-1]
        else:
            rec_per_segment, kl_per_segment = sq.sum(dim=(1, 2)), per_segment
        # gaussian_nll: the unit-variance Gaussian NLL without its constant
        rec = mse if self.cfg.reconstruction_loss == "mse" else 0.5 * rec_per_segment.mean()
        batch_sum = self.cfg.kl_reduction == "batch_sum"
        kl_term = kl_per_segment.sum() if batch_sum else kl_per_segment.mean()
        return VAELoss(rec + self.cfg.beta * kl_term, rec, mse, kl), z


def gaussian_kl(mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, σ²) ‖ N(0, I)) per row, summed over the last dim."""
    return 0.5 * (mean.pow(2) + (2 * log_std).exp() - 1.0 - 2 * log_std).sum(dim=-1)
