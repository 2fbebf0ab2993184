"""The skill model's typed config and the presets that reproduce SPiRL's and ReSkill's settings.

Sources (`docs/fidelity.md` has the table): SPiRL is clvrai/spirl `spirl/models/skill_prior_mdl.py`,
`closed_loop_spirl_mdl.py`, `spirl/train.py` and `spirl/configs/skill_prior_learning/`; ReSkill is
krishanrana/reskill `reskill/models/skill_vae.py`, `rnvp.py`, `data/skill_dataloader.py`,
`train_skill_modules.py` and `configs/skill_mdl/config.yaml`. Every value set by a preset carries
a comment naming its source; where we chose something the papers do not specify, the comment says
"ours".

    config = resolve_skill_config("reskill", {"epochs": 20})   # preset < overrides, validated
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from algorithms.base import AlgorithmConfig, PositiveFloat, PositiveInt

NonNegativeFloat = Annotated[float, Field(ge=0)]


class SkillConfig(AlgorithmConfig):
    """Everything that determines a skill model, given its dataset (the artifact's content key)."""

    # ---- data ------------------------------------------------------------------------------
    dataset_episodes: PositiveInt = 40_000
    """Episodes of the family's demonstration dataset to train on (ReSkill's README: 40,000)."""
    dataset_seed: int = 0
    """Seed of the demonstration dataset (selects the dataset artifact)."""
    horizon: PositiveInt = 10
    """H: steps per skill segment (SPiRL and ReSkill: 10)."""
    segment_stride: PositiveInt = 1
    """Step between the starts of consecutive H-step windows of an episode (ours: every window)."""
    validation_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.1
    """Fraction of episodes held out for validation (split by episode, seeded; ours)."""
    validation_segments: PositiveInt = 20_000
    """At most this many held-out segments (a fixed seeded subset) are scored each epoch."""
    epoch_samples: Literal["window_per_episode", "all_windows"] = "window_per_episode"
    """What one epoch is: one random H-step window of every training episode (SPiRL's and
    ReSkill's datasets have one item per episode, cropped at random), or every window once (ours;
    about episode length / stride times as many iterations per epoch)."""
    crop_excluded_windows: Annotated[int, Field(ge=0)] = 0
    """The random window of `window_per_episode` never starts at an episode's last this-many
    window starts (ours: 0, every window; ReSkill: 2, its crop draws the start from
    randint(0, len - H - 1), whose exclusive end leaves out the starts len - H - 1 and len - H)."""
    episode_draw: Literal["each_once", "with_replacement"] = "each_once"
    """Which episodes give an epoch's windows under `window_per_episode`: each training episode
    once, in a shuffled order (ours, SPiRL), or as many episodes drawn uniformly with replacement
    (ReSkill: its dataset's item ignores the index and draws a random episode)."""
    epoch_cycles: PositiveInt = 1
    """Passes over the training episodes per epoch (SPiRL's `epoch_cycles_train`: 10 on block
    stacking; ReSkill: 1). Each pass draws new windows; epochs x cycles is the training length."""
    min_iterations: PositiveInt | None = None
    """Train at least this many minibatches, raising the passes per epoch above `epoch_cycles`
    to the fewest that reach it (`passes_per_epoch`; ours: a dataset smaller than the block
    data's 40,000 episodes then trains as long as the block models, ~56,000). None: no minimum."""
    normalize_obs: bool = False
    """Standardise observations with the training split's mean and std (ours; the stats are saved
    in the model and applied inside `SkillModel`). SPiRL and ReSkill feed raw observations; on the
    block data, standardising makes the decoder copy the previous action from the (×dt, tiny)
    velocity entries, and its closed-loop replays fail (`scripts/skills_block_check.py`)."""
    action_clip: PositiveFloat | None = 1.0
    """Clip dataset actions to ±this before training (ours: the env clips to [-1, 1], so the clipped
    action is the executed one; the demonstrations store unclipped controller outputs). None keeps
    them as stored."""

    # ---- VAE ---------------------------------------------------------------------------------
    latent_dim: PositiveInt = 4
    """n_z, the skill latent size (SPiRL: 10, ReSkill: 4)."""
    encoder_input: Literal["actions", "state_actions"] = "state_actions"
    """What the LSTM encoder reads per step: the actions alone (SPiRL v1) or [s_t, a_t]."""
    encoder_hidden: PositiveInt = 128
    """LSTM hidden size of the encoder (SPiRL and ReSkill: 128)."""
    encoder_layers: PositiveInt = 1
    """LSTM layers of the encoder (ReSkill: 1)."""
    encoder_head: list[PositiveInt] = Field(default_factory=lambda: [64, 32])
    """Hidden sizes of the MLP between the LSTM's final hidden state and (μ, log σ); empty: a
    linear map (ReSkill: 64, 32; SPiRL: linear)."""
    decoder: Literal["closed_loop", "open_loop"] = "closed_loop"
    """closed_loop: an MLP (s_t, z) -> a_t; open_loop: an LSTM z -> a_1..a_H (SPiRL v1)."""
    decoder_hidden: list[PositiveInt] = Field(default_factory=lambda: [64, 32])
    """Hidden sizes of the closed-loop decoder MLP, or [LSTM hidden] of the open-loop decoder."""
    batch_norm: bool = True
    """BatchNorm after each hidden layer of the encoder head and the closed-loop decoder."""
    batch_norm_stats: Literal["running", "recomputed"] = "running"
    """The BatchNorm statistics the saved model uses: the running averages training leaves
    (momentum 0.1; SPiRL and ReSkill), or recomputed after training as the plain average over
    `batch_norm_recompute_batches` training minibatches of the final weights (ours; see
    `algorithms.skills.training.recompute_batch_norm_statistics` for the measured reason)."""
    batch_norm_recompute_batches: PositiveInt = 200
    """Training minibatches averaged when `batch_norm_stats: recomputed` (ours)."""
    activation: Literal["leaky_relu", "relu"] = "leaky_relu"
    """Hidden activation of the MLPs (ReSkill: LeakyReLU; its slope is `network_style`'s)."""
    network_style: Literal["reskill", "spirl"] = "reskill"
    """Layout of the closed-loop decoder and the Gaussian prior MLPs (`algorithms.skills.mlp`):
    reskill: BatchNorm after every hidden layer, LeakyReLU 0.01, torch's init (ReSkill); spirl:
    SPiRL's `BaseProcessingNet`: no BatchNorm on the input layer and the head, no bias before a
    BatchNorm, LeakyReLU 0.2, Xavier-normal weights and zero biases."""
    decoder_output: Literal["linear", "tanh"] = "tanh"
    """The decoder's output layer (ReSkill: Tanh; SPiRL: linear)."""
    reconstruction_loss: Literal["mse", "gaussian_nll"] = "mse"
    """mse: mean squared error over all action entries (ReSkill); gaussian_nll: unit-variance
    Gaussian NLL, 0.5·squared error reduced over the segment by `loss_reduction` (SPiRL)."""
    loss_reduction: Literal["sum", "mean"] = "sum"
    """How the Gaussian NLL and the KL reduce over a segment's entries: sum (the NLL over H·A, the
    KL over n_z; ReSkill's KL) or mean (SPiRL's `Loss`: error.mean() of per-entry terms); mse is
    always the entries' mean (ReSkill's MSELoss)."""
    beta: NonNegativeFloat = 1e-8
    """Weight of KL(q(z|segment) ‖ N(0, I)), in `loss_reduction`'s units (ReSkill: 1e-8)."""
    kl_reduction: Literal["batch_mean", "batch_sum"] = "batch_mean"
    """How the minibatch's per-segment KLs enter the loss: their mean (SPiRL, ours) or their sum
    (ReSkill's `vae_loss`: β times the KL summed over the batch, i.e. β·batch_size per segment)."""

    # ---- prior -------------------------------------------------------------------------------
    prior: Literal["gaussian_mlp", "flow"] = "flow"
    """gaussian_mlp: SPiRL's MLP p(z|s_1) = N(μ(s), σ(s)); flow: ReSkill's conditional Real-NVP."""
    prior_batch_norm: bool = False
    """BatchNorm after each hidden layer of the Gaussian MLP prior (SPiRL: its MLPs use batch
    normalisation; the flow never has it)."""
    prior_hidden: PositiveInt = 128
    """Width of the Gaussian MLP prior's hidden layers (SPiRL: 128)."""
    prior_layers: PositiveInt = 6
    """Hidden layers of the Gaussian MLP prior (SPiRL: 6)."""
    flow_couplings: PositiveInt = 4
    """Affine coupling layers of the flow, with alternating masks (ReSkill: 4)."""
    flow_hidden: PositiveInt = 512
    """Hidden width of each coupling's conditioner network (ReSkill: 512)."""
    flow_coupling: Literal["reskill", "shared_net"] = "reskill"
    """reskill: ReSkill's coupling (half split of z, halves flipped every other layer, separate
    LeakyReLU scale and shift nets, the scale net ending in tanh so log-scale is within ±1 per
    coupling, default init); shared_net (ours, the earlier default): one ReLU net gives both,
    log-scale 3·tanh(raw/3) (±3), parity masks, zero-initialised last layer."""

    # ---- optimisation ------------------------------------------------------------------------
    optimizer: Literal["adam", "radam"] = "adam"
    """Optimiser of the VAE and of the prior (SPiRL: RAdam, ReSkill: Adam)."""
    lr: PositiveFloat = 1e-4
    """Learning rate of the VAE (SPiRL: 1e-3, ReSkill: 1e-4)."""
    lr_schedule: Literal["constant", "cosine"] = "constant"
    """The VAE's learning rate: constant (SPiRL, ReSkill), or cosine: from `lr` to 0 over the
    run's iterations, stepped every iteration (ours)."""
    prior_lr: PositiveFloat = 1e-3
    """Learning rate of the prior (SPiRL: the same 1e-3 as the VAE, ReSkill: 1e-3)."""
    prior_lr_decay: Annotated[float, Field(gt=0, le=1)] = 0.999
    """Factor of the prior's ExponentialLR, applied every `prior_lr_decay_every` iterations
    (ReSkill: 0.999; 1 disables it, as SPiRL)."""
    prior_lr_decay_every: PositiveInt = 500
    """Iterations between the prior's learning-rate decays (ReSkill: 500)."""
    prior_lr_decay_clock: Literal["iterations", "batch_index"] = "iterations"
    """What `prior_lr_decay_every` counts: the run's iterations (ours), or the batch index within
    the epoch (ReSkill: it steps after batch i when i % 500 == 0, i restarting every epoch; with
    fewer than 500 batches per epoch that is once per epoch, after its first batch)."""
    batch_size: Annotated[int, Field(gt=1)] = 128
    """Segments per minibatch (SPiRL and ReSkill: 128)."""
    epochs: PositiveInt = 200
    """Passes over the training segments (SPiRL and ReSkill: 200)."""
    seed: int = 0
    """Seed of the network init, the split, the batch order and the reparameterisation noise."""

    @model_validator(mode="after")
    def _check(self) -> SkillConfig:
        if self.decoder == "open_loop" and len(self.decoder_hidden) != 1:
            raise ValueError("decoder 'open_loop' takes one decoder_hidden size (its LSTM's)")
        if self.prior == "flow" and self.latent_dim < 2:
            raise ValueError("the flow prior needs latent_dim >= 2 (its couplings split z)")
        return self


PRESETS: dict[str, dict[str, Any]] = {
    # SPiRL's closed-loop skill model (clvrai/spirl `closed_loop_spirl_mdl.py`, the v2 that SPiRL's
    # later experiments use), with the loss weight of its state-based closed-loop config (kitchen
    # `hierarchical_cl`) and the epoch cycles of its block-stacking one.
    "spirl": {
        "horizon": 10,  # SPiRL: H = 10
        "epoch_samples": "window_per_episode",  # SPiRL: an epoch = the trajectories, each cropped
        "normalize_obs": False,  # SPiRL: raw states (its data loader has no normalisation)
        "latent_dim": 10,  # SPiRL: nz_vae 10
        "encoder_input": "state_actions",  # closed-loop SPiRL encodes [a_t, s_t]
        "encoder_hidden": 128,  # SPiRL: LSTM hidden 128
        "encoder_layers": 1,
        "encoder_head": [],  # SPiRL: the LSTM's last step maps linearly to (μ, log σ)
        "decoder": "closed_loop",
        # SPiRL: Predictor(mid_size=nz_mid_prior 128, n_processing_layers 5): the input layer and
        # 5 processing layers, 6 hidden layers of 128, then the head
        "decoder_hidden": [128] * 6,
        "batch_norm": True,  # SPiRL: `normalization: batch` is the models' default builder
        "activation": "leaky_relu",  # SPiRL: LeakyReLU(0.2) in its MLP blocks
        "network_style": "spirl",  # SPiRL: BaseProcessingNet's BatchNorm, bias and Xavier init
        "decoder_output": "linear",  # SPiRL: a linear Gaussian mean
        "reconstruction_loss": "gaussian_nll",  # SPiRL: Gaussian NLL = 0.5·MSE + const
        "loss_reduction": "mean",  # SPiRL: both losses average their per-entry terms
        # SPiRL's state-based closed-loop config, kitchen `hierarchical_cl`: kl_div_weight 5e-4
        # (image-based block stacking `hierarchical_cl`: 1e-4); in our earlier sum units, 2e-3
        "beta": 5e-4,
        "prior": "gaussian_mlp",  # SPiRL: MLP p(z | s_1), NLL of the detached posterior sample
        "prior_batch_norm": True,  # SPiRL: the prior net is built with the same BN builder
        # SPiRL: Predictor(mid_size=nz_mid_prior 128, num_layers=num_prior_net_layers 6): the
        # input layer and 6 processing layers, 7 hidden layers of 128
        "prior_hidden": 128,
        "prior_layers": 7,
        "optimizer": "radam",  # SPiRL: RAdam
        "lr": 1e-3,  # SPiRL: lr 1e-3 (VAE and prior together)
        "prior_lr": 1e-3,
        "prior_lr_decay": 1.0,  # SPiRL: no schedule
        "batch_size": 128,  # SPiRL: batch 128
        "epochs": 200,  # SPiRL: train.py num_epochs 200
        # SPiRL block stacking: epoch_cycles_train 10 (10 passes per epoch, 2,000 in all). At the
        # reference's 40,000 episodes that is ~625,000 iterations, ~5.5 h here at the
        # ~31 iterations/s measured on 2 threads; suites that cannot afford it set epoch_cycles: 1.
        "epoch_cycles": 10,
        # Deviation (ours): SPiRL keeps BatchNorm's running averages; on the block data they make
        # the eval-mode decoder reconstruct held-out segments 30x worse than its batch statistics
        # do (MSE 0.052 vs 0.0016) and replay 14/182 demonstrations; recomputed after training
        # they match (docs/fidelity.md).
        "batch_norm_stats": "recomputed",
    },
    # ReSkill's skill model (krishanrana/reskill `reskill/models/skill_vae.py`, `rnvp.py`).
    "reskill": {
        "horizon": 10,  # ReSkill: sub-sequences of 10 steps
        "epoch_samples": "window_per_episode",  # ReSkill: SkillsDataset len = episodes, random crop
        "crop_excluded_windows": 2,  # ReSkill: randint(0, len - H - 1) (skill_dataloader.py)
        "episode_draw": "with_replacement",  # ReSkill: np.random.choice over the episodes
        "validation_fraction": 0.01,  # ReSkill: SPLIT train 0.99, val 0.01
        "normalize_obs": False,  # ReSkill: raw observations (skill_dataloader applies none)
        "latent_dim": 4,  # ReSkill: n_z 4
        "encoder_input": "state_actions",  # ReSkill: LSTM over (s, a)
        "encoder_hidden": 128,  # ReSkill: LSTM hidden 128, 1 layer
        "encoder_layers": 1,
        "encoder_head": [64, 32],  # ReSkill: final hidden -> MLP 64 -> 32 -> (μ, log σ²)
        "decoder": "closed_loop",  # ReSkill: closed-loop MLP (s, z) -> a
        "decoder_hidden": [64, 32],  # ReSkill: 64 -> 32
        "batch_norm": True,  # ReSkill: BatchNorm in the encoder head and the decoder
        "activation": "leaky_relu",  # ReSkill: LeakyReLU
        "decoder_output": "tanh",  # ReSkill: Tanh output
        "reconstruction_loss": "mse",  # ReSkill: MSE + β·KL
        "beta": 1e-8,  # ReSkill: β = 1e-8
        "kl_reduction": "batch_sum",  # ReSkill: vae_loss sums the KL over the batch
        "prior": "flow",  # ReSkill: state-conditioned Real-NVP, conditioned on the first state
        "flow_couplings": 4,  # ReSkill: 4 affine coupling layers (alternating)
        "flow_hidden": 512,  # ReSkill: hidden 512
        "flow_coupling": "reskill",  # ReSkill: R_NVP's split, flips, separate tanh scale net
        "optimizer": "adam",  # ReSkill: Adam
        "lr": 1e-4,  # ReSkill: VAE lr 1e-4
        "prior_lr": 1e-3,  # ReSkill: prior lr 1e-3
        "prior_lr_decay": 0.999,  # ReSkill: ExponentialLR 0.999 every 500 iterations
        "prior_lr_decay_every": 500,
        "prior_lr_decay_clock": "batch_index",  # ReSkill: `if i % 500 == 0`, i the epoch's batch
        "batch_size": 128,  # ReSkill: batch 128
        # ReSkill trains 200 epochs but saves at epochs 0, 50, 100, 150 (train_skill_modules.py
        # `epoch % 50 == 0`, epoch from 0): the model it then uses is the one after 151 epochs.
        "epochs": 151,
    },
}
# SPiRL v1: the open-loop LSTM decoder over actions only (clvrai/spirl `skill_prior_mdl.py`).
PRESETS["spirl_open_loop"] = {
    **PRESETS["spirl"],
    "encoder_input": "actions",  # SPiRL v1 encodes the action sequence only
    "decoder": "open_loop",  # SPiRL v1: LSTM decoder z -> a_1..a_H
    "decoder_hidden": [128],  # SPiRL: LSTM hidden 128
}


def passes_per_epoch(config: SkillConfig, windows_per_epoch: int) -> int:
    """How many passes over the training windows one epoch makes.

    Args:
        config: the skill config (`epoch_cycles`, `min_iterations`, `epochs`, `batch_size`).
        windows_per_epoch: training windows one pass draws.

    Returns:
        `epoch_cycles`, or more where `min_iterations` needs more: the fewest passes with which
        `epochs` epochs of `passes x windows // batch` minibatches reach it.
    """
    cycles = config.epoch_cycles
    if config.min_iterations is None or windows_per_epoch < 1:
        return cycles
    batch = min(config.batch_size, windows_per_epoch)
    per_epoch = math.ceil(config.min_iterations / config.epochs)
    cycles = max(cycles, math.ceil(per_epoch * batch / windows_per_epoch))
    while config.epochs * (cycles * windows_per_epoch // batch) < config.min_iterations:
        cycles += 1
    return cycles


def minibatches_per_epoch(config: SkillConfig, windows_per_epoch: int) -> int:
    """Gradient steps one epoch makes: `passes_per_epoch` passes of `windows_per_epoch` windows in
    minibatches of `batch_size` (or of all the windows, where there are fewer), the last partial
    minibatch dropped. The one count of training, the cost model and the plan display."""
    batch = min(config.batch_size, windows_per_epoch)
    return passes_per_epoch(config, windows_per_epoch) * windows_per_epoch // batch


def preset_names() -> list[str]:
    return sorted(PRESETS)


def resolve_skill_config(
    preset: str = "reskill", overrides: Mapping[str, Any] | None = None
) -> SkillConfig:
    """The preset's values, then `overrides`, validated (unknown keys and bad values raise
    pydantic's ValidationError; an unknown preset raises ValueError with the closest names)."""
    if preset not in PRESETS:
        close = difflib.get_close_matches(preset, PRESETS, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ValueError(
            f"unknown skill preset {preset!r}; choose from {', '.join(preset_names())}{hint}"
        )
    return SkillConfig.model_validate({**PRESETS[preset], **dict(overrides or {})})


class SkillSelection(AlgorithmConfig):
    """Which skill model an algorithm uses: a preset plus overrides. Embed it in a skill-based
    algorithm's config (e.g. `skills: SkillSelection = SkillSelection(preset="spirl")`) so that a
    suite selects and overrides skill settings, validated with the rest of the suite."""

    preset: str = "reskill"
    """Name of a preset in `algorithms.skills.config.PRESETS` (spirl, spirl_open_loop, reskill)."""
    overrides: dict[str, Any] = Field(default_factory=dict)
    """SkillConfig fields to change from the preset, e.g. {epochs: 50, dataset_episodes: 5000}."""

    @model_validator(mode="after")
    def _resolve(self) -> SkillSelection:
        resolve_skill_config(self.preset, self.overrides)  # raise now, not mid-suite
        return self

    def resolve(self) -> SkillConfig:
        return resolve_skill_config(self.preset, self.overrides)
