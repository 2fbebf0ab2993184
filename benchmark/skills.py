"""The skill stage of the pipeline: dataset artifact + `SkillConfig` -> skill-model artifact.

    model = get_skill_model("blocks", "reskill", {"epochs": 50})   # what a run calls
    path = build_skills(dataset_dir, config, store)                # the stage itself

The artifact lives in `root/skills/<hash>/`, where the hash covers the dataset artifact's hash, the
full resolved `SkillConfig` and `SKILLS_FORMAT_VERSION`. `ArtifactStore.get_or_build` builds it
once under a file lock (parallel workers wait, then load it) and verifies its manifest on every use
(`CorruptArtifact`). Files:

| file | content |
|---|---|
| `skill_config.json`, `skill_model.pt` | the `SkillModel` (`algorithms.skills.model`) |
| `curves.csv` | per epoch: training loss parts, held-out reconstruction MSE, KL, prior NLL |
| `curves.png` | the same curves as a figure |
| `summary.json` | the split, segment counts, the dataset hash and the final held-out metrics |
| `key.json`, `manifest.json` | written by the store |

Data: the dataset's `observations.npy` and `actions.npy` are opened memory-mapped (read-only), so
parallel workers share the page cache instead of holding a copy each; a segment is the index of
its first step, and a minibatch gathers its H rows per segment from the maps. Segments are every
H-step window (stride `segment_stride`) inside an episode; the validation split is by episode.

Training: the VAE and the prior are stepped on the same minibatch; the prior fits the detached
posterior sample z given the segment's first state. Everything is seeded from `config.seed`
(network init, split, batch order, reparameterisation noise), so the same inputs on the same
machine (and thread count) give byte-identical files. A checkpoint (weights, optimisers, LR
schedule, RNG state, curves) is written to `root/skills/.<hash>.resume/` every few epochs; a build
that was killed resumes from it and ends with the same files as an uninterrupted one.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algorithms.skills.config import SkillConfig, resolve_skill_config
from algorithms.skills.model import SkillModel
from benchmark.artifacts import ArtifactStore, verify
from benchmark.store import atomic_write_bytes, atomic_write_text

SKILLS_FORMAT_VERSION = "2"
"""Part of every skill artifact's key; 2: the flow's `flow_coupling` (ReSkill's coupling, the
new default) and the other fidelity fields were added, so no earlier model is reused."""
CURVE_COLUMNS = (
    "epoch",
    "iterations",
    "train_loss",
    "train_recon_mse",
    "train_kl",
    "train_prior_nll",
    "val_recon_mse",
    "val_kl",
    "val_prior_nll",
    "prior_lr",
    "lr",
)


class TrainingInterrupted(RuntimeError):
    """Raised after `stop_after_epochs` epochs (the checkpoint is written first)."""


# ---- data ------------------------------------------------------------------------------------
class SegmentData:
    """A dataset artifact's steps, memory-mapped, cut into H-step segments."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)
        self.observations: np.ndarray = np.load(self.folder / "observations.npy", mmap_mode="r")
        self.actions: np.ndarray = np.load(self.folder / "actions.npy", mmap_mode="r")
        self.bounds = np.load(self.folder / "episode_bounds.npy")
        self.obs_dim = int(self.observations.shape[1])
        self.act_dim = int(self.actions.shape[1])

    @property
    def episodes(self) -> int:
        return len(self.bounds)

    def split(self, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(training, validation) episode indices, sorted; at least one validation episode when
        the fraction is positive and there are two or more episodes."""
        order = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,))).permutation(
            self.episodes
        )
        n_val = round(fraction * self.episodes)
        if fraction > 0 and self.episodes > 1:
            n_val = min(max(n_val, 1), self.episodes - 1)
        return np.sort(order[n_val:]), np.sort(order[:n_val])

    def segment_starts(self, episodes: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
        """The first step of every H-step window inside the given episodes (int64)."""
        parts = [
            np.arange(start, end - horizon + 1, stride, dtype=np.int64)
            for start, end in self.bounds[episodes]
        ]
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)

    def window_counts(self, episodes: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
        """How many H-step windows (starts `stride` apart) each episode has; 0 if shorter."""
        lengths = self.bounds[episodes, 1] - self.bounds[episodes, 0]
        return np.maximum((lengths - horizon) // stride + 1, 0)

    def random_window_per_episode(
        self,
        episodes: np.ndarray,
        horizon: int,
        stride: int,
        rng: np.random.Generator,
        excluded: int = 0,
    ) -> np.ndarray:
        """One window start drawn uniformly from each episode's windows but its last `excluded`
        ones (an episode with no more windows than that gives its first; episodes shorter than
        `horizon` give none), in the order of `episodes`."""
        count = self.window_counts(episodes, horizon, stride)
        keep = count > 0
        first, count = self.bounds[episodes, 0][keep], count[keep]
        count = np.maximum(count - excluded, 1)
        return first + stride * (rng.random(len(first)) * count).astype(np.int64)

    def gather(self, starts: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """States (B, H, obs_dim) and actions (B, H, act_dim) of the segments (copies of only
        those rows)."""
        rows = starts[:, None] + np.arange(horizon)
        return self.observations[rows], self.actions[rows]

    def observation_stats(self, episodes: np.ndarray, chunk: int = 1 << 16) -> tuple[Any, Any]:
        """Mean and std (float64) of the observations of the given episodes, read in chunks."""
        member = np.zeros(len(self.observations), dtype=bool)
        for start, end in self.bounds[episodes]:
            member[start:end] = True
        total = np.zeros(self.obs_dim)
        total_sq = np.zeros(self.obs_dim)
        count = 0
        for lo in range(0, len(member), chunk):
            rows = np.asarray(self.observations[lo : lo + chunk], dtype=np.float64)
            rows = rows[member[lo : lo + chunk]]
            total += rows.sum(axis=0)
            total_sq += (rows * rows).sum(axis=0)
            count += len(rows)
        mean = total / max(count, 1)
        std = np.sqrt(np.maximum(total_sq / max(count, 1) - mean * mean, 0.0))
        return mean, np.where(std < 1e-6, 1.0, std)


# ---- training --------------------------------------------------------------------------------
def _optimizer(name: str, params: Any, lr: float) -> torch.optim.Optimizer:
    return torch.optim.RAdam(params, lr=lr) if name == "radam" else torch.optim.Adam(params, lr=lr)


def _to_tensors(
    states: np.ndarray, actions: np.ndarray, model: SkillModel
) -> tuple[torch.Tensor, torch.Tensor]:
    s = model.normalize(torch.from_numpy(np.ascontiguousarray(states, dtype=np.float32)))
    a = torch.from_numpy(np.ascontiguousarray(actions, dtype=np.float32))
    clip = model.config.action_clip
    return s, (a.clamp(-clip, clip) if clip is not None else a)


@dataclass
class _Checkpoint:
    path: Path

    def save(self, state: Mapping[str, Any]) -> None:
        buffer = io.BytesIO()
        torch.save(dict(state), buffer)
        payload = buffer.getvalue()
        digest = hashlib.sha256(payload).hexdigest().encode()
        atomic_write_bytes(self.path, digest + b"\n" + payload)

    def load(self) -> dict[str, Any] | None:
        """The saved state, or None if there is none or it is corrupt (then training restarts)."""
        if not self.path.exists():
            return None
        raw = self.path.read_bytes()
        digest, _, payload = raw.partition(b"\n")
        if hashlib.sha256(payload).hexdigest().encode() != digest:
            print(f"skills: ignoring corrupt checkpoint {self.path}", file=sys.stderr)
            return None
        state: dict[str, Any] = torch.load(io.BytesIO(payload), weights_only=False)
        return state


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
            s, a = _to_tensors(*data.gather(starts[lo : lo + batch], horizon), model)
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


def train_skill_model(
    dataset_dir: Path | str,
    config: SkillConfig,
    out_dir: Path | str,
    resume_dir: Path | str | None = None,
    *,
    progress: bool = True,
    checkpoint_every: int = 5,
    stop_after_epochs: int | None = None,
    plot: bool = True,
) -> dict[str, Any]:
    """Train the skill model of `config` on a dataset artifact; write the model, curves and
    summary to `out_dir` and return the summary. With `resume_dir`, a checkpoint is kept there
    every `checkpoint_every` epochs and training resumes from it. `stop_after_epochs` ends this
    session early with `TrainingInterrupted` after that many epochs (for tests and time boxes)."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    data = SegmentData(dataset_dir)
    train_eps, val_eps = data.split(config.validation_fraction, config.seed)
    train_starts = data.segment_starts(train_eps, config.horizon, config.segment_stride)
    val_starts = data.segment_starts(val_eps, config.horizon, config.segment_stride)
    if len(train_starts) < 2:
        raise ValueError(f"{dataset_dir}: fewer than 2 training segments of {config.horizon} steps")
    if len(val_starts) > config.validation_segments:
        pick = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(2,)))
        val_starts = np.sort(pick.choice(val_starts, config.validation_segments, replace=False))

    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        model = SkillModel(data.obs_dim, data.act_dim, config)
    if config.normalize_obs:
        mean, std = data.observation_stats(train_eps)
        model.set_normalization(
            torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        )
    opt_vae = _optimizer(config.optimizer, model.vae.parameters(), config.lr)
    opt_prior = _optimizer(config.optimizer, model.prior.parameters(), config.prior_lr)
    schedule = torch.optim.lr_scheduler.ExponentialLR(opt_prior, gamma=config.prior_lr_decay)
    generator = torch.Generator().manual_seed(config.seed)
    per_episode = config.epoch_samples == "window_per_episode"
    windows_per_epoch = (
        int(np.count_nonzero(data.window_counts(train_eps, config.horizon, config.segment_stride)))
        if per_episode
        else len(train_starts)
    )
    if windows_per_epoch < 2:
        raise ValueError(f"{dataset_dir}: fewer than 2 training episodes of {config.horizon} steps")
    batch = min(config.batch_size, windows_per_epoch)
    n_batches = config.epoch_cycles * windows_per_epoch // batch
    total = config.epochs * n_batches
    vae_schedule = torch.optim.lr_scheduler.LambdaLR(
        opt_vae,
        (lambda i: 0.5 * (1.0 + math.cos(math.pi * min(i, total) / total)))
        if config.lr_schedule == "cosine"
        else (lambda i: 1.0),
    )
    epoch, iteration, rows = 0, 0, []

    checkpoint = _Checkpoint(Path(resume_dir) / "checkpoint.pt") if resume_dir else None
    saved = checkpoint.load() if checkpoint else None
    if saved is not None:
        model.load_state_dict(saved["model"])
        opt_vae.load_state_dict(saved["opt_vae"])
        opt_prior.load_state_dict(saved["opt_prior"])
        schedule.load_state_dict(saved["schedule"])
        if "vae_schedule" in saved:  # checkpoints from before the schedule existed: constant
            vae_schedule.load_state_dict(saved["vae_schedule"])
        generator.set_state(saved["generator"])
        epoch, iteration, rows = saved["epoch"], saved["iteration"], saved["rows"]

    bar = tqdm(
        total=config.epochs * n_batches,
        initial=epoch * n_batches,
        desc=f"skills {config.prior}/{config.decoder}",
        unit="batch",
        disable=not progress,
        file=sys.stderr,
    )
    session_epochs = 0
    try:
        while epoch < config.epochs:
            model.train()
            rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(1, epoch)))
            order = np.concatenate(
                [
                    _epoch_windows(data, train_eps, train_starts, config, rng)
                    for _ in range(config.epoch_cycles)
                ]
            )
            sums = np.zeros(4)
            for b in range(n_batches):
                s, a = _to_tensors(
                    *data.gather(order[b * batch : (b + 1) * batch], config.horizon), model
                )
                vae_loss, z = model.vae.loss(s, a, generator)
                prior_nll = model.prior.nll(z.detach(), s[:, 0])
                opt_vae.zero_grad(set_to_none=True)
                opt_prior.zero_grad(set_to_none=True)
                (vae_loss.total + prior_nll).backward()  # disjoint parameters: one backward
                opt_vae.step()
                opt_prior.step()
                vae_schedule.step()
                iteration += 1
                clock = iteration if config.prior_lr_decay_clock == "iterations" else b
                if clock % config.prior_lr_decay_every == 0:
                    schedule.step()
                sums += [
                    float(vae_loss.total.detach()),
                    float(vae_loss.mse.detach()),
                    float(vae_loss.kl.detach()),
                    float(prior_nll.detach()),
                ]
                bar.update()
            val = evaluate(model, data, val_starts, config.seed + 1)
            epoch += 1
            train = sums / max(n_batches, 1)
            rows.append(
                {
                    "epoch": epoch,
                    "iterations": iteration,
                    "train_loss": train[0],
                    "train_recon_mse": train[1],
                    "train_kl": train[2],
                    "train_prior_nll": train[3],
                    "val_recon_mse": val["recon_mse"],
                    "val_kl": val["kl"],
                    "val_prior_nll": val["prior_nll"],
                    "prior_lr": schedule.get_last_lr()[0],
                    "lr": vae_schedule.get_last_lr()[0],
                }
            )
            bar.set_postfix(
                val_mse=f"{val['recon_mse']:.4g}", val_nll=f"{val['prior_nll']:.3g}", refresh=False
            )
            session_epochs += 1
            stopping = stop_after_epochs is not None and session_epochs >= stop_after_epochs
            if checkpoint and epoch < config.epochs and (epoch % checkpoint_every == 0 or stopping):
                checkpoint.save(
                    {
                        "model": model.state_dict(),
                        "opt_vae": opt_vae.state_dict(),
                        "opt_prior": opt_prior.state_dict(),
                        "schedule": schedule.state_dict(),
                        "vae_schedule": vae_schedule.state_dict(),
                        "generator": generator.get_state(),
                        "epoch": epoch,
                        "iteration": iteration,
                        "rows": rows,
                    }
                )
            if stopping and epoch < config.epochs:
                raise TrainingInterrupted(f"stopped after epoch {epoch} of {config.epochs}")
    finally:
        bar.close()

    recomputed: dict[str, float] = {}
    if config.batch_norm_stats == "recomputed" and _batch_norms(model):
        recompute_batch_norm_statistics(model, data, train_eps, train_starts, config)
        recomputed = evaluate(model, data, val_starts, config.seed + 1)
    model.eval()
    model.save(out_dir)
    write_curves(out_dir / "curves.csv", rows)
    if plot:
        plot_curves(out_dir / "curves.png", rows)
    summary = {
        "dataset": Path(dataset_dir).name,
        "episodes": {"train": len(train_eps), "validation": len(val_eps)},
        "segments": {
            "train": len(train_starts),
            "per_epoch": n_batches * batch,
            "validation_scored": len(val_starts),
        },
        "iterations": iteration,
        "final": rows[-1] if rows else {},
        **({"final_after_batch_norm_recompute": recomputed} if recomputed else {}),
    }
    text = json.dumps(summary, indent=1, sort_keys=True) + "\n"
    atomic_write_text(out_dir / "summary.json", text)
    return summary


def _batch_norms(model: SkillModel) -> list[torch.nn.BatchNorm1d]:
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
    layers = _batch_norms(model)
    momenta = [layer.momentum for layer in layers]
    for layer in layers:
        layer.reset_running_stats()
        layer.momentum = None  # a cumulative average
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(3,)))
    generator = torch.Generator().manual_seed(config.seed + 3)
    order = _epoch_windows(data, train_eps, train_starts, config, rng)
    batch = min(config.batch_size, len(order))
    model.train()
    for b in range(min(config.batch_norm_recompute_batches, len(order) // batch)):
        s, a = _to_tensors(*data.gather(order[b * batch : (b + 1) * batch], config.horizon), model)
        _, z = model.vae.loss(s, a, generator)
        model.prior.nll(z, s[:, 0])
    for layer, momentum in zip(layers, momenta, strict=True):
        layer.momentum = momentum
    model.eval()


def _epoch_windows(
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


def write_curves(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: f"{v:.9g}" if isinstance(v, float) else v for k, v in row.items()})
    atomic_write_text(path, buffer.getvalue())


def read_curves(path: Path | str) -> list[dict[str, float]]:
    with Path(path).open() as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def plot_curves(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    """Reconstruction MSE and prior NLL per epoch (train and held-out), as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [r["epoch"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for ax, name, label in (
        (axes[0], "recon_mse", "reconstruction MSE"),
        (axes[1], "prior_nll", "prior NLL (nats / segment)"),
    ):
        ax.plot(epochs, [r[f"train_{name}"] for r in rows], label="train")
        ax.plot(epochs, [r[f"val_{name}"] for r in rows], label="held out")
        ax.set_xlabel("epoch")
        ax.set_title(label)
        ax.legend()
    axes[0].set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)


# ---- the stage -------------------------------------------------------------------------------
KEY_OMITTED_AT_DEFAULT = {
    "lr_schedule": "constant",
    "batch_norm_stats": "running",
    "batch_norm_recompute_batches": 200,
}
"""Config fields added after skill artifacts had been built: at these values they change nothing
the training did before they existed, so the key leaves them out and those artifacts keep their
content address."""


def skill_key(dataset_dir: Path | str, config: SkillConfig) -> dict[str, Any]:
    """Everything that determines a skill artifact (its content address)."""
    fields = config.model_dump(mode="json")
    for name, value in KEY_OMITTED_AT_DEFAULT.items():
        if fields.get(name) == value:
            del fields[name]
    return {
        "kind": "skill-model",
        "format_version": SKILLS_FORMAT_VERSION,
        "dataset": Path(dataset_dir).name,
        "config": fields,
    }


def build_skills(
    dataset_dir: Path | str,
    config: SkillConfig,
    store: ArtifactStore,
    *,
    progress: bool = True,
    checkpoint_every: int = 5,
    stop_after_epochs: int | None = None,
    plot: bool = True,
) -> Path:
    """The skill artifact of (dataset, config): built once (file lock), verified on every use."""
    dataset_dir = Path(dataset_dir)
    verify(dataset_dir)  # a corrupt dataset is refused before anything is trained on it
    key = skill_key(dataset_dir, config)
    final = store.path("skills", key)
    resume_dir = final.parent / f".{final.name}.resume"

    def build(tmp: Path) -> None:
        started = time.perf_counter()
        resume_dir.mkdir(parents=True, exist_ok=True)
        train_skill_model(
            dataset_dir,
            config,
            tmp,
            resume_dir,
            progress=progress,
            checkpoint_every=checkpoint_every,
            stop_after_epochs=stop_after_epochs,
            plot=plot,
        )
        for leftover in resume_dir.iterdir():
            leftover.unlink()
        resume_dir.rmdir()
        if progress:
            print(f"skills: built in {time.perf_counter() - started:.1f} s", file=sys.stderr)

    return store.get_or_build("skills", key, build)


def skill_artifact(
    family: str,
    config: SkillConfig,
    store: ArtifactStore,
    *,
    workers: int = 1,
    progress: bool = True,
) -> Path:
    """The skill artifact of a demonstration family: collects the dataset (`dataset_episodes`,
    `dataset_seed`, with ReSkill's action noise) and trains the skills, each only if missing."""
    from benchmark.tasks.reskill.collect import collect

    dataset = collect(
        family,
        episodes=config.dataset_episodes,
        seed=config.dataset_seed,
        workers=workers,
        out_dir=store.root,
        progress=progress,
    )
    return build_skills(dataset, config, store, progress=progress)


def get_skill_model(
    family: str,
    preset: str = "reskill",
    overrides: Mapping[str, Any] | None = None,
    store: ArtifactStore | None = None,
    *,
    workers: int = 1,
    progress: bool = False,
    device: torch.device | str = "cpu",
) -> SkillModel:
    """The trained `SkillModel` of (family, preset + overrides), built on demand: what the runner
    calls for an algorithm with `needs_skills`."""
    config = resolve_skill_config(preset, overrides)
    path = skill_artifact(
        family, config, store or ArtifactStore("artifacts"), workers=workers, progress=progress
    )
    return SkillModel.load(path, device)


# ---- synthetic data (tests, benchmarks) ------------------------------------------------------
def write_synthetic_dataset(
    folder: Path | str,
    episodes: int,
    seed: int = 0,
    length: tuple[int, int] = (20, 31),
    obs_dim: int = 8,
) -> None:
    """A dataset artifact's files (same layout as `benchmark.tasks.reskill.collect`) from a toy
    process: each episode draws a hidden 2-d skill c; a_t = 0.8·tanh(W [x_t, c]), x_{t+1} =
    x_t + 0.1·a_t[:3]; the observation is [x_t, sin 3x_t, 0, 0] (two constant entries)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    weights = np.random.default_rng(12345).normal(0.0, 1.5, size=(5, 4))
    rng = np.random.default_rng(seed)
    lengths = rng.integers(length[0], length[1], size=episodes)
    steps = int(lengths.sum())
    obs = np.zeros((steps, obs_dim), np.float32)
    act = np.zeros((steps, 4), np.float32)
    row = 0
    for n in lengths:
        c = rng.uniform(-1.0, 1.0, size=2)
        x = rng.uniform(-1.0, 1.0, size=3)
        for _ in range(n):
            a = 0.8 * np.tanh(np.concatenate([x, c[:1]]) @ weights[:4] + c[1] * weights[4])
            obs[row, :6] = np.concatenate([x, np.sin(3 * x)])
            act[row] = a
            x = np.clip(x + 0.1 * a[:3], -2.0, 2.0)
            row += 1
    ends = np.cumsum(lengths)
    np.save(folder / "observations.npy", obs)
    np.save(folder / "actions.npy", act)
    np.save(folder / "episode_bounds.npy", np.stack([ends - lengths, ends], 1).astype(np.int64))
    info = np.stack([np.arange(episodes), np.zeros(episodes), np.ones(episodes)], 1)
    np.save(folder / "episode_info.npy", info.astype(np.int64))
    meta = {"kind": "synthetic", "episodes": episodes, "seed": seed, "steps": steps}
    (folder / "metadata.json").write_text(json.dumps(meta, sort_keys=True) + "\n")


def synthetic_dataset(store: ArtifactStore, episodes: int, seed: int = 0) -> Path:
    """`write_synthetic_dataset` as a dataset artifact of `store`."""
    key = {"kind": "synthetic-skills", "episodes": episodes, "seed": seed, "version": "1"}
    return store.get_or_build(
        "datasets", key, lambda tmp: write_synthetic_dataset(tmp, episodes, seed)
    )
