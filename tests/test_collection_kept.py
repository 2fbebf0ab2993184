"""A collection kept chunk by chunk: stopped between chunks (at a time limit) or killed, it goes
on from its kept chunks to the dataset an uninterrupted build writes; a kept chunk that does not
match its checksum is run again, never used; the cost model counts only what is left."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.artifacts.datasets import dataset_artifact, kept_chunks
from benchmark.artifacts.store import MANIFEST, ArtifactStore
from benchmark.datasets.collection import (
    CollectionStopped,
    keeping_chunks,
    kept_episodes,
    run_in_chunks,
)

runs_seen: list[list[int]] = []


def _square(indices: list[int]) -> list[int]:
    runs_seen.append(list(indices))
    return [i * i for i in indices]


def _collect(episodes: int = 40) -> list[int]:
    return run_in_chunks(_square, lambda indices: indices, episodes, 1, "test", False)


def test_a_stopped_collection_goes_on_from_its_kept_chunks(tmp_path: Path) -> None:
    folder = tmp_path / "chunks"
    runs_seen.clear()
    with (
        keeping_chunks(folder, should_stop=lambda seconds: True),
        pytest.raises(CollectionStopped, match="10 of 40 episodes collected"),
    ):
        _collect()  # 4 chunks of 10: stopped after the first
    assert runs_seen == [list(range(10))] and kept_episodes(folder) == 10
    runs_seen.clear()
    with keeping_chunks(folder):
        assert _collect() == [i * i for i in range(40)]
    assert [r[0] for r in runs_seen] == [10, 20, 30]  # the kept chunk was not run again
    assert kept_episodes(folder) == 40


def test_a_corrupt_kept_chunk_is_run_again(tmp_path: Path) -> None:
    folder = tmp_path / "chunks"
    with keeping_chunks(folder):
        _collect()
    [first] = folder.glob("0000000-*.pkl")
    good = first.read_bytes()
    first.write_bytes(good[:-3] + b"xyz")  # same name, other bytes
    runs_seen.clear()
    with keeping_chunks(folder):
        assert _collect() == [i * i for i in range(40)]
    assert runs_seen == [list(range(10))]  # only the corrupt one, and it was replaced
    assert first.read_bytes() == good  # rewritten from the rerun


def test_a_dataset_stopped_at_its_limit_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    whole = dataset_artifact("blocks", ArtifactStore(tmp_path / "whole"), 60, progress=False)
    store = ArtifactStore(tmp_path / "chunked")
    with pytest.raises(CollectionStopped):
        dataset_artifact("blocks", store, 60, progress=False, should_stop=lambda s: True)
    [chunks] = (tmp_path / "chunked" / "datasets").glob(".*.chunks")
    assert kept_episodes(chunks) == 15  # chunks of 60 // 4 episodes
    assert not list((tmp_path / "chunked" / "datasets").glob("*/" + MANIFEST))
    resumed = dataset_artifact("blocks", store, 60, progress=False)
    assert (resumed / MANIFEST).read_text() == (whole / MANIFEST).read_text()
    assert not kept_chunks(resumed).exists()  # gone once the dataset is in place


def test_the_cost_model_prices_only_the_episodes_not_kept(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from benchmark.cost.builds import Build, build_seconds

    dataset = tmp_path / "datasets" / "0123456789abcdef"
    config = SimpleNamespace(dataset_episodes=40)
    build = Build("datasets", dataset, "blocks", False, "blocks", config, dataset, 1, 1)
    rate = {"episodes_per_s": 2.0}
    assert build_seconds(build, rate, None) == 20.0
    stop_at_once = keeping_chunks(kept_chunks(dataset), should_stop=lambda seconds: True)
    with stop_at_once, pytest.raises(CollectionStopped):
        _collect()
    assert build_seconds(build, rate, None) == 15.0  # 30 of 40 episodes left
