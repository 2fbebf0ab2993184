"""The training-episode log of the hierarchical family: each episode's row carries the mean
refinement weight the algorithm annotated (`TrainContext.annotate_episode`), and a run stopped
mid-epoch and resumed writes exactly the rows of an uninterrupted run."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.plan import expand
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import load_suite
from benchmark.store import read_episode_rows
from tests.helpers import hierarchical_suite


@pytest.mark.parametrize("name", ["reskill", "direct_refinement", "no_refinement"])
def test_hierarchical_episode_rows_carry_the_mean_weight_and_survive_a_stop(
    name, write_suite, tmp_path, artifacts, stop_after_resets
):
    suite = load_suite(
        write_suite(hierarchical_suite([name], ["reskill/place_multigoal"], 400, 200))
    )
    [cell] = expand(suite)
    options = RunOptions(artifacts=artifacts)
    full = run_cell(cell, tmp_path / "full" / cell.folder_name, options=options)
    assert full.status == "done", full.reason
    text = (full.folder / "episodes.csv").read_text()
    assert text.splitlines()[0] == "step,episode,return,length,success,mean_weight"
    rows = read_episode_rows(full.folder / "episodes.csv")
    assert [r["episode"] for r in rows] == list(range(8))  # 50-step episodes, 400 steps
    assert [r["step"] for r in rows] == [50 * (i + 1) for i in range(8)]
    assert all(r["length"] == 50 and r["success"] in (0.0, 1.0) for r in rows)
    weights = np.array([r["mean_weight"] for r in rows], dtype=float)
    assert np.all((weights >= 0) & (weights <= 1))
    if name == "no_refinement":
        assert np.all(weights == 0)
    if name == "direct_refinement":
        assert np.all(weights == 1)
    if name == "reskill":  # the gate, still closed: tiny but not 0
        assert np.all((weights > 0) & (weights < 1e-3))

    folder = tmp_path / "resumed" / cell.folder_name
    first = run_cell(cell, folder, should_stop=stop_after_resets(5), options=options)
    assert first.status == "interrupted" and first.steps == 250
    assert len(read_episode_rows(folder / "episodes.csv")) == 5
    assert run_cell(cell, folder, options=options).status == "done"
    assert (folder / "episodes.csv").read_text() == text
