"""Report generation time: 5 algorithms × 10 tasks × 10 seeds × 50 evaluations, at rliable's
recommended bootstrap replicates (50,000 for aggregate CIs, 2,000 for profiles and P(X > Y)).

Target (the issue's): under 30 s on the development machine (2 cores). The results folder is the
tests' synthetic one (`tests/synthetic_results.py`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from benchmark.report import ReportOptions, generate_report
from benchmark.report.aggregates import AGGREGATE_REPS, PROFILE_REPS
from tests.synthetic_results import (
    SyntheticSuite,
    default_tasks,
    level_curve,
    synthetic_lookup,
    write_synthetic_results,
)

TARGET_S = 30.0
ALGORITHMS = ["sac", "spirl", "reskill", "dsr", "dsr_flat"]
TASKS = default_tasks(10)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    levels = {a: 0.3 + 0.1 * i for i, a in enumerate(ALGORITHMS)}
    suite = SyntheticSuite(
        "bench", TASKS, ALGORITHMS, range(10), level_curve(levels, noise=0.15), evaluations=50
    )
    return write_synthetic_results(tmp_path_factory.mktemp("results") / "bench", suite)


def test_report_generation_time(benchmark: Any, results: Path, tmp_path: Path) -> None:
    options = ReportOptions(
        reps=AGGREGATE_REPS, profile_reps=PROFILE_REPS, lookup=synthetic_lookup(TASKS)
    )
    runs = iter(range(100))

    def generate() -> float:
        start = time.perf_counter()
        generate_report(results, tmp_path / f"out{next(runs)}", options)
        return time.perf_counter() - start

    seconds = benchmark.pedantic(generate, rounds=1, iterations=1)
    benchmark.extra_info["cells"] = len(ALGORITHMS) * len(TASKS) * 10
    benchmark.extra_info["seconds"] = seconds
    assert seconds < TARGET_S, f"report took {seconds:.1f} s, target {TARGET_S} s"
