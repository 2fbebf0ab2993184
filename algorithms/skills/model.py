"""`SkillModel`: a trained skill VAE + skill prior + config + observation normalisation.

What SPiRL, ReSkill and DSR use at run time; every method takes raw (unnormalised) observations:

    model = SkillModel.load(path)                   # eval mode, on the CPU
    mean, log_std = model.encode(states, actions)   # (B, H, obs), (B, H, act) -> (B, n_z) each
    action = model.decode(obs, z)                   # closed loop: (B, obs), (B, n_z) -> (B, act)
    z = model.prior_sample(obs)                     # z ~ p(z | s)
    z = model.prior_inverse(n, obs)                 # ReSkill: the HL acts in the base space
    inverse = model.numpy_prior_inverse()           # the same in numpy, for acting row by row

Files of `save(folder)`: `skill_config.json` (the resolved `SkillConfig`) and `skill_model.pt`
(weights, normalisation statistics, dimensions).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from algorithms.skills.config import SkillConfig
from algorithms.skills.priors import NumpyInverse, SkillPrior, make_prior
from algorithms.skills.vae import SkillVAE

CONFIG_FILE = "skill_config.json"
WEIGHTS_FILE = "skill_model.pt"


class SkillModel(nn.Module):
    """The skill VAE and prior of one config, with the observation statistics they were fit on."""

    obs_mean: torch.Tensor
    obs_std: torch.Tensor

    def __init__(self, obs_dim: int, act_dim: int, config: SkillConfig) -> None:
        super().__init__()
        self.obs_dim, self.act_dim, self.config = obs_dim, act_dim, config
        self.vae = SkillVAE(obs_dim, act_dim, config)
        self.prior: SkillPrior = make_prior(obs_dim, config)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))

    @property
    def horizon(self) -> int:
        return self.config.horizon

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    @property
    def closed_loop(self) -> bool:
        return self.vae.closed_loop

    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.obs_mean.copy_(mean)
        self.obs_std.copy_(std)

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        """Observations as the networks see them."""
        return (torch.as_tensor(obs, dtype=torch.float32) - self.obs_mean) / self.obs_std

    def encode(self, states: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, log σ) of q(z | segment) for segments (B, H, obs_dim), (B, H, act_dim)."""
        actions = torch.as_tensor(actions, dtype=torch.float32)
        if self.config.action_clip is not None:
            actions = actions.clamp(-self.config.action_clip, self.config.action_clip)
        return self.vae.encoder(self.normalize(states), actions)

    def decode(self, obs: Any, z: torch.Tensor) -> torch.Tensor:
        """The closed-loop decoder's action for observations (..., obs_dim), skills (..., n_z)."""
        if not self.closed_loop:
            raise ValueError("an open-loop skill decoder has no decode(s, z); use decode_sequence")
        return self.vae.decoder(self.normalize(obs), z)

    def decode_sequence(self, z: torch.Tensor, states: Any = None) -> torch.Tensor:
        """All H actions (B, H, act_dim) of skills z: open loop from z alone, or closed loop on
        the given states (B, H, obs_dim) (teacher forcing)."""
        if self.closed_loop:
            if states is None:
                raise ValueError("a closed-loop decoder needs the segment's states")
            return self.vae.decode(self.normalize(states), z)
        return self.vae.decoder(z)

    def prior_sample(self, obs: Any, generator: torch.Generator | None = None) -> torch.Tensor:
        """z ~ p(z | s) for observations (B, obs_dim)."""
        return self.prior.sample(self.normalize(obs), generator)

    def prior_inverse(self, n: torch.Tensor, obs: Any) -> torch.Tensor:
        """z for a base-space point n (B, n_z): ReSkill's high-level action -> skill."""
        return self.prior.inverse(n, self.normalize(obs))

    def numpy_prior_inverse(self) -> NumpyInverse:
        """`prior_inverse` as a numpy function of float32 rows (raw observations), for acting one
        row at a time; a snapshot of the current weights."""
        inverse = self.prior.numpy_inverse()
        mean = self.obs_mean.detach().cpu().numpy().astype(np.float32)
        std = self.obs_std.detach().cpu().numpy().astype(np.float32)

        def numpy_inverse(n: np.ndarray, obs: np.ndarray) -> np.ndarray:
            return inverse(np.asarray(n, dtype=np.float32), (obs - mean) / std)

        return numpy_inverse

    def prior_forward(self, z: torch.Tensor, obs: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """(n, log |det ∂n/∂z|): skill -> base space."""
        return self.prior(z, self.normalize(obs))

    def prior_log_prob(self, z: torch.Tensor, obs: Any) -> torch.Tensor:
        """log p(z | s) per row."""
        return self.prior.log_prob(z, self.normalize(obs))

    # ---- files -------------------------------------------------------------------------------
    def save(self, folder: Path | str) -> None:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / CONFIG_FILE).write_text(
            json.dumps(self.config.model_dump(mode="json"), sort_keys=True, indent=1) + "\n"
        )
        state = {k: v.detach().cpu().clone() for k, v in self.state_dict().items()}
        torch.save(
            {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "state_dict": state},
            folder / WEIGHTS_FILE,
        )

    @classmethod
    def load(cls, folder: Path | str, device: torch.device | str = "cpu") -> SkillModel:
        """A saved model, in eval mode (BatchNorm uses its running statistics)."""
        folder = Path(folder)
        config = SkillConfig.model_validate_json((folder / CONFIG_FILE).read_text())
        saved = torch.load(folder / WEIGHTS_FILE, map_location=device, weights_only=True)
        model = cls(int(saved["obs_dim"]), int(saved["act_dim"]), config)
        model.load_state_dict(saved["state_dict"])
        return model.to(device).eval()


def frozen_closed_loop_model(
    skills: Any, algorithm: str, preset: str, device: torch.device
) -> SkillModel:
    """The skill model the harness passed to `algorithm` (one that runs the closed-loop decoder
    at every step), checked, moved to `device` and frozen (eval mode, no gradients)."""
    if not isinstance(skills, SkillModel):
        raise TypeError(f"{algorithm} needs `skills=` a trained SkillModel (the harness passes it)")
    if not skills.closed_loop:
        raise ValueError(f"{algorithm} needs a closed-loop skill decoder (e.g. preset {preset!r})")
    return skills.to(device).eval().requires_grad_(False)
