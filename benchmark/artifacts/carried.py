"""The skill models a results folder carries, so that the folder alone resumes its suite.

    results/<suite>/skills/<hash>/     a copy of artifacts/skills/<hash>/ (manifest, weights,
                                       key.json, summary and curves; never the dataset)

When a cell first uses a skill model, the runner copies the store's model into its results folder
(`carry`): atomically, verified, and only once; a copy already there must hold the same weights,
or the cell is refused (`DifferentSkillModel`): one results folder never mixes two models of one
hash. A launch with a store that lacks a planned model takes the results folder's copy instead of
training it (`import_carried`), verified against its manifest: a corrupt copy is refused with
`CorruptArtifact` naming it, never used. A dataset is needed only to train a model, so a dataset
all of whose models are in the store or carried is not collected (`ArtifactPlan.missing`).
"""

from __future__ import annotations

from pathlib import Path

from benchmark.artifacts.skills import SKILLS_KIND, WEIGHT_FILES
from benchmark.artifacts.store import (
    MANIFEST,
    ArtifactStore,
    copy_artifact,
    read_manifest,
    verify,
)


class DifferentSkillModel(RuntimeError):
    """A results folder's copy of a skill model holds other weights than the store's model of
    the same hash."""


def carried_copy(results: Path, model_hash: str) -> Path:
    """Where a results folder keeps its copy of a skill model.

    Args:
        results: the results folder.
        model_hash: the model's hash (its folder name in the artifact store).

    Returns:
        `results/skills/<hash>` (which need not exist).
    """
    return Path(results) / SKILLS_KIND / model_hash


def is_carried(results: Path | None, model_hash: str) -> bool:
    """Whether a results folder holds a (finished) copy of a skill model; False for no folder."""
    return results is not None and (carried_copy(results, model_hash) / MANIFEST).exists()


def weight_digests(model: Path) -> dict[str, str]:
    """The sha256 of a skill model's weights file(s), as its manifest records them.

    Args:
        model: a skill-model artifact folder.

    Returns:
        sha256 by file name (`benchmark.artifacts.skills.WEIGHT_FILES`).

    Raises:
        CorruptArtifact: its manifest is unreadable.
    """
    manifest = read_manifest(model)
    return {name: manifest[name] for name in WEIGHT_FILES if name in manifest}


def import_carried(store: ArtifactStore, model: Path, results: Path) -> bool:
    """Take the results folder's copy of a skill model into a store that lacks it.

    Args:
        store: the artifact store.
        model: the model's folder in that store (named by its hash).
        results: the results folder.

    Returns:
        Whether it was imported (False: the store has it already, or the folder carries none).

    Raises:
        CorruptArtifact: the copy does not match its manifest (the error names it).
    """
    if (model / MANIFEST).exists() or not is_carried(results, model.name):
        return False
    store.import_artifact(SKILLS_KIND, carried_copy(results, model.name))
    return True


def carry(model: Path, results: Path) -> Path:
    """Copy a store's skill model into the results folder, or check the copy there.

    Args:
        model: the model's folder in the artifact store (verified).
        results: the results folder.

    Returns:
        The results folder's copy (verified).

    Raises:
        CorruptArtifact: the copy there does not match its manifest.
        DifferentSkillModel: the copy there holds other weights than `model`.
    """
    copy = carried_copy(results, model.name)
    if not copy.exists():
        copy_artifact(model, copy)  # a run beside this one may have copied it first: checked
    verify(copy)
    ours, theirs = weight_digests(model), weight_digests(copy)
    if ours != theirs:
        raise DifferentSkillModel(
            f"{copy} holds skill model {model.name} with weights {_digests(theirs)}, but the "
            f"artifact store's model of that hash ({model}) has {_digests(ours)}: a results "
            "folder keeps one model per hash. Use an artifact store without this model (the "
            "copy is imported from the results folder) or a new results folder"
        )
    return copy


def _digests(digests: dict[str, str]) -> str:
    named = [f"{name} sha256 {digest}" for name, digest in sorted(digests.items())]
    return ", ".join(named) or "none"
