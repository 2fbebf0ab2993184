"""A validated suite expanded into cells: task × algorithm × (base + variant points) × seed.

Each cell is a `ResolvedRun` (algorithm with its full typed config, task and its version, seed,
budget, evaluation protocol, variant label), hashed into its run id, so a cell maps to exactly one
run folder: change anything that affects the run and the id changes; change nothing and the
finished run is found and skipped.
"""

from __future__ import annotations

from typing import Any

from algorithms.registry import get_algorithm
from benchmark.resolved import ResolvedRun, RunEval
from benchmark.spec import Suite
from benchmark.tasks import get_task
from benchmark.variants import BASE_VARIANT, variant_points


def expand(suite: Suite) -> list[ResolvedRun]:
    """All cells of a suite.

    Args:
        suite: a validated suite.

    Returns:
        Its resolved runs in a stable order: task, algorithm, variant point, seed.
    """
    cells = []
    evaluation = RunEval.model_validate(suite.eval.model_dump(mode="json"))
    for task_name in suite.tasks:
        task = get_task(task_name)
        for algo, base_overrides in suite.algorithms.items():
            entry = get_algorithm(algo)
            for label, overrides in _points(suite, algo):
                config = entry.make_config({**base_overrides, **overrides}, task=task_name)
                cells += [
                    ResolvedRun(
                        algorithm=algo,
                        algorithm_config=config.model_dump(mode="json"),
                        task=task_name,
                        task_version=task.version,
                        seed=seed,
                        budget=suite.budget,
                        eval=evaluation,
                        checkpoint_interval=suite.checkpoint.interval or suite.eval.interval,
                        device=suite.device,
                        variant=label,
                        variant_overrides=overrides,
                    )
                    for seed in suite.seeds
                ]
    return cells


def _points(suite: Suite, algorithm: str) -> list[tuple[str, dict[str, Any]]]:
    """(label, overrides) of the base (if the suite runs it) and of every variant point that
    applies to `algorithm`."""
    points: list[tuple[str, dict[str, Any]]] = []
    if suite.include_base:
        points.append((BASE_VARIANT, {}))
    for variant in suite.variants:
        if variant.algorithms is None or algorithm in variant.algorithms:
            points += variant_points(variant)
    return points


def before_first_update(cells: list[ResolvedRun]) -> list[str]:
    """Warnings for cells whose budget ends before their algorithm's first update: their
    evaluations can only score the untrained policy (e.g. a PPO-based skill method whose first
    epoch of acting is longer than the budget).

    Args:
        cells: a suite's cells.

    Returns:
        One line per (algorithm, task, budget, env steps before the first update) that is short.
    """
    short: dict[tuple[str, str, int, int], int] = {}
    for cell in cells:
        entry = get_algorithm(cell.algorithm)
        config = entry.config_class.model_validate(cell.algorithm_config)
        first_update = int(entry.cost_hint.warmup_env_steps(config))
        if cell.budget <= first_update:
            key = (cell.algorithm, cell.task, cell.budget, first_update)
            short[key] = short.get(key, 0) + 1
    return [
        f"{algorithm} on {task} ({count} cells): the budget of {budget:,} env steps ends before "
        f"its first update (after {first:,} env steps of acting): its evaluations score the "
        f"untrained policy"
        for (algorithm, task, budget, first), count in short.items()
    ]
