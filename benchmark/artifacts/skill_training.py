"""Training a skill model into a folder: a dataset artifact + `SkillConfig` -> the model's files.

    summary = train_skill_model(dataset_dir, config, out_dir, resume_dir)

Training (`algorithms.skills.training`) is seeded from `config.seed`, so the same inputs on the
same machine (and thread count) give byte-identical files: `skill_config.json` and
`skill_model.pt` (the `SkillModel`), `curves.csv` and `curves.png` (`skill_curves`) and
`summary.json` (the dataset's hash and the final held-out metrics). With a `resume_dir`, the
training's state (weights, optimisers, LR schedule, RNG state, curves) is kept there in one
self-verifying file (`FileCheckpointer`) every few epochs, and a training that was killed resumes
from it and ends with the same files as an uninterrupted one. The dataset's step arrays are opened
memory-mapped (`benchmark.datasets.format.open_steps`).
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from algorithms.skills.config import SkillConfig
from algorithms.skills.segments import SegmentData
from algorithms.skills.training import train_skills
from benchmark.artifacts.skill_curves import plot_curves, write_curves
from benchmark.datasets.format import open_steps
from benchmark.files import atomic_write_bytes, atomic_write_text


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
    on_progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Train the skill model of `config` on a dataset artifact; write the model, curves and
    summary to `out_dir` and return the summary. With `resume_dir`, a checkpoint is kept there
    every `checkpoint_every` epochs and training resumes from it. `stop_after_epochs` ends this
    session early with `TrainingInterrupted` after that many epochs (for tests and time boxes),
    as `should_stop` does when it says so (asked after every epoch with its seconds);
    `on_progress` is told (epochs done, epochs in all) after every epoch."""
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
        on_progress=on_progress,
    )
    trained.model.save(out_dir)
    write_curves(out_dir / "curves.csv", trained.rows)
    if plot:
        plot_curves(out_dir / "curves.png", trained.rows)
    summary = {"dataset": Path(dataset_dir).name, **trained.summary}
    text = json.dumps(summary, indent=1, sort_keys=True) + "\n"
    atomic_write_text(out_dir / "summary.json", text)
    return summary
