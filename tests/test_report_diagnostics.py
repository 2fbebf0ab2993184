"""The report's training diagnostics: every key a method's runs log, combined over its finished
runs by hand-checkable rules, a figure per method, and a corrupt file named and left out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmark.report import ReportOptions, generate_report
from benchmark.report.sections.diagnostics import combine, read_logged
from benchmark.tasks.base import Score
from tests.synthetic_results import (
    SyntheticSuite,
    SyntheticTask,
    level_curve,
    synthetic_lookup,
    write_synthetic_results,
)

TASKS = [
    SyntheticTask("synthetic/a", Score("return", 0.0, 1.0)),
    SyntheticTask("synthetic/b", None),
]
FAST = {"reps": 200, "profile_reps": 50, "task_reps": 200, "curve_reps": 50}


def _folder(results: Path, algorithm: str, task: str, seed: int) -> Path:
    prefix = f"{algorithm}-{task.replace('/', '_')}-s{seed}-"
    (folder,) = [p for p in results.iterdir() if p.name.startswith(prefix)]
    return folder


def _write(folder: Path, rows: list[dict[str, object]]) -> None:
    (folder / "diagnostics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """sac on two tasks, 3 seeds each, with known diagnostics; ppo logs none; one sac run's file
    is corrupt; one (task b, seed 2) is unfinished and logged a value that must not count."""
    suite = SyntheticSuite(
        "diag",
        TASKS,
        ["sac", "ppo"],
        [0, 1, 2],
        level_curve({"sac": 0.5, "ppo": 0.3}),
        evaluations=4,
        statuses={("sac", "synthetic/b", 2): "unfinished"},
    )
    root = write_synthetic_results(tmp_path_factory.mktemp("diag") / "results", suite)
    for seed in range(3):
        # loss = seed + step / 1000 at steps 1000 and 2000; alpha only at step 2000
        _write(
            _folder(root, "sac", "synthetic/a", seed),
            [
                {"step": 1000, "loss": seed + 1.0},
                {"step": 2000, "loss": seed + 2.0, "alpha": 0.1 * (seed + 1), "note": "text"},
            ],
        )
    _write(_folder(root, "sac", "synthetic/b", 0), [{"step": 1000, "loss": 7.0}])
    (_folder(root, "sac", "synthetic/b", 1) / "diagnostics.jsonl").write_text(
        '{"step": 1000, "loss": 100.0}\n{"step": 2000, "loss": \n'
    )
    _write(_folder(root, "sac", "synthetic/b", 2), [{"step": 1000, "loss": 1000.0}])
    return root


@pytest.fixture(scope="module")
def report(results: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    options = ReportOptions(lookup=synthetic_lookup(TASKS), **FAST)
    return generate_report(results, tmp_path_factory.mktemp("report") / "out", options)


def test_each_key_is_the_mean_min_and_max_over_the_finished_runs_at_each_step(report) -> None:  # type: ignore[no-untyped-def]
    rows = {(r["task"], r["key"], r["step"]): r for r in report.tables["diagnostics"].records()}
    loss_a_2000 = rows[("synthetic/a", "loss", 2000)]
    assert (loss_a_2000["runs"], loss_a_2000["mean"]) == (3, pytest.approx(3.0))
    assert (loss_a_2000["min"], loss_a_2000["max"]) == (2.0, 4.0)
    alpha = rows[("synthetic/a", "alpha", 2000)]
    assert alpha["mean"] == pytest.approx(0.2) and ("synthetic/a", "alpha", 1000) not in rows
    # task b: seed 0 only (seed 1's file is corrupt, seed 2 did not finish)
    assert rows[("synthetic/b", "loss", 1000)]["runs"] == 1
    assert rows[("synthetic/b", "loss", 1000)]["mean"] == 7.0
    assert {r["key"] for r in rows.values()} == {"loss", "alpha"}  # text values are not plotted


def test_a_corrupt_file_is_named_and_left_out(report) -> None:  # type: ignore[no-untyped-def]
    (note,) = [n for n in report.notes if "diagnostics.jsonl" in n]
    assert "sac-synthetic_b-s1-" in note and "line 2" in note
    assert "diagnostics.jsonl left out" in report.markdown.read_text()


def test_a_figure_per_method_that_logged_any(report) -> None:  # type: ignore[no-untyped-def]
    names = {p.name for p in report.figures}
    assert "diagnostics_sac.png" in names and "diagnostics_ppo.png" not in names
    assert (report.out / "figures" / "diagnostics_sac.png").stat().st_size > 0
    assert "## Training diagnostics" in report.markdown.read_text()


def test_read_logged_keeps_finite_numbers_and_rejects_a_row_without_an_integer_step(
    tmp_path: Path,
) -> None:
    path = tmp_path / "diagnostics.jsonl"
    path.write_text(
        '{"step": 5, "a": 1, "b": NaN, "c": true, "d": "x", "e": 2.5}\n\n{"step": 6, "a": 2}\n'
    )
    assert read_logged(path) == {"a": {5: 1.0, 6: 2.0}, "e": {5: 2.5}}
    path.write_text('{"step": 5, "a": 1}\n{"step": "6", "a": 2}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_logged(path)


def test_combine_takes_the_union_of_steps() -> None:
    curve = combine([{"k": {0: 1.0, 10: 3.0}}, {"k": {10: 5.0, 20: 6.0}}, {}], "k")
    assert curve is not None
    assert curve.steps.tolist() == [0, 10, 20] and curve.runs == 2
    np.testing.assert_allclose(curve.mean, [1.0, 4.0, 6.0])
    np.testing.assert_allclose(curve.low, [1.0, 3.0, 6.0])
    np.testing.assert_allclose(curve.high, [1.0, 5.0, 6.0])
    assert combine([{"k": {0: 1.0}}], "other") is None
