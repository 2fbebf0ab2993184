"""The skill stage of the pipeline: dataset artifact + `SkillConfig` -> skill-model artifact.

    path = build_skills(dataset_dir, config, store)                # the stage itself
    path = skill_artifact("blocks", config, store)                 # dataset first if missing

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

Training (`algorithms.skills.training`) is seeded from `config.seed`, so the same inputs on the
same machine (and thread count) give byte-identical files. Its checkpoint (weights, optimisers, LR
schedule, RNG state, curves) is kept in `root/skills/.<hash>.resume/checkpoint.pt` every few
epochs; a build that was killed resumes from it and ends with the same files as an uninterrupted
one. The dataset's step arrays are opened memory-mapped (`benchmark.datasets.format.open_steps`).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from algorithms.skills.config import SkillConfig
from algorithms.skills.model import WEIGHTS_FILE
from algorithms.skills.segments import SegmentData
from algorithms.skills.training import train_skills
from benchmark.artifacts import ArtifactStore, verify
from benchmark.datasets.artifact import dataset_artifact
from benchmark.datasets.format import open_steps
from benchmark.store import atomic_write_bytes, atomic_write_text

SKILLS_KIND = "skills"
"""The artifact-store folder of the skill models."""
SKILLS_FORMAT_VERSION = "2"
"""Part of every skill artifact's key; 2: the flow's `flow_coupling` (ReSkill's coupling, the
new default) and the other fidelity fields were added, so no earlier model is reused."""
WEIGHT_FILES = (WEIGHTS_FILE,)
"""The files of a skill artifact that hold its weights (each run's provenance records their
sha256, and a results folder's copy of the model must hold the same ones)."""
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


# ---- training, with files --------------------------------------------------------------------
def open_segments(dataset_dir: Path | str) -> SegmentData:
    """A dataset artifact's steps (memory-mapped) as the skill model's training segments."""
    steps = open_steps(dataset_dir)
    return SegmentData(
        steps.observations, steps.actions, steps.episode_bounds, source=str(dataset_dir)
    )


@dataclass
class FileCheckpointer:
    """A training checkpoint in one file: sha256 of the payload, a newline, the torch payload."""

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
    should_stop: Callable[[float], bool] | None = None,
) -> dict[str, Any]:
    """Train the skill model of `config` on a dataset artifact; write the model, curves and
    summary to `out_dir` and return the summary. With `resume_dir`, a checkpoint is kept there
    every `checkpoint_every` epochs and training resumes from it. `stop_after_epochs` ends this
    session early with `TrainingInterrupted` after that many epochs (for tests and time boxes),
    as `should_stop` does when it says so (asked after every epoch with its seconds)."""
    out_dir = Path(out_dir)
    checkpointer = FileCheckpointer(Path(resume_dir) / "checkpoint.pt") if resume_dir else None
    trained = train_skills(
        open_segments(dataset_dir),
        config,
        checkpointer,
        progress=progress,
        checkpoint_every=checkpoint_every,
        stop_after_epochs=stop_after_epochs,
        should_stop=should_stop,
    )
    trained.model.save(out_dir)
    write_curves(out_dir / "curves.csv", trained.rows)
    if plot:
        plot_curves(out_dir / "curves.png", trained.rows)
    summary = {"dataset": Path(dataset_dir).name, **trained.summary}
    text = json.dumps(summary, indent=1, sort_keys=True) + "\n"
    atomic_write_text(out_dir / "summary.json", text)
    return summary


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
    "loss_reduction": "sum",
    "network_style": "reskill",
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
    resume_dir: Path | None = None,
    should_stop: Callable[[float], bool] | None = None,
) -> Path:
    """The skill artifact of (dataset, config): built once (file lock), verified on every use.

    A build keeps its training state in `resume_dir` (default: beside the artifact, in the
    store) every `checkpoint_every` epochs and when it is stopped early (`stop_after_epochs`, or
    `should_stop` asked after every epoch with its seconds: `TrainingInterrupted`), and resumes
    from it: a time-limited launch keeps it in its results folder (`build_progress`), so that
    the next chunk, on any machine, trains on to the same model.
    """
    dataset_dir = Path(dataset_dir)
    verify(dataset_dir)  # a corrupt dataset is refused before anything is trained on it
    key = skill_key(dataset_dir, config)
    final = store.path(SKILLS_KIND, key)
    kept = resume_dir if resume_dir is not None else final.parent / f".{final.name}.resume"

    def build(tmp: Path) -> None:
        started = time.perf_counter()
        kept.mkdir(parents=True, exist_ok=True)
        train_skill_model(
            dataset_dir,
            config,
            tmp,
            kept,
            progress=progress,
            checkpoint_every=checkpoint_every,
            stop_after_epochs=stop_after_epochs,
            should_stop=should_stop,
            plot=plot,
        )
        shutil.rmtree(kept)
        if progress:
            print(f"skills: built in {time.perf_counter() - started:.1f} s", file=sys.stderr)

    return store.get_or_build(SKILLS_KIND, key, build)


def build_progress(results: Path, model_hash: str) -> Path:
    """Where a results folder keeps the training state of a skill model not finished yet
    (`results/skill-progress/<hash>/checkpoint.pt`: a few MB, committed with the folder)."""
    return Path(results) / "skill-progress" / model_hash


def skill_artifact(
    family: str,
    config: SkillConfig,
    store: ArtifactStore,
    *,
    workers: int = 1,
    progress: bool = True,
) -> Path:
    """The skill artifact of a demonstration family: collects the dataset (`dataset_episodes`,
    `dataset_seed`, with the family's action noise) and trains the skills, each only if missing."""
    dataset = dataset_artifact(
        family,
        store,
        config.dataset_episodes,
        config.dataset_seed,
        workers=workers,
        progress=progress,
    )
    return build_skills(dataset, config, store, progress=progress)
