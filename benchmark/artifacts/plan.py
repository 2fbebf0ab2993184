"""The artifacts a launch's cells need, named by content hash before any cell runs.

    plan = plan_artifacts(expand(suite), ArtifactStore("artifacts"))
    for model in plan.importable(results):
        import_carried(store, model.path, results)   # what the launcher does first
    for artifact in plan.missing(results):
        build_artifact(artifact, store)              # then this, each once

A skill-based cell needs a skill model, trained on a demonstration dataset of its task's data
family. The plan names each distinct dataset (family, episodes, seed, noise) and each distinct skill
model (dataset + `SkillConfig`) by the folder the artifact store keeps it in (the hashes of
`DataFamily.dataset_key` and `benchmark.artifacts.skills.skill_key`), with the cells that need
it. The launchers build the missing ones before the cells, the cost model prices them, and the
runner loads the one its cell was planned with. A skill model the results folder carries (a copy
in `<results>/skills/<hash>/`, `benchmark.artifacts.carried`) is imported, not trained, and a
dataset all of whose skill models exist or are carried is not collected.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from algorithms.base import AlgorithmConfig
from algorithms.registry import get_algorithm
from algorithms.skills.config import SkillConfig, SkillSelection
from benchmark.artifacts.carried import carry, is_carried
from benchmark.artifacts.datasets import DATASETS_KIND, dataset_artifact, dataset_key
from benchmark.artifacts.skills import SKILLS_KIND, build_progress, build_skills, skill_key
from benchmark.artifacts.store import MANIFEST, ArtifactStore
from benchmark.resolved import ResolvedRun
from benchmark.tasks import TaskSpec, get_task


@dataclass(frozen=True)
class PlannedDataset:
    """A demonstration dataset some cells' skill models are trained on."""

    kind: ClassVar[str] = DATASETS_KIND
    family: str
    episodes: int
    seed: int
    noise: bool
    path: Path
    """Its folder in the artifact store (named by its content hash)."""

    @property
    def hash(self) -> str:
        return self.path.name

    @property
    def what(self) -> str:
        return f"{self.family} demonstrations, {self.episodes:,} episodes"


@dataclass(frozen=True)
class PlannedSkillModel:
    """A skill model some cells use."""

    kind: ClassVar[str] = SKILLS_KIND
    family: str
    preset: str
    config: SkillConfig
    dataset: PlannedDataset
    """The dataset it is trained on."""
    path: Path
    """Its folder in the artifact store (named by its content hash)."""

    @property
    def hash(self) -> str:
        return self.path.name

    @property
    def what(self) -> str:
        config = self.config
        cycles = f" x {config.epoch_cycles} cycles" if config.epoch_cycles > 1 else ""
        at_least = (
            f", at least {config.min_iterations:,} iterations" if config.min_iterations else ""
        )
        return (
            f"{self.preset} skill model on {self.family}, {config.epochs} epochs{cycles}{at_least}"
        )


PlannedArtifact = PlannedDataset | PlannedSkillModel


@dataclass(frozen=True)
class ArtifactPlan:
    """The artifacts of a list of cells and which cells need each."""

    artifacts: tuple[PlannedArtifact, ...]
    """In the order the cells first need them: each dataset just before its first skill model."""
    users: Mapping[Path, tuple[str, ...]]
    """Per artifact folder: the folder names of the cells that need it."""
    skill_models: Mapping[str, PlannedSkillModel]
    """Per cell folder name: the skill model it loads (cells without skills are absent)."""

    def importable(self, results: Path | None) -> list[PlannedSkillModel]:
        """The skill models the store lacks and the results folder carries a copy of.

        Args:
            results: the results folder (None: none, so nothing is importable).

        Returns:
            Those models, in plan order.
        """
        return [
            a
            for a in self.artifacts
            if isinstance(a, PlannedSkillModel) and not _exists(a) and is_carried(results, a.hash)
        ]

    def missing(self, results: Path | None = None) -> list[PlannedArtifact]:
        """The artifacts to build, in build order: those the store lacks (no manifest), less
        the skill models the results folder carries (they are imported) and the datasets all of
        whose skill models are in the store or carried (nothing is left to train on them).

        Args:
            results: the results folder whose carried skill models count (None: none).

        Returns:
            The artifacts to build.
        """
        available = {
            a.path
            for a in self.artifacts
            if isinstance(a, PlannedSkillModel) and (_exists(a) or is_carried(results, a.hash))
        }
        models_on: dict[Path, set[Path]] = defaultdict(set)
        for a in self.artifacts:
            if isinstance(a, PlannedSkillModel):
                models_on[a.dataset.path].add(a.path)
        missing = []
        for a in self.artifacts:
            if isinstance(a, PlannedSkillModel):
                needed = a.path not in available
            else:  # a dataset: only to train the models on it that are not available
                needed = not models_on[a.path] <= available
            if needed and not _exists(a):
                missing.append(a)
        return missing


def _exists(artifact: PlannedArtifact) -> bool:
    return (artifact.path / MANIFEST).exists()


def skill_selection(task: TaskSpec, config: AlgorithmConfig) -> SkillSelection:
    """The skill model a skill-based algorithm's config selects.

    Args:
        task: the cell's task (it must have a demonstration-data family).
        config: the algorithm's validated config (it must have a `skills: SkillSelection`).

    Returns:
        The selection.

    Raises:
        TypeError: the config has no `skills: SkillSelection` field.
        ValueError: the task has no data family to learn skills from.
    """
    selection = getattr(config, "skills", None)
    if not isinstance(selection, SkillSelection):
        raise TypeError(
            f"{type(config).__name__} needs skills but has no `skills: SkillSelection` field"
        )
    if task.data_family is None:
        raise ValueError(
            f"task {task.name!r} has no demonstration-data family to learn skills from"
        )
    return selection


def plan_skill_model(
    family: str, selection: SkillSelection, store: ArtifactStore
) -> PlannedSkillModel:
    """The skill model (and its dataset) a selection names on a data family.

    Args:
        family: the task's data family.
        selection: the algorithm's skill selection.
        store: the artifact store that holds (or will hold) them.

    Returns:
        The planned skill model.
    """
    config = selection.resolve()
    episodes, seed, noise = config.dataset_episodes, config.dataset_seed, True
    data_path = store.path(DATASETS_KIND, dataset_key(family, episodes, seed, noise))
    dataset = PlannedDataset(family, episodes, seed, noise, data_path)
    path = store.path(SKILLS_KIND, skill_key(data_path, config))
    return PlannedSkillModel(family, selection.preset, config, dataset, path)


def plan_artifacts(cells: Sequence[ResolvedRun], store: ArtifactStore) -> ArtifactPlan:
    """The datasets and skill models the cells need.

    A skill-based cell that cannot have skills (no data family, no skill selection) needs
    nothing: it fails at its start, where the runner says why.

    Args:
        cells: the cells to run.
        store: the artifact store the runs take artifacts from.

    Returns:
        The plan.
    """
    artifacts: dict[Path, PlannedArtifact] = {}
    users: dict[Path, list[str]] = defaultdict(list)
    skill_models: dict[str, PlannedSkillModel] = {}
    for cell in cells:
        entry = get_algorithm(cell.algorithm)
        if not entry.cls.needs_skills:
            continue
        task = get_task(cell.task)
        config = entry.config_class.model_validate(cell.algorithm_config)
        try:
            selection = skill_selection(task, config)
        except (TypeError, ValueError):
            continue
        assert task.data_family is not None
        model = plan_skill_model(task.data_family, selection, store)
        for artifact in (model.dataset, model):
            artifacts.setdefault(artifact.path, artifact)
            users[artifact.path].append(cell.folder_name)
        skill_models[cell.folder_name] = model
    return ArtifactPlan(
        tuple(artifacts.values()),
        {path: tuple(names) for path, names in users.items()},
        skill_models,
    )


def build_artifact(
    artifact: PlannedArtifact,
    store: ArtifactStore,
    collectors: int = 1,
    *,
    results: Path | None = None,
    should_stop: Callable[[float], bool] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Build one planned artifact if it is missing (its dataset must be built first, for a skill
    model); the one builder of the launchers and of the runner's fallback.

    Args:
        artifact: the planned dataset or skill model.
        store: the artifact store it goes into.
        collectors: processes a dataset's collection may use (its bytes do not depend on it).
        results: the results folder of the launch: a skill model's training state is kept there
            (`benchmark.artifacts.skills.build_progress`) and the finished model is carried there
            at once (so a chunk that ends before any cell uses it loses nothing).
        should_stop: a skill model's training asks it after every epoch with that epoch's
            seconds, a dataset's collection after every chunk of episodes; True stops it
            (`TrainingInterrupted`, `CollectionStopped`), what it did kept.
        on_progress: told (done, in all) after each of those steps: epochs of a skill model,
            episodes of a dataset.

    Returns:
        Its folder (verified against its manifest).
    """
    if isinstance(artifact, PlannedDataset):
        return dataset_artifact(
            artifact.family,
            store,
            artifact.episodes,
            artifact.seed,
            workers=collectors,
            noise=artifact.noise,
            progress=False,
            should_stop=should_stop,
            on_progress=on_progress,
        )
    resume_dir = build_progress(results, artifact.hash) if results is not None else None
    built = build_skills(
        artifact.dataset.path,
        artifact.config,
        store,
        progress=False,
        resume_dir=resume_dir,
        should_stop=should_stop,
        on_progress=on_progress,
    )
    if results is not None:
        carry(built, results)
    return built
