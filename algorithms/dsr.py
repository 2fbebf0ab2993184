"""DSR: dynamical skill refinement with a unified objective (ICLR 2025 submission "DSR:
Reinforcement Learning with Dynamical Skill Refinement"; we have its OpenReview discussion, not
the paper's full text).

No public code exists. What the discussion states: a high-level policy picks a skill every H
steps; the low level is the decoder plus a residual action increment; both levels are optimised on
policy for the same TA-MDP return, updated together at each epoch's end, with the TA-MDP discount
γ̃ = γ^H, which gives γ̃·V^h(s) ≤ V(s) (their Theorem 3); random network distillation (RND) over
(state, skill) pairs weights the increment: the smaller the prediction error, the larger the
weight, through a mapping whose parameters "only ... require special tuning" and are set "using a
small number of online experiences" (the authors' reply; their appendix D.4, which we do not
have). The ranges k ∈ [−400, −200], c ∈ [0.2, 0.6] of its Fig. 9 come from a third-party summary
of the paper, not from the discussion: unconfirmed.

**Our reconstruction** (each point is a choice the paper leaves open):
1. The shared core of ReSkill (`algorithms.hierarchical`): the high level acts in the
   flow prior's base space, z = prior.inverse(n, s); residual input (s, z, a_dec); the same
   networks, PPO settings and epoch size as ReSkill (the paper gives none of its own).
2. TA-MDP transitions (s_t, z_t, R_t, s_{t+h}) with h = H, or fewer for a skill cut by the
   episode's end; GAE(λ) over them with the discount γ^h (γ̃ = γ^H for a whole skill). R_t is the
   prior works' skill reward, the undiscounted sum R_t = Σ_{j<h} r_{t+j} (SPiRL, ReSkill;
   `ta_reward: sum`, the default): the authors say γ^H ≈ γ "is why those works are also
   effective", i.e. only the discount is new, and with this R their Theorem 3 is the non-trivial
   bound (with nonnegative rewards γ^H·Σ_j r_{t+j} ≤ Σ_j γ^j r_{t+j}; with the discounted R below,
   V^h = V for whole skills). `ta_reward: discounted` is R_t = Σ_{j<h} γ^j r_{t+j}.
   `ta_discount: gamma` is the ablation with γ̃ = γ per skill step: with the default R it is the
   prior works' TA-MDP exactly (ReSkill's high level here).
3. One value function V^h(s) on the TA-MDP returns; PPO-clip for π^h with its advantage A^h, and
   PPO-clip for the residual with the same A^h (normalised over the epoch's skills) credited to
   every low-level step of the skill, per-step probability ratios. The high level is updated
   first, then the residual, from the same rollout (their parameters are disjoint).
4. RND input [s, z] at every low-level step, s normalised as RND does it (Burda et al.): by a
   running mean and variance of the RND's own inputs, clipped to ±5 (`rnd_input_norm: running`,
   the default; mean 0 and variance 1 until the first update). z is not normalised: it is on the
   VAE prior's scale already, and a running scale of z would magnify the differences between
   skills as the high level's choices narrow. The statistics are updated at each epoch's end from
   that epoch's pairs, before the predictor's update, so acting always uses a fixed snapshot.
   (`rnd_input_norm: skill_model`: s normalised by the skill model's statistics instead, which
   are the identity under the presets' `normalize_obs: false`, so the raw observation.)
   Error e = mean squared difference of the 16 outputs; the predictor is trained at each epoch's
   end on that epoch's pairs (`rnd_epochs` shuffled passes of minibatches). The target's outputs
   are scaled by `rnd_target_scale` (10) so that an untrained predictor's error on a new
   standard-normal input is about 1 (measured: see the field); with torch's default
   initialisation alone every error is about 0.02.
5. w = 1 / (1 + exp(−k·(e − c))), k < 0 (falls from 1 to 0 as e grows), computed per step with
   the predictor of the moment, during training and at evaluation alike.
6. `rnd_error_scale` sets what e is measured against. `first_epoch` (the default, our reading of
   "using a small number of online experiences", then kept): after the first epoch's predictor
   update, e is divided by the predictor's mean error on that epoch's pairs, once; before it the
   scale is 1, and it never changes again (whether it was set is part of the state). As the
   predictor keeps learning, the errors of familiar pairs fall below that fixed reference and
   their w rises toward 1: refinement spreads over the pairs as they become familiar (not yet
   measured on the full tasks). `epoch_mean` recalibrates after every update (e over the latest
   epoch's mean error, so c stays a fixed fraction of the error of the moment; measured mean
   weight per epoch 0.1-0.3 on SlipperyPush and TableCleanup); `fixed` uses the raw error, which
   our predictor drives far below c within an epoch or two, so that w ≈ 1 everywhere, i.e.
   DirectRefinement (measured: `docs/known-gaps.md`).
7. DirectRefinement, "directly refining skills embedded in a shared parametric low-level policy"
   (a summary of the paper; not in the discussion), has two readings, both registered:
   `direct_refinement` (refinement "direct"), the residual at w ≡ 1; and
   `direct_refinement_decoder` (refinement "decoder"), fine-tuning the decoder itself: the low
   level is a Gaussian whose mean is a trainable copy of the decoder, initialised from the
   frozen decoder's weights (BatchNorm kept in eval mode, its running statistics frozen), the
   action a = decoder'(s, z) + σ·ε, trained with the same PPO-clip and per-step credited A^h as
   the residual. It reuses the residual's path: its mean network outputs decoder'(s, z) −
   decoder(s, z), so that a_dec + 1·increment is the copy's action, and it starts at exactly the
   frozen decoder's actions.

The ablations are configurations of this class, registered by preset (not copies; the entries:
`algorithms.builtin`, the config: `algorithms.configs.DSRConfig`):
`direct_refinement` and `direct_refinement_decoder` (point 7; no RND), and `no_refinement`
(refinement "none": the frozen skills alone, no residual).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from algorithms.base import TrainContext
from algorithms.common.numpy_mlp import NumpyMLP
from algorithms.common.ppo import GaussianPolicy, normalize
from algorithms.common.rnd import RND, NumpyRND, refinement_weight
from algorithms.configs import DSRConfig
from algorithms.hierarchical import HierarchicalPPO, WeightFn
from algorithms.skills.vae import ClosedLoopDecoder


class DecoderIncrement(nn.Module):
    """The mean network of the decoder refinement (point 7): for x = [s, z, a_dec],
    decoder'(s̄, z) − decoder(s̄, z), s̄ the observation as the skill model normalises it, decoder'
    a trainable copy of the skill decoder's MLP and decoder a frozen copy. Both start equal, so the
    increment starts at exactly 0. Their BatchNorm layers stay in eval mode (running statistics
    frozen) whatever `train()` is asked."""

    obs_mean: torch.Tensor
    obs_std: torch.Tensor

    def __init__(
        self, decoder: nn.Sequential, obs_mean: torch.Tensor, obs_std: torch.Tensor, n_z: int
    ) -> None:
        super().__init__()
        self.trainable = copy.deepcopy(decoder).requires_grad_(True)
        self.frozen = copy.deepcopy(decoder).requires_grad_(False)
        self.register_buffer("obs_mean", obs_mean.detach().clone().float())
        self.register_buffer("obs_std", obs_std.detach().clone().float())
        self.obs_dim, self.n_z = len(obs_mean), n_z
        self.train(self.training)

    def train(self, mode: bool = True) -> DecoderIncrement:
        super().train(mode)
        self.trainable.eval()
        self.frozen.eval()
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = (x[..., : self.obs_dim] - self.obs_mean) / self.obs_std
        decoder_input = torch.cat([s, x[..., self.obs_dim : self.obs_dim + self.n_z]], -1)
        return self.trainable(decoder_input) - self.frozen(decoder_input)

    def numpy_copy(self) -> NumpyDecoderIncrement:
        """The numpy copy that acting uses (a snapshot)."""
        return NumpyDecoderIncrement(self)


class NumpyDecoderIncrement:
    """`DecoderIncrement` in numpy: decoder'(s̄, z) − a_dec, with a_dec read from x. The frozen
    decoder's numpy copy (`LowLevel.decode`) computed that a_dec from the same s̄ and z with the
    same weights, so it equals the frozen copy's output bit for bit, one decoder pass fewer."""

    def __init__(self, module: DecoderIncrement) -> None:
        self.decoder = NumpyMLP.from_torch(module.trainable)
        self.obs_mean = module.obs_mean.cpu().numpy().astype(np.float32)
        self.obs_std = module.obs_std.cpu().numpy().astype(np.float32)
        self.obs_dim, self.z_end = module.obs_dim, module.obs_dim + module.n_z

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        s = (x[..., : self.obs_dim] - self.obs_mean) / self.obs_std
        decoder_input = np.concatenate([s, x[..., self.obs_dim : self.z_end]], -1)
        return self.decoder(decoder_input) - x[..., self.z_end :]


class DecoderRefinementPolicy(GaussianPolicy):
    """π^l(a_res | s, z, a_dec) = N(`DecoderIncrement`(s, z), σ), σ as the residual's: the decoder
    refinement in the residual's place (executed a = a_dec + a_res = decoder'(s, z) + σ·ε)."""

    def __init__(
        self,
        in_dim: int,
        act_dim: int,
        increment: DecoderIncrement,
        init_log_std: float,
        std_bounds: tuple[float, float],
    ) -> None:
        super().__init__(in_dim, act_dim, (), init_log_std, std_bounds)
        # In place of GaussianPolicy's MLP (built above as a placeholder linear map; its methods
        # only call mean_net, which GaussianPolicy annotates as an nn.Sequential).
        self.mean_net = increment  # type: ignore[assignment]


class DSR(HierarchicalPPO):
    """DSR: one TA-MDP objective (γ̃ = γ^H) for both levels; RND-weighted residual refinement."""

    config_class = DSRConfig
    config: DSRConfig

    @property
    def has_residual(self) -> bool:
        return self.config.refinement != "none"

    def build_networks(self) -> None:
        super().build_networks()
        cfg = self.config
        if cfg.refinement == "rnd":
            running = cfg.rnd_input_norm == "running"
            self.modules["rnd"] = RND(
                self.obs_dim + self.n_z,
                cfg.rnd_hidden_sizes,
                cfg.rnd_out_dim,
                cfg.rnd_target_scale,
                norm_dim=self.obs_dim if running else 0,
                clip=cfg.rnd_input_clip,
            )

    def make_residual(self) -> GaussianPolicy:
        cfg = self.config
        if cfg.refinement != "decoder":
            return super().make_residual()
        decoder = self.skill_model.vae.decoder
        assert isinstance(decoder, ClosedLoopDecoder)
        increment = DecoderIncrement(
            decoder.net, self.skill_model.obs_mean, self.skill_model.obs_std, self.n_z
        )
        return DecoderRefinementPolicy(
            self.residual_in_dim, self.act_dim, increment, cfg.init_log_std, cfg.std_bounds
        )

    def make_optimizers(self) -> None:
        super().make_optimizers()
        residual = self.residual
        if isinstance(residual, DecoderRefinementPolicy):  # the frozen copy stays out of Adam
            trainable = [p for p in residual.parameters() if p.requires_grad]
            self.optimizers["residual"] = torch.optim.Adam(trainable, lr=self.config.pi_lr)
        rnd = self.modules.get("rnd")
        if isinstance(rnd, RND):  # only the predictor learns, at its own rate
            self.optimizers["rnd"] = torch.optim.Adam(
                rnd.predictor.parameters(), lr=self.config.rnd_lr
            )

    def refresh_numpy_copies(self) -> None:
        super().refresh_numpy_copies()
        rnd = self.modules.get("rnd")
        self.rnd_copy = NumpyRND(rnd) if isinstance(rnd, RND) else None

    def residual_weight(self, s: np.ndarray, z: np.ndarray, skill_start: int) -> float:
        return self._weight(self.rnd_copy, s, z)

    def eval_weight(self) -> WeightFn:
        rnd_copy = self.rnd_copy  # a snapshot: updates build a new one
        return lambda s, z: self._weight(rnd_copy, s, z)

    def _weight(self, rnd: NumpyRND | None, s: np.ndarray, z: np.ndarray) -> float:
        """w for (s, z): 1 without RND (both direct refinements), else the mapped RND error."""
        if rnd is None:
            return 1.0
        # The scale is 1 until calibrated (`rnd_error_scale`; always under `fixed`).
        error = rnd.error(self.rnd_input(s, z)) / rnd.error_scale
        return float(refinement_weight(error, self.config.rnd_c, self.config.rnd_k))

    def rnd_input(self, s: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The RND's input before its own normalisation, one row or a batch: [s, z] (the RND
        whitens s), or [s normalised by the skill model, z] (`rnd_input_norm: skill_model`)."""
        if self.config.rnd_input_norm == "skill_model":
            s = self.low.normalize(s)
        return np.concatenate([s, z], -1)

    def ta_transitions(self, data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(R, discount) per skill: R = Σ_{j<h} r_{t+j} (or Σ_{j<h} γ^j r_{t+j} under
        `ta_reward: discounted`) and γ^h (or γ, the ablation)."""
        gamma = self.config.gamma
        rewards = data["reward"].astype(np.float64)
        if self.config.ta_reward == "discounted":
            offsets = np.arange(len(rewards)) - np.repeat(data["start"], data["length"])
            rewards = rewards * gamma**offsets
        returns = np.add.reduceat(rewards, data["start"])
        if self.config.ta_discount == "gamma_h":
            discounts = gamma ** data["length"].astype(np.float64)
        else:
            discounts = np.full(len(returns), gamma)
        return returns, discounts

    def update(self, ctx: TrainContext) -> None:
        cfg, data = self.config, self.rollout.arrays()
        returns, discounts = self.ta_transitions(data)
        adv, ret = self.high_level_advantages(data, returns, discounts)
        advantage = normalize(self.tensor(adv))
        info: dict[str, float] = {"epoch": self.epochs_done + 1}
        info.update(self.update_high_level(data, advantage, ret))
        if self.residual is not None:
            # The same skill-level advantage for every low-level step of the skill.
            lengths = torch.as_tensor(data["length"], device=self.device)
            info.update(self.update_residual(data, torch.repeat_interleave(advantage, lengths)))
        if cfg.refinement == "rnd":
            self.update_rnd(data, info)
        info["ta_return_mean"] = float(returns.mean())
        ctx.log(info)

    def update_rnd(self, data: dict[str, np.ndarray], info: dict[str, float]) -> None:
        """The epoch's RND update: input statistics, then the predictor, then (per
        `rnd_error_scale`) the error scale, all from this epoch's (s, z) pairs."""
        cfg, rnd = self.config, self.modules["rnd"]
        assert isinstance(rnd, RND)
        s = data["residual_input"][:, : self.obs_dim]
        z = np.repeat(data["z"], data["length"], axis=0)  # the skill of every step
        rnd.update_input_stats(self.tensor(s))  # a no-op unless `rnd_input_norm: running`
        pairs = self.tensor(self.rnd_input(s, z))
        info["rnd_error"] = rnd.fit(
            pairs, self.optimizers["rnd"], cfg.rnd_epochs, cfg.rnd_batch_size, self.rng
        )
        first = cfg.rnd_error_scale == "first_epoch" and not bool(rnd.calibrated)
        if first or cfg.rnd_error_scale == "epoch_mean":
            rnd.calibrate(pairs)
        info["rnd_error_scale"] = float(rnd.error_scale)
