"""SAC learns: on gym/Pendulum-v1 its evaluation return rises well above a random policy's within
6,000 env steps (seed 0, the published defaults except learning_starts 1,000). A learning check:
marked slow (about 2 minutes on 2 cores), run by `tox -e slow`; the golden test pins SAC's numbers
in the default run."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.__main__ import main
from benchmark.store import read_eval_rows
from benchmark.tasks import get_task


@pytest.mark.slow
def test_sac_beats_random_on_pendulum(write_suite, tmp_path: Path):
    suite = {
        "name": "sac-learning",
        "tasks": ["gym/Pendulum-v1"],
        "algorithms": {"sac": {"learning_starts": 1000}},
        "seeds": [0],
        "budget": 6000,
        "eval": {"interval": 2000, "episodes": 5},
    }
    results = tmp_path / "results"
    assert main(["run", str(write_suite(suite)), "--results", str(results), "--workers", "1"]) == 0
    [folder] = [p for p in results.iterdir() if p.is_dir()]
    rows = read_eval_rows(folder / "evals.csv")
    score = get_task("gym/Pendulum-v1").score
    assert score is not None
    random_return = score.low  # measured mean return of a uniform random policy (about -1208)
    final = rows[-1]["return"]
    # "well above random": at least half of the way from random to the reward's upper bound (0)
    assert final > random_return / 2, (
        f"SAC's final eval return {final:.0f} (random {random_return:.0f})"
    )
    assert final > rows[0]["return"] + 300, "no clear improvement over the untrained policy"
