"""The dataset stage of the pipeline: (data family, episodes, seed, noise) -> dataset artifact.

    folder = dataset_artifact("blocks", ArtifactStore("artifacts"), episodes=40_000)

The artifact lives in `root/datasets/<hash>/`, the hash of the family's `dataset_key`; it is
collected once under the store's file lock and written in the layout of
`benchmark.datasets.format`, with the key at the top of its metadata.json. While it is collected,
each finished chunk of episodes is kept in `root/datasets/.<hash>.chunks/`
(`benchmark.datasets.collection.keeping_chunks`), so a collection stopped at a time limit or
killed goes on from there in the next build on the same disk; the folder goes once the dataset
is in place.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import ArtifactStore
from benchmark.datasets.collection import keeping_chunks
from benchmark.datasets.families import get_data_family
from benchmark.datasets.format import write_dataset

DATASETS_KIND = "datasets"
"""The artifact-store folder of the datasets."""


def dataset_key(family: str, episodes: int, seed: int, noise: bool = True) -> dict[str, Any]:
    """The content address of a family's dataset (`DataFamily.dataset_key`)."""
    return get_data_family(family).dataset_key(episodes, seed, noise)


def kept_chunks(dataset: Path) -> Path:
    """The folder of a dataset's kept chunks while it is collected (beside its own folder)."""
    return dataset.with_name(f".{dataset.name}.chunks")


def dataset_artifact(
    family: str,
    store: ArtifactStore,
    episodes: int | None = None,
    seed: int = 0,
    *,
    workers: int = 1,
    noise: bool = True,
    progress: bool = True,
    should_stop: Callable[[float], bool] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Build (or find) a family's dataset artifact; return its folder.

    Args:
        family: a registered data family.
        store: the artifact store.
        episodes: episodes to collect (default: the family's `default_episodes`).
        seed: the collection's seed.
        workers: processes for the collection (the result does not depend on it).
        noise: whether the family's action noise is added.
        progress: show a progress bar.
        should_stop: asked after each chunk of episodes with its seconds; True stops the
            collection (`CollectionStopped`), its chunks kept for the next build.
        on_progress: told (episodes collected, episodes in all) after each chunk.
    """
    entry = get_data_family(family)
    count = entry.default_episodes if episodes is None else episodes
    key = entry.dataset_key(count, seed, noise)
    chunks = kept_chunks(store.path(DATASETS_KIND, key))

    def build(tmp: Path) -> None:
        with keeping_chunks(chunks, should_stop, on_progress):
            data = entry.collect(count, seed, noise=noise, workers=workers, progress=progress)
        write_dataset(tmp, dataclasses.replace(data, metadata={**key, **data.metadata}))

    folder = store.get_or_build(DATASETS_KIND, key, build)
    shutil.rmtree(chunks, ignore_errors=True)
    return folder
