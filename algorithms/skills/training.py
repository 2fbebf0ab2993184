"""Training a `SkillModel` on `SegmentData`: the VAE and the prior stepped on the same minibatch.

    result = train_skills(data, config, checkpointer)   # the model, its curves, a summary

The prior fits the detached posterior sample z given the segment's first state. Everything is
seeded from `config.seed` (network init, split, batch order, reparameterisation noise), so the
same inputs on the same machine (and thread count) give the same weights. With a `Checkpointer`
(something that saves and loads a state dict: the caller decides where), the training state
(weights, optimisers, LR schedules, RNG state, curves) is saved every few epochs, and a training
that was killed resumes from it and ends with the same weights as an uninterrupted one.

The steps, as separate functions: `split_segments`, `setup_training`, `resume`, `train_epoch`
(`train_batch` per minibatch), `save_checkpoint`, `evaluate`, `recompute_batch_norm_statistics`;
`train_skills` runs them.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from algorithms.skills.config import SkillConfig, minibatches_per_epoch, passes_per_epoch
from algorithms.skills.model import SkillModel
from algorithms.skills.segments import SegmentData


class Checkpointer(Protocol):
    """Where a training's state dict is kept between sessions."""

    def save(self, state: Mapping[str, Any]) -> None:
        """Keep `state` (replacing an earlier one)."""

    def load(self) -> dict[str, Any] | None:
        """The kept state, or None if there is none (then training starts afresh)."""


class TrainingInterrupted(RuntimeError):
    """Raised after `stop_after_epochs` epochs (the checkpoint is written first)."""


def make_optimizer(name: str, params: Any, lr: float) -> torch.optim.Optimizer:
    """RAdam for "radam", else Adam."""
    return torch.optim.RAdam(params, lr=lr) if name == "radam" else torch.optim.Adam(params, lr=lr)


def to_tensors(
    states: np.ndarray, actions: np.ndarray, model: SkillModel
) -> tuple[torch.Tensor, torch.Tensor]:
    """A gathered minibatch as the model takes it: normalised states, clipped actions."""
    s = model.normalize(torch.from_numpy(np.ascontiguousarray(states, dtype=np.float32)))
    a = torch.from_numpy(np.ascontiguousarray(actions, dtype=np.float32))
    clip = model.config.action_clip
    return s, (a.clamp(-clip, clip) if clip is not None else a)


@dataclass(frozen=True)
class SegmentSplit:
    """The training and validation episodes and their segments."""

    train_episodes: np.ndarray
    val_episodes: np.ndarray
    train_starts: np.ndarray
    """Every training window's first step."""
    val_starts: np.ndarray
    """The validation windows scored each epoch (at most `validation_segments`, seeded)."""


def split_segments(data: SegmentData, config: SkillConfig) -> SegmentSplit:
    """Split the episodes and cut them into windows (`config`'s fraction, horizon and stride).

    Raises:
        ValueError: fewer than 2 training windows.
    """
    train_eps, val_eps = data.split(config.validation_fraction, config.seed)
    train_starts = data.segment_starts(train_eps, config.horizon, config.segment_stride)
    val_starts = data.segment_starts(val_eps, config.horizon, config.segment_stride)
    if len(train_starts) < 2:
        raise ValueError(f"{data.source}: fewer than 2 training segments of {config.horizon} steps")
    if len(val_starts) > config.validation_segments:
        pick = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(2,)))
        val_starts = np.sort(pick.choice(val_starts, config.validation_segments, replace=False))
    return SegmentSplit(train_eps, val_eps, train_starts, val_starts)


@dataclass
class SkillTraining:
    """Everything a training threads through its epochs."""

    config: SkillConfig
    data: SegmentData
    split: SegmentSplit
    model: SkillModel
    opt_vae: torch.optim.Optimizer
    opt_prior: torch.optim.Optimizer
    prior_schedule: torch.optim.lr_scheduler.LRScheduler
    """The prior's exponential LR decay (`prior_lr_decay` every `prior_lr_decay_every`)."""
    vae_schedule: torch.optim.lr_scheduler.LRScheduler
    """The VAE's LR schedule per iteration (`lr_schedule`)."""
    generator: torch.Generator
    """The reparameterisation noise."""
    batch: int
    passes: int
    """Passes over the training windows per epoch (`passes_per_epoch`)."""
    n_batches: int
    """Minibatches per epoch."""
    epoch: int = 0
    """Epochs done."""
    iteration: int = 0
    """Minibatches done."""
    rows: list[dict[str, Any]] = field(default_factory=list)
    """The curves: one row per epoch done."""

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint holds (its keys are the on-disk checkpoint's)."""
        return {
            "model": self.model.state_dict(),
            "opt_vae": self.opt_vae.state_dict(),
            "opt_prior": self.opt_prior.state_dict(),
            "schedule": self.prior_schedule.state_dict(),
            "vae_schedule": self.vae_schedule.state_dict(),
            "generator": self.generator.get_state(),
            "epoch": self.epoch,
            "iteration": self.iteration,
            "rows": self.rows,
        }

    def load_state_dict(self, saved: Mapping[str, Any]) -> None:
        self.model.load_state_dict(saved["model"])
        self.opt_vae.load_state_dict(saved["opt_vae"])
        self.opt_prior.load_state_dict(saved["opt_prior"])
        self.prior_schedule.load_state_dict(saved["schedule"])
        if "vae_schedule" in saved:  # checkpoints from before the schedule existed: constant
            self.vae_schedule.load_state_dict(saved["vae_schedule"])
        self.generator.set_state(saved["generator"])
        self.epoch, self.iteration, self.rows = saved["epoch"], saved["iteration"], saved["rows"]


def setup_training(data: SegmentData, config: SkillConfig) -> SkillTraining:
    """The split, the seeded model (with the training episodes' observation statistics), the
    optimisers and their schedules, at epoch 0.

    Raises:
        ValueError: too few training windows or episodes for two per minibatch.
    """
    split = split_segments(data, config)
    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        model = SkillModel(data.obs_dim, data.act_dim, config)
    if config.normalize_obs:
        mean, std = data.observation_stats(split.train_episodes)
        model.set_normalization(
            torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        )
    opt_vae = make_optimizer(config.optimizer, model.vae.parameters(), config.lr)
    opt_prior = make_optimizer(config.optimizer, model.prior.parameters(), config.prior_lr)
    prior_schedule = torch.optim.lr_scheduler.ExponentialLR(opt_prior, gamma=config.prior_lr_decay)
    generator = torch.Generator().manual_seed(config.seed)
    if config.epoch_samples == "window_per_episode":
        counts = data.window_counts(split.train_episodes, config.horizon, config.segment_stride)
        windows_per_epoch = int(np.count_nonzero(counts))
    else:
        windows_per_epoch = len(split.train_starts)
    if windows_per_epoch < 2:
        raise ValueError(f"{data.source}: fewer than 2 training episodes of {config.horizon} steps")
    batch = min(config.batch_size, windows_per_epoch)
    passes = passes_per_epoch(config, windows_per_epoch)
    n_batches = minibatches_per_epoch(config, windows_per_epoch)
    total = config.epochs * n_batches
    vae_schedule = torch.optim.lr_scheduler.LambdaLR(
        opt_vae,
        (lambda i: 0.5 * (1.0 + math.cos(math.pi * min(i, total) / total)))
        if config.lr_schedule == "cosine"
        else (lambda i: 1.0),
    )
    return SkillTraining(
        config,
        data,
        split,
        model,
        opt_vae,
        opt_prior,
        prior_schedule,
        vae_schedule,
        generator,
        batch,
        passes,
        n_batches,
    )


def resume(training: SkillTraining, checkpointer: Checkpointer | None) -> bool:
    """Load the checkpointer's state into `training`, if it has one; whether it had."""
    saved = checkpointer.load() if checkpointer is not None else None
    if saved is not None:
        training.load_state_dict(saved)
    return saved is not None


def save_checkpoint(training: SkillTraining, checkpointer: Checkpointer) -> None:
    checkpointer.save(training.state_dict())


def epoch_windows(
    data: SegmentData,
    train_eps: np.ndarray,
    train_starts: np.ndarray,
    config: SkillConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """One pass's window starts in their training order: under `window_per_episode` one random
    window per episode (each episode once, or episodes drawn with replacement), else every
    window; shuffled."""
    if config.epoch_samples == "all_windows":
        return rng.permutation(train_starts)
    episodes = train_eps
    if config.episode_draw == "with_replacement":
        counts = data.window_counts(train_eps, config.horizon, config.segment_stride)
        eligible = train_eps[counts > 0]
        episodes = rng.choice(eligible, size=len(eligible), replace=True)
    windows = data.random_window_per_episode(
        episodes, config.horizon, config.segment_stride, rng, config.crop_excluded_windows
    )
    return rng.permutation(windows)


def train_batch(training: SkillTraining, starts: np.ndarray, index: int) -> list[float]:
    """One minibatch step of the VAE and the prior (one backward: their parameters are
    disjoint), then the LR schedules.

    Args:
        training: the state, advanced in place.
        starts: the minibatch's window starts.
        index: the minibatch's index in its epoch (ReSkill's prior LR clock).

    Returns:
        The minibatch's VAE loss, reconstruction MSE, KL and prior NLL.
    """
    t, config, model = training, training.config, training.model
    s, a = to_tensors(*t.data.gather(starts, config.horizon), model)
    vae_loss, z = model.vae.loss(s, a, t.generator)
    prior_nll = model.prior.nll(z.detach(), s[:, 0])
    t.opt_vae.zero_grad(set_to_none=True)
    t.opt_prior.zero_grad(set_to_none=True)
    (vae_loss.total + prior_nll).backward()
    t.opt_vae.step()
    t.opt_prior.step()
    t.vae_schedule.step()
    t.iteration += 1
    clock = t.iteration if config.prior_lr_decay_clock == "iterations" else index
    if clock % config.prior_lr_decay_every == 0:
        t.prior_schedule.step()
    return [
        float(vae_loss.total.detach()),
        float(vae_loss.mse.detach()),
        float(vae_loss.kl.detach()),
        float(prior_nll.detach()),
    ]


def train_epoch(
    training: SkillTraining, on_batch: Callable[[], None] = lambda: None
) -> dict[str, Any]:
    """One epoch (`training.passes` passes over the windows, in seeded order), then the held-out
    metrics; appends the epoch's curve row to `training.rows` and returns it.

    Args:
        training: the state, advanced in place.
        on_batch: called after each minibatch (a progress bar).
    """
    t, config, data, split = training, training.config, training.data, training.split
    t.model.train()
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(1, t.epoch)))
    order = np.concatenate(
        [
            epoch_windows(data, split.train_episodes, split.train_starts, config, rng)
            for _ in range(t.passes)
        ]
    )
    sums = np.zeros(4)
    for b in range(t.n_batches):
        sums += train_batch(t, order[b * t.batch : (b + 1) * t.batch], b)
        on_batch()
    val = evaluate(t.model, data, split.val_starts, config.seed + 1)
    t.epoch += 1
    train = sums / max(t.n_batches, 1)
    row = {
        "epoch": t.epoch,
        "iterations": t.iteration,
        "train_loss": train[0],
        "train_recon_mse": train[1],
        "train_kl": train[2],
        "train_prior_nll": train[3],
        "val_recon_mse": val["recon_mse"],
        "val_kl": val["kl"],
        "val_prior_nll": val["prior_nll"],
        "prior_lr": t.prior_schedule.get_last_lr()[0],
        "lr": t.vae_schedule.get_last_lr()[0],
    }
    t.rows.append(row)
    return row


def evaluate(
    model: SkillModel, data: SegmentData, starts: np.ndarray, seed: int, batch: int = 1024
) -> dict[str, float]:
    """Held-out metrics: reconstruction MSE per action entry (posterior mean z, the recorded
    states for the closed-loop decoder), KL per segment, and the prior's NLL (nats per segment) of
    a posterior sample drawn with fixed noise (seeded)."""
    if len(starts) == 0:
        return {"recon_mse": math.nan, "kl": math.nan, "prior_nll": math.nan}
    horizon = model.horizon
    generator = torch.Generator().manual_seed(seed)
    was_training = model.training
    model.eval()
    sums = {"recon_mse": 0.0, "kl": 0.0, "prior_nll": 0.0}
    with torch.no_grad():
        for lo in range(0, len(starts), batch):
            s, a = to_tensors(*data.gather(starts[lo : lo + batch], horizon), model)
            mean, log_std = model.vae.encoder(s, a)
            recon = model.vae.decode(s, mean)
            kl = 0.5 * (mean.pow(2) + (2 * log_std).exp() - 1.0 - 2 * log_std).sum(-1)
            noise = torch.randn(mean.shape, generator=generator)
            z = mean + log_std.exp() * noise
            nll = -model.prior.log_prob(z, s[:, 0])
            sums["recon_mse"] += float((recon - a).pow(2).mean(dim=(1, 2)).sum())
            sums["kl"] += float(kl.sum())
            sums["prior_nll"] += float(nll.sum())
    model.train(was_training)
    return {k: v / len(starts) for k, v in sums.items()}


def batch_norms(model: SkillModel) -> list[torch.nn.BatchNorm1d]:
    return [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm1d)]


@torch.no_grad()
def recompute_batch_norm_statistics(
    model: SkillModel,
    data: SegmentData,
    train_eps: np.ndarray,
    train_starts: np.ndarray,
    config: SkillConfig,
) -> None:
    """Replace every BatchNorm layer's running mean and variance by their plain average over
    `batch_norm_recompute_batches` training minibatches of the final weights (train-mode forward
    passes of the VAE and the prior, no weight changes; seeded from the config).

    Why: the running averages that training leaves (an exponential average with momentum 0.1 of
    batch statistics taken while the weights moved) can differ from the final network's batch
    statistics by more than the batch spread: on the block data, SPiRL's preset (BatchNorm in a
    5-layer decoder and a 6-layer prior) reconstructs held-out segments with MSE 0.052 in eval mode
    against 0.0015 with batch statistics; recomputed, 0.0016."""
    layers = batch_norms(model)
    momenta = [layer.momentum for layer in layers]
    for layer in layers:
        layer.reset_running_stats()
        layer.momentum = None  # a cumulative average
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(3,)))
    generator = torch.Generator().manual_seed(config.seed + 3)
    order = epoch_windows(data, train_eps, train_starts, config, rng)
    batch = min(config.batch_size, len(order))
    model.train()
    for b in range(min(config.batch_norm_recompute_batches, len(order) // batch)):
        s, a = to_tensors(*data.gather(order[b * batch : (b + 1) * batch], config.horizon), model)
        _, z = model.vae.loss(s, a, generator)
        model.prior.nll(z, s[:, 0])
    for layer, momentum in zip(layers, momenta, strict=True):
        layer.momentum = momentum
    model.eval()


@dataclass(frozen=True)
class TrainedSkills:
    """A finished training: the model (eval mode), its curves and a summary."""

    model: SkillModel
    rows: list[dict[str, Any]]
    """One curve row per epoch (`train_epoch`)."""
    summary: dict[str, Any]
    """The split's episode and segment counts, the iterations, the final held-out metrics."""


def train_skills(
    data: SegmentData,
    config: SkillConfig,
    checkpointer: Checkpointer | None = None,
    *,
    progress: bool = True,
    checkpoint_every: int = 5,
    stop_after_epochs: int | None = None,
    should_stop: Callable[[float], bool] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> TrainedSkills:
    """Train the skill model of `config` on `data`.

    Args:
        data: the segments.
        config: the model and its training.
        checkpointer: keeps the training state every `checkpoint_every` epochs (and when
            stopping early); training resumes from its state.
        progress: a progress bar on stderr.
        checkpoint_every: epochs between checkpoints.
        stop_after_epochs: end this session early with `TrainingInterrupted` after that many
            epochs (for tests and time boxes).
        should_stop: asked after every epoch with that epoch's seconds; True ends this session
            early (checkpoint, then `TrainingInterrupted`): a time limit's hook.
        on_progress: told (epochs done, epochs in all) after every epoch.

    Returns:
        The model, its curves and a summary.
    """
    from tqdm import tqdm

    training = setup_training(data, config)
    resume(training, checkpointer)
    bar = tqdm(
        total=config.epochs * training.n_batches,
        initial=training.epoch * training.n_batches,
        desc=f"skills {config.prior}/{config.decoder}",
        unit="batch",
        disable=not progress,
        file=sys.stderr,
    )
    session_epochs = 0
    try:
        while training.epoch < config.epochs:
            epoch_start = time.perf_counter()
            row = train_epoch(training, bar.update)
            bar.set_postfix(
                val_mse=f"{row['val_recon_mse']:.4g}",
                val_nll=f"{row['val_prior_nll']:.3g}",
                refresh=False,
            )
            session_epochs += 1
            if on_progress is not None:
                on_progress(training.epoch, config.epochs)
            stopping = stop_after_epochs is not None and session_epochs >= stop_after_epochs
            if should_stop is not None and should_stop(time.perf_counter() - epoch_start):
                stopping = True
            done, more = training.epoch, training.epoch < config.epochs
            if checkpointer is not None and more and (done % checkpoint_every == 0 or stopping):
                save_checkpoint(training, checkpointer)
            if stopping and more:
                raise TrainingInterrupted(f"stopped after epoch {done} of {config.epochs}")
    finally:
        bar.close()
    return TrainedSkills(training.model, training.rows, _finish(training))


def _finish(training: SkillTraining) -> dict[str, Any]:
    """Recompute the BatchNorm statistics if the config asks, put the model in eval mode and
    summarise the training."""
    config, data, split, model = training.config, training.data, training.split, training.model
    recomputed: dict[str, float] = {}
    if config.batch_norm_stats == "recomputed" and batch_norms(model):
        recompute_batch_norm_statistics(
            model, data, split.train_episodes, split.train_starts, config
        )
        recomputed = evaluate(model, data, split.val_starts, config.seed + 1)
    model.eval()
    return {
        "episodes": {"train": len(split.train_episodes), "validation": len(split.val_episodes)},
        "segments": {
            "train": len(split.train_starts),
            "per_epoch": training.n_batches * training.batch,
            "passes_per_epoch": training.passes,
            "validation_scored": len(split.val_starts),
        },
        "iterations": training.iteration,
        "final": training.rows[-1] if training.rows else {},
        **({"final_after_batch_norm_recompute": recomputed} if recomputed else {}),
    }
