"""Every built-in algorithm runs unchanged on a MetaWorld downstream task (skill methods on skills
learned from the other MetaWorld tasks' expert demonstrations) and on a robosuite task (skills
learned from the scripted table-top scene; marked slow), at a tiny budget, and the report builds
from the runs."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from algorithms.registry import algorithm_names, get_algorithm
from benchmark.__main__ import main
from tests.helpers import TINY_RESKILL_SKILLS, run_folders

HIERARCHICAL = {
    "skills": {"preset": "reskill", "overrides": TINY_RESKILL_SKILLS},
    "hl_steps_per_epoch": 40,
    "hidden_sizes": [16, 16],
    "train_pi_iters": 5,
    "train_v_iters": 5,
}
BUILT_IN = {
    "dsr": HIERARCHICAL,
    "reskill": HIERARCHICAL,
    "direct_refinement": HIERARCHICAL,
    "direct_refinement_decoder": HIERARCHICAL,
    "no_refinement": HIERARCHICAL,
    "spirl": {
        "skills": {"preset": "spirl", "overrides": {**TINY_RESKILL_SKILLS, "epoch_cycles": 1}},
        "warmup_hl_steps": 5,
        "batch_size": 16,
    },
    "sac": {"learning_starts": 200, "batch_size": 32, "hidden_sizes": [32, 32]},
}


def suite(name: str, task: str, budget: int) -> dict[str, Any]:
    return {
        "name": name,
        "tasks": [task],
        "algorithms": BUILT_IN,
        "seeds": [0],
        "budget": budget,
        "eval": {"interval": 500, "episodes": 1},
    }


def finished_rows(results: Path) -> dict[str, list[dict[str, str]]]:
    """Each run folder's evaluation rows, by algorithm name."""
    rows = {}
    for run in run_folders(results):
        if run.is_dir():
            assert (run / "done.json").exists(), f"{run.name} did not finish"
            with (run / "evals.csv").open() as f:
                rows[run.name.split("-")[0]] = list(csv.DictReader(f))
    return rows


def test_the_built_ins_are_the_algorithms_this_test_runs():
    """A new built-in algorithm must be added to BUILT_IN above (plugins and the algorithms other
    tests register are not run)."""
    built_in = {
        name
        for name in algorithm_names()
        if get_algorithm(name).cls.__module__.startswith("algorithms.")
    }
    assert built_in == set(BUILT_IN)


# robosuite's steps are the slowest (~100/s): half the budget, so two evaluations, not three. Its
# half of the test takes most of the time (its scene's data collection and seven cells), so it
# runs in `tox -e slow`; the default run keeps MetaWorld's, and robosuite's tasks and data
# family have their own tests (tests/test_robosuite_*.py).
FAMILIES = [
    pytest.param("metaworld", "metaworld/assembly-v3", 1000, id="metaworld"),
    pytest.param("robosuite", "robosuite/Lift", 500, id="robosuite", marks=pytest.mark.slow),
]


@pytest.mark.parametrize(("name", "task", "budget"), FAMILIES)
def test_every_algorithm_on_the_family_then_the_report(write_suite, tmp_path, name, task, budget):
    if name == "robosuite":
        pytest.importorskip("robosuite")
    artifacts = tmp_path / "artifacts"
    results = tmp_path / name
    path = write_suite(suite(name, task, budget), f"{name}.yaml")
    # two workers: the seven cells (and the build phase's chains) use both cores of CI
    stores = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "2"]
    assert main(["run", str(path), *stores]) == 0
    rows = finished_rows(results)
    assert sorted(rows) == sorted(BUILT_IN)
    for algorithm, evals in rows.items():
        assert [int(r["step"]) for r in evals] == list(range(0, budget + 1, 500)), algorithm
        assert all(0.0 <= float(r["success"]) <= 1.0 for r in evals)
    report = tmp_path / f"report-{name}"
    assert main(["report", str(results), "--out", str(report)]) == 0
    assert (report / "index.html").is_file() and (report / "tables" / "cells.csv").is_file()
    datasets = [p for p in (artifacts / "datasets").iterdir() if p.is_dir()]
    assert [json.loads((p / "key.json").read_text())["family"] for p in datasets] == [name]
