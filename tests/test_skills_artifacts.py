"""The skill stage as an artifact: cache hits, one build under concurrent requests, corruption
detection, determinism, resume after an interrupted build, and the `skills` subcommand."""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path
from typing import Any

import pytest

import benchmark.artifacts.skills as skills
from algorithms.skills.config import resolve_skill_config
from algorithms.skills.training import TrainingInterrupted
from benchmark.artifacts.cli import add_skills_command
from benchmark.artifacts.skills import build_skills
from benchmark.artifacts.store import ArtifactStore, CorruptArtifact
from tests.synthetic_datasets import synthetic_dataset

TINY = {"epochs": 3, "lr": 1e-3, "flow_hidden": 32, "encoder_hidden": 32, "batch_size": 64}


def _build(root: Path, changes: dict[str, Any] | None = None, **kwargs: Any) -> Path:
    store = ArtifactStore(root)
    dataset = synthetic_dataset(store, episodes=80)
    config = resolve_skill_config("reskill", {**TINY, **(changes or {})})
    return build_skills(dataset, config, store, progress=False, plot=False, **kwargs)


def _manifest(path: Path) -> dict[str, str]:
    return json.loads((path / "manifest.json").read_text())


def test_second_request_is_a_cache_hit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = _build(tmp_path)
    assert (first / "curves.csv").exists() and (first / "skill_model.pt").exists()

    def fail(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("rebuilt a cached skill model")

    monkeypatch.setattr(skills, "train_skill_model", fail)
    assert _build(tmp_path) == first
    assert not list(first.parent.glob(".*.resume"))  # the checkpoint folder is cleaned up


def test_same_inputs_same_artifact_and_key_covers_config(tmp_path: Path) -> None:
    a, b = _build(tmp_path / "a"), _build(tmp_path / "b")
    assert a.name == b.name and _manifest(a) == _manifest(b)
    store = ArtifactStore(tmp_path / "a")
    dataset = synthetic_dataset(store, episodes=80)
    other = store.path(
        "skills", skills.skill_key(dataset, resolve_skill_config("reskill", {**TINY, "beta": 1e-3}))
    )
    assert other.name != a.name
    other_data = synthetic_dataset(store, episodes=81)
    assert (
        store.path(
            "skills", skills.skill_key(other_data, resolve_skill_config("reskill", TINY))
        ).name
        != a.name
    )


def test_corrupt_artifact_is_detected(tmp_path: Path) -> None:
    path = _build(tmp_path)
    weights = path / "skill_model.pt"
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(CorruptArtifact, match=r"skill_model\.pt"):
        _build(tmp_path)


@pytest.mark.parametrize("schedule", ["constant", "cosine"])
def test_interrupted_build_resumes_to_the_same_artifact(tmp_path: Path, schedule: str) -> None:
    changes = {"lr_schedule": schedule}
    with pytest.raises(TrainingInterrupted):
        _build(tmp_path / "resumed", changes, checkpoint_every=1, stop_after_epochs=2)
    resume = list((tmp_path / "resumed" / "skills").glob(".*.resume"))
    assert len(resume) == 1 and (resume[0] / "checkpoint.pt").exists()
    resumed = _build(tmp_path / "resumed", changes, checkpoint_every=1)
    straight = _build(tmp_path / "straight", changes)
    assert _manifest(resumed) == _manifest(straight)


def _worker(root: str, barrier: Any, marker: str) -> str:
    original = skills.train_skill_model

    def counted(*args: Any, **kwargs: Any) -> Any:
        with open(marker, "a") as handle:
            handle.write("built\n")
        return original(*args, **kwargs)

    skills.train_skill_model = counted  # type: ignore[assignment]
    store = ArtifactStore(root)
    dataset = synthetic_dataset(store, episodes=80)
    barrier.wait()
    return str(
        build_skills(
            dataset, resolve_skill_config("reskill", TINY), store, progress=False, plot=False
        )
    )


def test_concurrent_requests_build_once(tmp_path: Path) -> None:
    ctx = mp.get_context("spawn")
    marker = tmp_path / "builds.txt"
    with ctx.Manager() as manager:
        barrier = manager.Barrier(2)
        with ctx.Pool(2) as pool:
            results = [
                pool.apply_async(_worker, (str(tmp_path / "store"), barrier, str(marker)))
                for _ in range(2)
            ]
            paths = [r.get(timeout=120) for r in results]
    assert paths[0] == paths[1]
    assert marker.read_text().count("built") == 1


def test_skills_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    add_skills_command(parser.add_subparsers())
    bad = parser.parse_args(["skills", "blocks", "--set", "epochz=1", "--root", str(tmp_path)])
    assert bad.handler(bad) == 2
    assert "epochz" in capsys.readouterr().err
    sets = [f"--set={k}={v}" for k, v in {**TINY, "epochs": 1}.items()]
    args = parser.parse_args(
        ["skills", "blocks", "--episodes", "12", "--root", str(tmp_path), "--quiet", *sets]
    )
    assert args.handler(args) == 0
    path = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert (path / "skill_model.pt").exists() and path.parent.name == "skills"
    key = json.loads((path / "key.json").read_text())
    assert key["config"]["dataset_episodes"] == 12 and key["config"]["flow_hidden"] == 32
