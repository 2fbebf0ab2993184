"""Demonstration datasets: the format's round trip and checks, and a data family from an installed
package (entry-point group `benchmark.data_families`) collected and trained on by the CLI."""

from __future__ import annotations

import ast
import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from benchmark.__main__ import main
from benchmark.datasets.families import DATA_FAMILIES, ENTRY_POINT_GROUP, data_family_names
from benchmark.datasets.format import (
    EPISODE_BOUNDS,
    Demonstrations,
    Episode,
    InvalidDataset,
    read_dataset,
    write_dataset,
)

REPO = Path(__file__).resolve().parent.parent

TOY_FAMILY = """
import numpy as np

from benchmark.datasets.families import DataFamily, register_data_family
from benchmark.datasets.format import Demonstrations, Episode


def collect(episodes, seed, *, noise, workers, progress):
    rng = np.random.default_rng(seed)
    kept = [
        Episode(
            i,
            0,
            True,
            rng.normal(size=(15, 3)).astype(np.float32),
            rng.uniform(-1, 1, size=(15, 2)).astype(np.float32),
        )
        for i in range(episodes)
    ]
    return Demonstrations(kept, 3, 2, {"steps": 15 * episodes})


def dataset_key(episodes, seed, noise):
    return {"kind": "toy-demos", "episodes": episodes, "seed": seed, "noise": noise}


register_data_family(DataFamily("toy", collect, dataset_key, 6, "", "Toy", "random actions"))
"""


def _episodes(lengths: list[int], obs_dim: int = 3, act_dim: int = 2) -> list[Episode]:
    rng = np.random.default_rng(0)
    return [
        Episode(
            i,
            i % 2,
            bool(i % 3),
            rng.normal(size=(n, obs_dim)).astype(np.float32),
            rng.normal(size=(n, act_dim)).astype(np.float32),
        )
        for i, n in enumerate(lengths)
    ]


def test_dataset_round_trip(tmp_path: Path) -> None:
    kept = _episodes([4, 7, 1])
    write_dataset(tmp_path, Demonstrations(kept, 3, 2, {"note": "x"}))
    data = read_dataset(tmp_path)
    np.testing.assert_array_equal(data.episode_bounds, [[0, 4], [4, 11], [11, 12]])
    np.testing.assert_array_equal(data.episode_info, [[0, 0, 0], [1, 1, 1], [2, 0, 1]])
    np.testing.assert_array_equal(data.actions[4:11], kept[1].actions)
    assert data.observations.dtype == np.float32 and data.metadata == {"note": "x"}
    write_dataset(tmp_path / "empty", Demonstrations([], 3, 2))
    empty = read_dataset(tmp_path / "empty")
    assert empty.observations.shape == (0, 3) and empty.episode_bounds.shape == (0, 2)


def test_inconsistent_dataset_is_refused(tmp_path: Path) -> None:
    write_dataset(tmp_path, Demonstrations(_episodes([4, 7]), 3, 2))
    np.save(tmp_path / EPISODE_BOUNDS, np.array([[0, 4], [5, 11]], dtype=np.int64))
    with pytest.raises(InvalidDataset, match="do not tile"):
        read_dataset(tmp_path)
    (tmp_path / "metadata.json").write_text(json.dumps({"format_version": 99}))
    with pytest.raises(InvalidDataset, match="format version 99"):
        read_dataset(tmp_path)


@pytest.fixture
def toy_family(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An installed distribution declaring the data family "toy" (the registry as if this
    process had just started with it installed; restored afterwards)."""
    site = tmp_path / "site"
    info = site / "toy_family-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-family\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\ntoy = toy_data_family\n")
    (site / "toy_data_family.py").write_text(textwrap.dedent(TOY_FAMILY))
    data_family_names()  # built-ins in first, so that only the plugin loads again
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(DATA_FAMILIES, "_entries", dict(DATA_FAMILIES._entries))
    monkeypatch.setattr(DATA_FAMILIES, "_plugins_loaded", False)
    monkeypatch.setattr(DATA_FAMILIES, "plugin_failures", [])
    monkeypatch.delitem(sys.modules, "toy_data_family", raising=False)


def test_external_family_is_listed_collected_and_trained_on(
    toy_family: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert data_family_names() == ["blocks", "hook", "metaworld", "robosuite", "toy"]
    with pytest.raises(SystemExit):
        main(["dataset", "--help"])
    listing = " ".join(capsys.readouterr().out.split())
    assert "{blocks,hook,metaworld,robosuite,toy}" in listing
    assert "metaworld, robosuite or toy" in listing
    with pytest.raises(SystemExit):
        main(["--help"])
    commands = " ".join(capsys.readouterr().out.split())
    assert "collect a ReSkill / MetaWorld / robosuite / Toy demonstration dataset" in commands

    root = tmp_path / "artifacts"
    assert main(["dataset", "toy", "--root", str(root)]) == 0
    folder = Path(capsys.readouterr().out.strip())
    data = read_dataset(folder)
    assert data.episode_bounds.shape == (6, 2)  # the family's default episodes
    key = {"kind": "toy-demos", "episodes": 6, "seed": 0, "noise": True}
    assert data.metadata == {**key, "steps": 90}  # the key, then what the family adds

    tiny = {"epochs": 1, "batch_size": 4, "flow_hidden": 8, "encoder_hidden": 8}
    sets = [f"--set={k}={v}" for k, v in {**tiny, "decoder_hidden": "[8, 8]"}.items()]
    assert main(["skills", "toy", "--episodes", "6", "--root", str(root), "--quiet", *sets]) == 0
    model = Path(capsys.readouterr().out.strip().splitlines()[-1])
    summary = json.loads((model / "summary.json").read_text())
    assert summary["dataset"] == folder.name and (model / "skill_model.pt").exists()


def test_skill_training_imports_nothing_of_the_harness() -> None:
    """`algorithms/skills/` trains from arrays and a checkpointer: it imports no `benchmark`."""
    for path in sorted((REPO / "algorithms" / "skills").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            assert not any(n.split(".")[0] == "benchmark" for n in names), path
