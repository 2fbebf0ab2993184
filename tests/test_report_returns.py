"""The report's evaluation returns on success-scored tasks: each run's final return by the
final-score rule, averaged over finished runs only, a curve per method, and nothing for a suite
without a success-scored task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmark.report import ReportOptions, ReportOutput, generate_report, load_results
from benchmark.report.context import ReportContext
from benchmark.report.sections.returns import returns_on_success_tasks
from benchmark.store import format_eval_rows, read_eval_rows
from benchmark.tasks.base import Score
from tests.synthetic_results import (
    SyntheticSuite,
    SyntheticTask,
    level_curve,
    synthetic_lookup,
    write_synthetic_results,
)

FAST = {"reps": 200, "profile_reps": 50, "task_reps": 200, "curve_reps": 50}
SUCCESS = SyntheticTask("synthetic/succ", Score("success", 0.0, 1.0))
RETURN = SyntheticTask("synthetic/ret", Score("return", -100.0, 0.0))
OFFSET = {"sac": 10.0, "ppo": 50.0}


def known_return(method: str, seed: int, step: int) -> float:
    """The return written at each evaluation: offset + 100·seed + step / 1000."""
    return OFFSET[method] + 100.0 * seed + step / 1000.0


def _set_returns(results: Path, task: str) -> None:
    """Rewrite the return column of every run folder of `task` with `known_return`."""
    prefix_of = {m: f"{m}-{task.replace('/', '_')}-s" for m in OFFSET}
    for folder in results.iterdir():
        method = next((m for m, p in prefix_of.items() if folder.name.startswith(p)), None)
        if method is None:
            continue
        seed = int(folder.name.removeprefix(prefix_of[method]).split("-")[0])
        evals = folder / "evals.csv"
        rows = read_eval_rows(evals)
        for row in rows:
            row["return"] = known_return(method, seed, int(row["step"]))
        evals.write_text(format_eval_rows(rows))


def _report(
    root: Path, tasks: list[SyntheticTask], statuses: dict[tuple[str, str, int], str] | None = None
) -> ReportOutput:
    suite = SyntheticSuite(
        root.name,
        tasks,
        list(OFFSET),
        [0, 1, 2],
        level_curve({"sac": 0.0, "ppo": 0.0}, noise=0.0),
        evaluations=5,
        statuses=statuses or {},
    )
    results = write_synthetic_results(root / "results", suite)
    _set_returns(results, SUCCESS.name)
    options = ReportOptions(lookup=synthetic_lookup(tasks), **FAST)
    return generate_report(results, root / "report", options)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> ReportOutput:
    """sac and ppo on a success-scored and a return-scored task; ppo's seed 2 on the success
    task is unfinished (its first evaluations are written and must not count)."""
    root = tmp_path_factory.mktemp("returns")
    return _report(root, [SUCCESS, RETURN], {("ppo", SUCCESS.name, 2): "unfinished"})


def test_final_return_is_the_mean_over_finished_runs_of_their_last_three_returns(
    report: ReportOutput,
) -> None:
    rows = {r["method"]: r for r in report.tables["eval_returns"].records()}
    # steps 0..4000; the last 3 evaluations' mean step / 1000 is 3
    sac = np.mean([known_return("sac", s, 3000) for s in (0, 1, 2)])
    ppo = np.mean([known_return("ppo", s, 3000) for s in (0, 1)])
    assert (rows["sac"]["runs"], rows["sac"]["final_return"]) == (3, pytest.approx(sac))
    assert (rows["ppo"]["runs"], rows["ppo"]["cells"]) == (2, 3)
    assert rows["ppo"]["final_return"] == pytest.approx(ppo)
    assert rows["sac"]["final_return_ci_low"] <= sac <= rows["sac"]["final_return_ci_high"]


def test_the_change_is_each_runs_final_return_less_its_own_step_0_return(
    report: ReportOutput,
) -> None:
    rows = {r["method"]: r for r in report.tables["eval_returns"].records()}
    # every run's final return is its step-0 return (offset + 100·seed) plus 3
    assert rows["sac"]["start_return"] == pytest.approx(OFFSET["sac"] + 100.0)
    assert rows["ppo"]["start_return"] == pytest.approx(OFFSET["ppo"] + 50.0)
    for method in OFFSET:
        change = rows[method]
        assert change["change"] == pytest.approx(3.0)
        # paired: the seeds' spread of 100 per seed cancels, so the interval is the point
        assert change["change_ci_low"] == pytest.approx(3.0)
        assert change["change_ci_high"] == pytest.approx(3.0)


def test_only_success_scored_tasks_get_returns(report: ReportOutput) -> None:
    tasks = {r["task"] for r in report.tables["eval_returns"].records()}
    assert tasks == {SUCCESS.name}


def test_the_returns_figure_and_table_are_in_the_report(report: ReportOutput) -> None:
    assert (report.out / "figures" / "eval_returns.png").is_file()
    text = report.markdown.read_text()
    assert "## Evaluation returns on success-scored tasks" in text
    assert "†2/3 seeds" in text.split("## Evaluation returns")[1].split("##")[0]


def test_a_suite_without_success_scored_tasks_has_no_returns_section(tmp_path: Path) -> None:
    suite = SyntheticSuite("ret-only", [RETURN], list(OFFSET), [0], level_curve(OFFSET), 3)
    results = load_results(write_synthetic_results(tmp_path, suite), synthetic_lookup([RETURN]))
    context = ReportContext.create(
        results, ReportOptions(lookup=synthetic_lookup([RETURN]), **FAST)
    )
    section = returns_on_success_tasks(context)
    assert (section.blocks, section.tables, section.figures) == ((), (), ())
