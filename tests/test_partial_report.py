"""A partial suite in `status` and the report: "partial: N of M cells", the cells not finished
named with their states, partial groups marked in the tables, aggregates over unequal groups
restricted within a method and marked between methods; a complete suite says complete, unmarked."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from benchmark.__main__ import main
from benchmark.report import ReportOptions, ReportOutput, generate_report
from tests.synthetic_results import (
    SyntheticSuite,
    default_tasks,
    synthetic_lookup,
    write_synthetic_results,
)

FAST = {"reps": 200, "profile_reps": 50, "task_reps": 200, "curve_reps": 50}
TASKS = default_tasks(2)  # synthetic/task-0 (return-normalised), synthetic/task-1 (success)
OFFSET = {"sac": 0.5, "ppo": 0.3, "dsr": 0.6}


def curve(method: str, task: str, seed: int, steps: np.ndarray) -> np.ndarray:
    """The same scores on every task: offset + 0.1·seed + 0.01 per evaluation."""
    return np.asarray(OFFSET[method] + 0.1 * seed + 0.01 * np.arange(len(steps)), dtype=float)


def _results(root: Path, statuses: dict[tuple[str, str, int], str], algorithms=("sac", "ppo")):
    suite = SyntheticSuite(
        root.name, TASKS, list(algorithms), [0, 1, 2], curve, evaluations=4, statuses=statuses
    )
    return write_synthetic_results(root, suite)


def _report(results: Path, out: Path) -> ReportOutput:
    return generate_report(results, out, ReportOptions(lookup=synthetic_lookup(TASKS), **FAST))


def _folder(results: Path, method: str, task: str, seed: int) -> str:
    (cell,) = [
        c
        for c in json.loads((results / "suite.json").read_text())["cells"]
        if (c["algorithm"], c["task"], c["seed"]) == (method, task, seed)
    ]
    return str(cell["folder"])


MISSING = ("ppo", "synthetic/task-1", 2)


@pytest.fixture(scope="module")
def one_missing(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ReportOutput]:
    """12 planned cells (sac, ppo × 2 tasks × 3 seeds), ppo's seed 2 on task-1 not started."""
    root = tmp_path_factory.mktemp("partial")
    results = _results(root / "partial", {MISSING: "missing"})
    return results, _report(results, root / "report")


@pytest.fixture(scope="module")
def complete(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ReportOutput]:
    root = tmp_path_factory.mktemp("complete")
    results = _results(root / "complete", {})
    return results, _report(results, root / "report")


def test_status_says_partial_and_names_the_missing_cell(one_missing, capsys) -> None:  # type: ignore[no-untyped-def]
    results, _ = one_missing
    folder = _folder(results, *MISSING)
    assert main(["status", str(results)]) == 0
    out = capsys.readouterr().out
    assert "partial: 11 of 12 cells (not finished, per method × task:)" in out
    assert f"  ppo on synthetic/task-1: 2 of 3 seeds finished: seed 2 not started ({folder})" in (
        out.splitlines()
    )
    assert main(["status", str(results), "--json"]) == 0
    states = {c["folder"]: c["state"] for c in json.loads(capsys.readouterr().out)}
    assert states[folder] == "not started"
    assert sum(s == "finished" for s in states.values()) == 11


def test_status_of_a_complete_suite(complete, capsys) -> None:  # type: ignore[no-untyped-def]
    results, _ = complete
    assert main(["status", str(results)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "complete: 12 of 12 cells"
    assert "partial" not in out


def test_report_says_partial_and_names_the_missing_cell(one_missing) -> None:  # type: ignore[no-untyped-def]
    results, report = one_missing
    folder = _folder(results, *MISSING)
    markdown = report.markdown.read_text()
    assert markdown.startswith("# Report: suite partial (partial: 11 of 12 cells)\n")
    assert "\npartial: 11 of 12 cells finished. The suite has not finished" in markdown
    row = f"| ppo | synthetic/task-1 | 2 of 3 seeds finished | seed 2 not started ({folder}) |"
    assert row in markdown
    html = report.index.read_text()
    assert "<p>partial: 11 of 12 cells finished." in html and folder in html
    source = json.loads((report.out / "source.json").read_text())["cells"]
    assert source["completeness"] == "partial: 11 of 12 cells" and not source["complete"]
    assert (source["finished"], source["planned"]) == (11, 12)
    assert [(c["folder"], c["state"]) for c in source["not_finished"]] == [(folder, "not started")]
    with (report.out / "tables" / "cells.csv").open() as handle:
        states = {r["folder"]: r["state"] for r in csv.DictReader(handle)}
    assert states[folder] == "not started" and list(states.values()).count("finished") == 11


def test_the_group_with_fewer_seeds_is_marked(one_missing) -> None:  # type: ignore[no-untyped-def]
    _, report = one_missing
    rows = {
        (r[0], r[1]): r
        for r in _markdown_rows(report.markdown.read_text(), "| method | task | mean [95% CI]")
    }
    assert rows[("ppo", "synthetic/task-1")][2].endswith(" †2/3 seeds")
    assert rows[("ppo", "synthetic/task-1")][3] == "2/3"
    unmarked = [key for key in rows if key != ("ppo", "synthetic/task-1")]
    assert len(unmarked) == 3 and not any("†" in rows[key][2] for key in unmarked)
    assert "†n/m seeds: from the n seeds finished of the m the suite plans" in (
        report.markdown.read_text()
    )


def test_aggregates_over_unequal_groups_are_restricted_and_marked(one_missing) -> None:  # type: ignore[no-untyped-def]
    _, report = one_missing
    # ppo: every task keeps the seeds task-1 has (0, 1): final score 0.3 + 0.1·seed + 0.02
    assert report.aggregates["ppo"]["Mean"].estimate == pytest.approx(0.3 + 0.05 + 0.02)
    assert report.aggregates["sac"]["Mean"].estimate == pytest.approx(0.5 + 0.1 + 0.02)
    counts = {
        r["method"]: (r["runs_per_task"], r["seeds_planned"])
        for r in report.tables["aggregates"].records()
    }
    assert counts == {"sac": (3, 3), "ppo": (2, 3)}
    markdown = report.markdown.read_text()
    aggregates = {r[0]: r for r in _markdown_rows(markdown, "| method | runs × tasks |")}
    assert aggregates["ppo"][1] == "2 × 2 †2/3 seeds" and aggregates["sac"][1] == "3 × 2"
    assert "Partial suite: each method's aggregates take the same number of runs" in markdown
    (pair,) = _markdown_rows(markdown, "| X | Y | P(X > Y) [95% CI] |")
    assert pair[:2] == ["sac", "ppo"] and pair[2].endswith(" †3 vs 2 runs per task")
    (poi,) = report.tables["probability_of_improvement"].records()
    assert (poi["runs_x"], poi["runs_y"]) == (3, 2)


def test_a_group_without_finished_seeds_shows_as_missing(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    lost = {("dsr", "synthetic/task-0", s): k for s, k in enumerate(["failed", "unfinished"])}
    lost[("dsr", "synthetic/task-0", 2)] = "missing"
    results = _results(tmp_path / "lost", lost, algorithms=("sac", "dsr"))
    report = _report(results, tmp_path / "report")
    markdown = report.markdown.read_text()
    final = {(r[0], r[1]): r for r in _markdown_rows(markdown, "| method | task | mean [95% CI]")}
    assert final[("dsr", "synthetic/task-0")][2] == "missing (0/3 seeds)"
    aggregates = {r[0]: r for r in _markdown_rows(markdown, "| method | runs × tasks |")}
    assert aggregates["dsr"][1:] == ["missing (0/3 seeds on synthetic/task-0)", *["–"] * 4]
    assert "dsr" not in report.aggregates
    (group,) = _markdown_rows(markdown, "| method | task | seeds |")
    assert group[2] == "0 of 3 seeds finished"
    assert "seed 0 failed: synthetic failure: NaN in loss (at step 1000)" in group[3]
    assert "seed 1 interrupted at step 1,000" in group[3] and "seed 2 not started" in group[3]

    # status tells an interrupted run from a running one by its last write
    old = time.time() - 3600
    unfinished = results / _folder(results, "dsr", "synthetic/task-0", 1)
    for path in unfinished.iterdir():
        os.utime(path, (old, old))
    assert main(["status", str(results)]) == 0
    out = capsys.readouterr().out
    assert "partial: 9 of 12 cells" in out
    assert f"seed 1 interrupted at step 1,000 ({unfinished.name})" in out


def test_a_complete_report_says_complete_with_no_marks(complete) -> None:  # type: ignore[no-untyped-def]
    _, report = complete
    markdown = report.markdown.read_text()
    assert markdown.startswith("# Report: suite complete\n")
    assert "\ncomplete: 12 of 12 cells finished.\n" in markdown
    assert "†" not in markdown and "partial" not in markdown.lower()
    assert "Cells not finished" not in markdown
    source = json.loads((report.out / "source.json").read_text())["cells"]
    assert source["complete"] and source["not_finished"] == []


def _markdown_rows(markdown: str, header: str) -> list[list[str]]:
    """The body rows of the first Markdown table whose header line starts with `header`."""
    lines = markdown.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split(" | ")])
    return rows


def test_each_cells_commit_is_listed_and_a_method_on_two_commits_is_flagged(tmp_path):
    results = _results(tmp_path / "mixed", {})
    resumed = results / _folder(results, "sac", "synthetic/task-0", 1)
    provenance = json.loads((resumed / "provenance.json").read_text())
    other = {**provenance["sessions"][0], "git": {"sha": "ab" * 20, "dirty": False}}
    provenance["sessions"].append(other)  # resumed on other code
    (resumed / "provenance.json").write_text(json.dumps(provenance))
    output = _report(results, tmp_path / "out")
    with (output.out / "tables" / "cells.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    commits = {row["folder"]: row["commit"] for row in rows}
    # the platform each cell ran on (the synthetic sessions record none)
    assert {row["platform"] for row in rows if row["status"] == "done"} == {"unknown"}
    assert commits[resumed.name] == "000000000000 + abababababab"
    assert {c for f, c in commits.items() if f != resumed.name} == {"000000000000"}
    text = (tmp_path / "out" / "report.md").read_text()
    assert "Mixed code: sac ran more than one commit" in text
    assert "ppo" not in text.split("Mixed code:")[1].split("\n")[0]


def test_a_sweep_task_with_only_its_base_is_named_in_the_legend() -> None:
    """A partial sweep: one task has sweep points, the other only its base run; the base line of
    the second is in the legend under its task's name, so no line on the figure is unlabelled."""
    import matplotlib.pyplot as plt

    from benchmark.report.aggregates import Interval
    from benchmark.report.figures import SweepPoint, _sweep_axis

    iv = Interval(1.0, 0.5, 1.5)
    points = [SweepPoint({"c": c}, {"push": iv}, None) for c in (0.2, 0.6)]
    base = {"push": Interval(2.0, 1.0, 3.0), "cleanup": Interval(3.0, 2.0, 4.0)}
    colors = {"push": (0.0, 0.0, 1.0), "cleanup": (1.0, 0.0, 0.0)}
    fig, ax = plt.subplots()
    try:
        _sweep_axis(ax, "c", True, points, ["push", "cleanup"], colors, base)
        _, labels = ax.get_legend_handles_labels()
    finally:
        plt.close(fig)
    assert sorted(labels) == ["cleanup (base only: no sweep point yet)", "push"]
