"""The artifact builds a suite needs (demonstration datasets and skill models) and their cost."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import MANIFEST, ArtifactStore
from benchmark.cost.probe_cache import env_shape
from benchmark.cost.probes import skill_iterations
from benchmark.resolved import ResolvedRun


@dataclass(frozen=True)
class Build:
    """An artifact some cells need: a demonstration dataset or a skill model."""

    kind: str
    """'datasets' or 'skills' (the artifact store's folder)."""
    path: Path
    what: str
    exists: bool
    """Whether it needs no build: it is in the store, or (a skill model) the results folder
    carries it, or (a dataset) every skill model on it is in the store or carried."""
    family: str
    skill_config: Any
    """The `SkillConfig` (of the skill model, or of the first skill model needing the dataset)."""
    dataset: Path
    """The dataset artifact's folder (for a skill model: the one it is trained on)."""
    obs_dim: int
    act_dim: int
    cells: int = 0

    @property
    def hash(self) -> str:
        return self.path.name


def required_builds(
    cells: Sequence[ResolvedRun], store: ArtifactStore, results: Path | None = None
) -> list[Build]:
    """The datasets and skill models the cells need, in the order cells first need them: the
    launch's artifact plan (`benchmark.artifacts.plan`), with what pricing each build takes.

    Args:
        cells: the cells to run.
        store: the artifact store the runs take artifacts from.
        results: the results folder, whose carried skill models are imported, not built (None:
            none).

    Returns:
        One `Build` per artifact, with how many of the cells need it and whether it needs no
        build (`ArtifactPlan.missing`).
    """
    from benchmark.artifacts.plan import PlannedSkillModel, plan_artifacts

    plan = plan_artifacts(cells, store)
    to_build = {a.path for a in plan.missing(results)}
    first_model: dict[Path, PlannedSkillModel] = {}
    for model in plan.skill_models.values():
        first_model.setdefault(model.dataset.path, model)
    task_of = {cell.folder_name: cell.task for cell in cells}
    spaces: dict[str, tuple[int, int]] = {}
    builds = []
    for artifact in plan.artifacts:
        model = artifact if isinstance(artifact, PlannedSkillModel) else first_model[artifact.path]
        task = task_of[plan.users[artifact.path][0]]  # the first cell needing it, as it runs
        if task not in spaces:
            shape = env_shape(task)
            spaces[task] = (int(shape["observation"][0]), int(shape["action"][0]))
        builds.append(
            Build(
                artifact.kind,
                artifact.path,
                artifact.what,
                artifact.path not in to_build,
                family=model.family,
                skill_config=model.config,
                dataset=model.dataset.path,
                obs_dim=spaces[task][0],
                act_dim=spaces[task][1],
                cells=len(plan.users[artifact.path]),
            )
        )
    return builds


def build_seconds(
    build: Build, dataset_rate: Mapping[str, Any] | None, skill_rate: Mapping[str, Any] | None
) -> float | None:
    """A build's estimated seconds (None when a rate it needs is unknown); a dataset's counts
    only the episodes its kept chunks (a collection stopped earlier, on this disk) do not hold.

    Args:
        build: the artifact.
        dataset_rate: the family's `DatasetRate` (as a dict).
        skill_rate: the skill config's `SkillTrainingRate` (as a dict), for a skill model.

    Returns:
        Seconds.
    """
    config = build.skill_config
    if build.kind == "datasets":
        if dataset_rate is None:
            return None
        from benchmark.artifacts.datasets import kept_chunks
        from benchmark.datasets.collection import kept_episodes

        left = max(config.dataset_episodes - kept_episodes(kept_chunks(build.path)), 0)
        return float(left / dataset_rate["episodes_per_s"])
    if skill_rate is None:
        return None
    if (build.dataset / MANIFEST).exists():
        train, val = _dataset_windows(build.dataset, config)
    elif dataset_rate is not None and dataset_rate["kept_lengths"]:
        train, val = _expected_windows(dataset_rate, config)
    else:
        return None
    iterations, validation = skill_iterations(config, train, val)
    return float(
        iterations / skill_rate["iterations_per_s"]
        + config.epochs * validation / skill_rate["validation_segments_per_s"]
    )


def _dataset_windows(dataset: Path, config: Any) -> tuple[list[int], int]:
    """A built dataset's H-step windows as the skill training will split them.

    Args:
        dataset: the dataset artifact's folder.
        config: the `SkillConfig`.

    Returns:
        (window count of each training episode, windows of all validation episodes).
    """
    from benchmark.artifacts.skill_training import open_segments

    data = open_segments(dataset)
    train_eps, val_eps = data.split(config.validation_fraction, config.seed)
    train = data.window_counts(train_eps, config.horizon, config.segment_stride).tolist()
    val = int(data.window_counts(val_eps, config.horizon, config.segment_stride).sum())
    return train, val


def _expected_windows(dataset_rate: Mapping[str, Any], config: Any) -> tuple[list[int], int]:
    """A dataset's H-step windows before it is collected, from its family's collection probe:
    the probe's share of kept episodes, each as long as the probe's average kept one.

    Args:
        dataset_rate: the family's `DatasetRate` (as a dict), with kept episodes.
        config: the `SkillConfig`.

    Returns:
        (window counts of the training episodes, windows of all validation episodes).
    """
    lengths = dataset_rate["kept_lengths"]
    kept = round(config.dataset_episodes * len(lengths) / dataset_rate["episodes"])
    n_val = round(config.validation_fraction * kept)
    if config.validation_fraction > 0 and kept > 1:
        n_val = min(max(n_val, 1), kept - 1)
    windows = _windows(lengths, config)
    mean = sum(windows) / len(windows)
    share = sum(1 for w in windows if w > 0) / len(windows)
    # each training episode as the probe's average one (its window count, or 0 if short)
    if config.epoch_samples == "window_per_episode":
        train = [1] * round((kept - n_val) * share)
    else:
        train = [round(mean * (kept - n_val))]
    return train, round(mean * n_val)


def _windows(lengths: Sequence[int], config: Any) -> list[int]:
    return [max((n - config.horizon) // config.segment_stride + 1, 0) for n in lengths]
