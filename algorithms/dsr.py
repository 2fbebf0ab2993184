"""DSR: dynamical skill refinement with a unified objective (the paper in `shared/seeds/`).

No public code exists. What the paper states (see `shared/reference/algorithms.md`, "DSR"): a
high-level policy picks a skill every H steps; the low level is the decoder plus a residual
action increment; both levels are optimised on policy for the same TA-MDP return, updated together
at each epoch's end, with the TA-MDP discount γ̃ = γ^H; random network distillation (RND) over
(state, skill) pairs weights the increment: the smaller the prediction error, the larger the
weight, through a mapping with two parameters (c, k) that the paper sweeps over k ∈ [−400, −200],
c ∈ [0.2, 0.6].

**Our reconstruction** (each point is a choice the paper leaves open):
1. The shared core of ReSkill (`algorithms.common.hierarchical`): the high level acts in the
   flow prior's base space, z = prior.inverse(n, s); residual input (s, z, a_dec); the same
   networks, PPO settings and epoch size as ReSkill (the paper gives none of its own).
2. TA-MDP transitions (s_t, z_t, R_t = Σ_{j<h} γ^j r_{t+j}, s_{t+h}) with h = H, or fewer for a
   skill cut by the episode's end; GAE(λ) over them with the discount γ^h (γ̃ = γ^H for a whole
   skill). `ta_discount: gamma` is the ablation with γ̃ = γ per skill step; R stays discounted.
3. One value function V^h(s) on the TA-MDP returns; PPO-clip for π^h with its advantage A^h, and
   PPO-clip for the residual with the same A^h (normalised over the epoch's skills) credited to
   every low-level step of the skill, per-step probability ratios. The high level is updated
   first, then the residual, from the same rollout (their parameters are disjoint).
4. RND input [normalised s_t, z] at every low-level step (the skill model's observation
   statistics); error e = mean squared difference of the 16 outputs; the predictor is trained at
   each epoch's end on that epoch's pairs (`rnd_epochs` shuffled passes of minibatches). The
   target's outputs are scaled by `rnd_target_scale` (10) so that an untrained predictor's error
   on a new input is about 1 (measured: see the field), which puts the paper's range of c between
   new and familiar inputs (with torch's default initialisation alone every error is about 0.02,
   far below c, and w would be 1 everywhere from the start).
5. w = 1 / (1 + exp(−k·(e − c))), k < 0 (falls from 1 to 0 as e grows), computed per step with
   the predictor of the moment, during training and at evaluation alike.
6. `rnd_error_scale`: the paper sets (c, k) "using a small number of online experiences" (the
   authors' reply in the seed; their appendix D.4, which we do not have). With the raw error
   (`fixed`), our predictor learns the pairs it has seen within an epoch or two, every error
   falls far below c and w ≈ 1 everywhere, i.e. DirectRefinement (measured: README, "Known
   gaps"). `epoch_mean` (the default) calibrates online instead: e is divided by the predictor's
   mean error on the latest epoch's pairs (after its update on them; 1 before the first update),
   so c is a fixed fraction of the error of the moment and only the better-known pairs of the
   moment are refined (measured mean weight per epoch 0.1-0.3 on SlipperyPush and TableCleanup).

The ablations are configurations of this class, registered by preset (not copies):
`direct_refinement` (refinement "direct": w ≡ 1, no RND) and `no_refinement` (refinement "none":
the frozen skills alone, no residual).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
import torch
from pydantic import Field

from algorithms.base import PositiveFloat, PositiveInt, TrainContext
from algorithms.common.hierarchical import HierarchicalPPO, HierarchicalPPOConfig, WeightFn
from algorithms.common.ppo import normalize
from algorithms.common.rnd import RND, NumpyRND, refinement_weight
from algorithms.registry import register_algorithm


class DSRConfig(HierarchicalPPOConfig):
    """Hyper-parameters of DSR (the on-policy core's defaults are ReSkill's; see the docstring)."""

    refinement: Literal["rnd", "direct", "none"] = "rnd"
    """rnd: w from the RND error (DSR); direct: w ≡ 1 (DirectRefinement); none: no residual
    (NoRefinement, the frozen skills)."""
    ta_discount: Literal["gamma_h", "gamma"] = "gamma_h"
    """The TA-MDP discount per skill: γ^h for a skill of h steps (DSR: γ̃ = γ^H), or γ (ablation)."""
    rnd_c: float = 0.4
    """c, the RND error at which w = ½ (DSR sweeps 0.2 to 0.6; ours: the middle)."""
    rnd_k: Annotated[float, Field(lt=0)] = -300.0
    """k < 0, the mapping's steepness (DSR sweeps −400 to −200; ours: the middle)."""
    rnd_hidden_sizes: Annotated[tuple[PositiveInt, ...], Field(min_length=1)] = (64, 64)
    """Hidden widths of the RND target and predictor, ReLU (ours)."""
    rnd_out_dim: PositiveInt = 16
    """Output size of the RND networks (ours)."""
    rnd_target_scale: PositiveFloat = 10.0
    """Multiplier of the target's outputs (ours): an untrained predictor's error on standard-normal
    inputs is then 0.9 to 1.7 (seeds 0-4), above c, so new pairs start unrefined (with 1: 0.02)."""
    rnd_error_scale: Literal["fixed", "epoch_mean"] = "epoch_mean"
    """epoch_mean: w from the RND error divided by the predictor's mean error on the latest
    epoch's pairs after its update; fixed: from the raw error (ours: see the docstring, point 6)."""
    rnd_lr: PositiveFloat = 1e-3
    """Adam learning rate of the RND predictor (ours)."""
    rnd_epochs: PositiveInt = 1
    """Shuffled passes over each epoch's (s, z) pairs to train the predictor (ours)."""
    rnd_batch_size: PositiveInt = 256
    """Minibatch size of the predictor's training (ours)."""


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
            self.modules["rnd"] = RND(
                self.obs_dim + self.n_z,
                cfg.rnd_hidden_sizes,
                cfg.rnd_out_dim,
                cfg.rnd_target_scale,
            )

    def make_optimizers(self) -> None:
        super().make_optimizers()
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
        """w for (s, z): 1 without RND (direct refinement), else the mapped RND error."""
        if rnd is None:
            return 1.0
        # The scale stays 1 unless `epoch_mean` calibrates it at each update.
        error = rnd.error(self.rnd_input(s, z)) / rnd.error_scale
        return float(refinement_weight(error, self.config.rnd_c, self.config.rnd_k))

    def rnd_input(self, s: np.ndarray, z: np.ndarray) -> np.ndarray:
        """[normalised s, z], one row or a batch."""
        return np.concatenate([self.low.normalize(s), z], -1)

    def ta_transitions(self, data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(R, discount) per skill: R = Σ_{j<h} γ^j r_{t+j} and γ^h (or γ, the ablation)."""
        gamma = self.config.gamma
        offsets = np.arange(len(data["reward"])) - np.repeat(data["start"], data["length"])
        discounted = data["reward"].astype(np.float64) * gamma**offsets
        returns = np.add.reduceat(discounted, data["start"])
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
            rnd = self.modules["rnd"]
            assert isinstance(rnd, RND)
            s = data["residual_input"][:, : self.obs_dim]
            z = np.repeat(data["z"], data["length"], axis=0)  # the skill of every step
            pairs = self.tensor(self.rnd_input(s, z))
            info["rnd_error"] = rnd.fit(
                pairs, self.optimizers["rnd"], cfg.rnd_epochs, cfg.rnd_batch_size, self.rng
            )
            if cfg.rnd_error_scale == "epoch_mean":
                info["rnd_error_scale"] = rnd.calibrate(pairs)
        info["ta_return_mean"] = float(returns.mean())
        ctx.log(info)


register_algorithm("dsr")(DSR)
register_algorithm(
    "direct_refinement",
    preset={"refinement": "direct"},
    summary="DirectRefinement: DSR with the refinement weight fixed at 1 (no RND).",
)(DSR)
register_algorithm(
    "no_refinement",
    preset={"refinement": "none"},
    summary="NoRefinement: DSR with the frozen skills alone (no residual).",
)(DSR)
