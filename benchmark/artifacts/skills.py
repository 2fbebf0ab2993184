"""The skill stage of the pipeline: dataset artifact + `SkillConfig` -> skill-model artifact.

    path = build_skills(dataset_dir, config, store)                # the stage itself
    path = skill_artifact("blocks", config, store)                 # dataset first if missing

The artifact lives in `root/skills/<hash>/`, where the hash covers the dataset artifact's hash, the
full resolved `SkillConfig` and `SKILLS_FORMAT_VERSION` (`skill_key`). `ArtifactStore.get_or_build`
builds it once under a file lock (parallel workers wait, then load it) and verifies its manifest on
every use (`CorruptArtifact`). Files:

| file | content |
|---|---|
| `skill_config.json`, `skill_model.pt` | the `SkillModel` (`algorithms.skills.model`) |
| `curves.csv` | per epoch: training loss parts, held-out reconstruction MSE, KL, prior NLL |
| `curves.png` | the same curves as a figure |
| `summary.json` | the split, segment counts, the dataset hash and the final held-out metrics |
| `key.json`, `manifest.json` | written by the store |

The training that writes them is `benchmark.artifacts.skill_training`; its checkpoint is kept in
`root/skills/.<hash>.resume/checkpoint.pt` every few epochs (or in a results folder,
`build_progress`), so a build that was killed resumes from it and ends with the same files as an
uninterrupted one.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from algorithms.skills.config import SkillConfig
from algorithms.skills.model import WEIGHTS_FILE
from benchmark.artifacts.datasets import dataset_artifact
from benchmark.artifacts.skill_training import train_skill_model
from benchmark.artifacts.store import ArtifactStore, verify

SKILLS_KIND = "skills"
"""The artifact-store folder of the skill models."""
SKILLS_FORMAT_VERSION = "2"
"""Part of every skill artifact's key; 2: the flow's `flow_coupling` (ReSkill's coupling, the
new default) and the other fidelity fields were added, so no earlier model is reused."""
WEIGHT_FILES = (WEIGHTS_FILE,)
"""The files of a skill artifact that hold its weights (each run's provenance records their
sha256, and a results folder's copy of the model must hold the same ones)."""
KEY_OMITTED_AT_DEFAULT = {
    "lr_schedule": "constant",
    "batch_norm_stats": "running",
    "batch_norm_recompute_batches": 200,
    "loss_reduction": "sum",
    "network_style": "reskill",
    "min_iterations": None,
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
    on_progress: Callable[[int, int], None] | None = None,
) -> Path:
    """The skill artifact of (dataset, config): built once (file lock), verified on every use.

    A build keeps its training state in `resume_dir` (default: beside the artifact, in the
    store) every `checkpoint_every` epochs and when it is stopped early (`stop_after_epochs`, or
    `should_stop` asked after every epoch with its seconds: `TrainingInterrupted`), and resumes
    from it: a time-limited launch keeps it in its results folder (`build_progress`), so that
    the next chunk, on any machine, trains on to the same model. `on_progress` is told (epochs
    done, epochs in all) after every epoch.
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
            on_progress=on_progress,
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
