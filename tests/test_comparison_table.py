"""`scripts/comparison_table.py`: the findings pages' per-seed table, from a results folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.helpers import load_script
from tests.synthetic_results import SyntheticSuite, SyntheticTask, write_synthetic_results


def _curve(method: str, task: str, seed: int, steps: np.ndarray) -> np.ndarray:
    """Return = seed + evaluation index (0 at step 0 for seed 0)."""
    return np.asarray(seed + np.arange(len(steps)), dtype=float)


def test_the_table_holds_each_finished_cells_last_k_mean_and_its_step_0(tmp_path: Path) -> None:
    suite = SyntheticSuite(
        name="t",
        tasks=[SyntheticTask("synthetic/a", None), SyntheticTask("synthetic/b", None)],
        algorithms=["sac", "ppo"],
        seeds=[0, 1],
        curve=_curve,
        evaluations=5,
        statuses={("ppo", "synthetic/b", 1): "unfinished", ("sac", "synthetic/a", 1): "failed"},
    )
    results = write_synthetic_results(tmp_path / "results", suite)
    table, finished = load_script("comparison_table").markdown_table(results, last_k=3)
    lines = table.splitlines()
    assert lines[0] == "| method | a | b |"
    # seed 0: evaluations 0..4, last 3 mean 3, step 0 is 0 (not shown); seed 1: 1..5, mean 4 (1)
    assert lines[2] == "| sac | 3.00, – | 3.00, 4.00 (1.00) |"
    assert lines[3] == "| ppo | 3.00, 4.00 (1.00) | 3.00, – |"
    assert finished == 6
