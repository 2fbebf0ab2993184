"""Every built-in algorithm runs unchanged on a MetaWorld downstream task (skill methods on skills
learned from the other MetaWorld tasks' expert demonstrations), and SAC on a robosuite task, at a
tiny budget, and the report builds from the runs."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from algorithms.registry import algorithm_names, get_algorithm
from benchmark.__main__ import main
from tests.helpers import TINY_RESKILL_SKILLS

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


def suite(name: str, task: str, algorithms: dict[str, Any]) -> dict[str, Any]:
    return {
        "name": name,
        "tasks": [task],
        "algorithms": algorithms,
        "seeds": [0],
        "budget": 1000,
        "eval": {"interval": 500, "episodes": 1},
    }


def finished_rows(results: Path) -> dict[str, list[dict[str, str]]]:
    """Each run folder's evaluation rows, by algorithm name."""
    rows = {}
    for run in results.iterdir():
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


def test_every_algorithm_on_metaworld_and_sac_on_robosuite_then_the_report(write_suite, tmp_path):
    pytest.importorskip("robosuite")
    artifacts = tmp_path / "artifacts"
    runs = [
        ("metaworld", "metaworld/assembly-v3", BUILT_IN),
        ("robosuite", "robosuite/Lift", {"sac": BUILT_IN["sac"]}),
    ]
    for name, task, algorithms in runs:
        results = tmp_path / name
        path = write_suite(suite(name, task, algorithms), f"{name}.yaml")
        stores = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "1"]
        assert main(["run", str(path), *stores]) == 0
        rows = finished_rows(results)
        assert sorted(rows) == sorted(algorithms)
        for algorithm, evals in rows.items():
            assert [int(r["step"]) for r in evals] == [0, 500, 1000], algorithm
            assert all(0.0 <= float(r["success"]) <= 1.0 for r in evals)
        report = tmp_path / f"report-{name}"
        assert main(["report", str(results), "--out", str(report)]) == 0
        assert (report / "index.html").is_file() and (report / "tables" / "cells.csv").is_file()
    [dataset] = [p for p in (artifacts / "datasets").iterdir() if p.is_dir()]
    assert '"family": "metaworld"' in (dataset / "metadata.json").read_text()
