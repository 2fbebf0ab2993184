"""The suite cost model (`benchmark.cost`, what `benchmark run --dry-run` prints) against reality.

Run with `pytest benchmarks/bench_suite_cost.py -q -s` (about 8 minutes on a loaded 2-core
machine). Two parts:

- `test_training_rates_beside_the_env_alone`: for every registered algorithm on
  reskill/slippery_push (and SAC on gym/Pendulum-v1), the cost probe's training env steps per
  second on one torch thread (steady state with updates, and warm-up) beside the env alone with
  random actions, measured in the same process one after the other; the table is printed.
- `test_predicted_wall_time_matches_the_measured_one`: the dry-run's predicted wall time against
  the measured wall time of `python -m benchmark run` (a fresh process, as a user runs it) for the
  smoke suite (2 workers), one SAC cell and one hierarchical cell (DSR, with its small dataset and
  skill model built in the run) at a few thousand env steps (1 worker); each within ±30%.
  Probes run before the measured runs, into the same (temporary) artifact store.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from algorithms.registry import algorithm_names, get_algorithm
from benchmark.artifacts.store import ArtifactStore
from benchmark.cost import (
    TrainingRates,
    estimate_suite,
    format_duration,
    probe_algorithm,
    probe_env,
)
from benchmark.plan import expand
from benchmark.resolved import ResolvedRun, RunEval
from benchmark.spec import load_suite
from benchmark.tasks import get_task

REPO = Path(__file__).resolve().parent.parent
TASK = "reskill/slippery_push"
TOLERANCE = 0.30

SAC_CELL: dict[str, Any] = {
    "name": "cost_sac",
    "tasks": [TASK],
    "algorithms": {"sac": {"learning_starts": 1000}},
    "seeds": [0],
    "budget": 3000,
    "eval": {"interval": 1000, "episodes": 2},
}
HIERARCHICAL_CELL: dict[str, Any] = {
    "name": "cost_dsr",
    "tasks": ["reskill/table_cleanup"],
    "algorithms": {
        "dsr": {
            "hl_steps_per_epoch": 200,
            "skills": {"preset": "reskill", "overrides": {"dataset_episodes": 400, "epochs": 5}},
        }
    },
    "seeds": [0],
    "budget": 5000,
    "eval": {"interval": 1000, "episodes": 2},
}


def _resolved(algorithm: str, task: str) -> ResolvedRun:
    config = get_algorithm(algorithm).make_config({}, task)
    return ResolvedRun(
        algorithm=algorithm,
        algorithm_config=config.model_dump(mode="json"),
        task=task,
        task_version=get_task(task).version,
        seed=0,
        budget=5000,
        eval=RunEval(interval=1000, episodes=2),
        checkpoint_interval=1000,
        device="cpu",
        variant="base",
        variant_overrides={},
    )


def test_training_rates_beside_the_env_alone() -> None:
    pairs = [(name, TASK) for name in algorithm_names()] + [("sac", "gym/Pendulum-v1")]
    rows = []
    for algorithm, task in pairs:
        try:
            cost = probe_algorithm(_resolved(algorithm, task))
        except Exception as error:  # e.g. an external algorithm that cannot run this task
            rows.append(f"{algorithm:<26} {task:<22} probe failed: {error}")
            continue
        env_rate = probe_env(task)
        rates = TrainingRates.of(cost, env_rate)
        rows.append(
            f"{algorithm:<26} {task:<22} {env_rate:>10,.0f} {rates.steady_steps_per_s:>10,.0f} "
            f"{rates.steady_steps_per_s / env_rate:>6.2f} {rates.warmup_steps_per_s:>10,.0f} "
            f"{rates.eval_steps_per_s:>10,.0f} {cost.probe_s:>6.1f}"
        )
    header = (
        f"{'algorithm':<26} {'task':<22} {'env alone':>10} {'training':>10} {'ratio':>6} "
        f"{'warm-up':>10} {'eval':>10} {'probe s':>6}"
    )
    print("\nenv steps per core second, one torch thread (training: steady state with updates)")
    print("\n".join([header, *rows]))
    assert len(rows) == len(pairs)


def _measure(content: dict[str, Any], folder: Path, workers: int) -> tuple[float, float]:
    """(predicted, measured) wall seconds of running a suite from scratch."""
    folder.mkdir(parents=True, exist_ok=True)
    suite_file = folder / "suite.yaml"
    suite_file.write_text(yaml.safe_dump(content))
    results, store = folder / "results", ArtifactStore(folder / "artifacts")
    estimate = estimate_suite(expand(load_suite(suite_file)), results, store, workers)
    assert all(c.seconds is not None for c in estimate.cells)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "benchmark", "run", str(suite_file), "--results", str(results),
         "--artifacts", str(store.root), "--workers", str(workers)],
        check=True, cwd=REPO, capture_output=True, timeout=3600,
    )  # fmt: skip
    return estimate.wall_seconds(), time.perf_counter() - start


@pytest.mark.usefixtures("one_torch_thread")
def test_predicted_wall_time_matches_the_measured_one(tmp_path: Path) -> None:
    smoke = yaml.safe_load((REPO / "suites/smoke.yaml").read_text())
    cases = [
        ("smoke suite, 4 cells, --workers 2", smoke, 2),
        ("sac, slippery_push, 3000 steps", SAC_CELL, 1),
        ("dsr, table_cleanup, 5000 steps + builds", HIERARCHICAL_CELL, 1),
    ]
    rows, ratios = [], []
    for i, (label, content, workers) in enumerate(cases):
        predicted, measured = _measure(content, tmp_path / f"case{i}", workers)
        ratios.append(measured / predicted)
        rows.append(
            f"{label:<42} {format_duration(predicted):>8} ({predicted:7.1f} s) "
            f"{format_duration(measured):>8} ({measured:7.1f} s) {measured / predicted:6.2f}"
        )
    print(f"\n{'case':<42} {'predicted':>20} {'measured':>20} {'ratio':>6}")
    print("\n".join(rows))
    for ratio, row in zip(ratios, rows, strict=True):
        assert 1 - TOLERANCE <= ratio <= 1 + TOLERANCE, row
