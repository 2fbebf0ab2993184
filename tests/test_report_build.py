"""The report on synthetic run folders: hand-computed scores and aggregates, statuses, determinism,
and the `report` command."""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
from rliable import metrics

from benchmark.report import ReportOptions, add_report_command, generate_report, load_results
from benchmark.report import aggregates as agg
from benchmark.report.published import reference_lines
from benchmark.tasks.base import Reference, Score
from tests.synthetic_results import (
    SyntheticSuite,
    SyntheticTask,
    synthetic_lookup,
    write_synthetic_results,
)

FAST = {"reps": 300, "profile_reps": 100, "task_reps": 300, "curve_reps": 100}

TASKS = [
    SyntheticTask(
        "synthetic/ret",
        Score("return", -100.0, 0.0),
        (Reference("Paper (2022), Fig. 1", "sac", "return", -30.0, 9000),),
    ),
    SyntheticTask("synthetic/succ", Score("success", 0.0, 1.0)),
    SyntheticTask("synthetic/raw", None),
]
SEEDS = [0, 1, 2, 3]


def known_curve(method: str, task: str, seed: int, steps: np.ndarray) -> np.ndarray:
    """Scores with a different value at every evaluation: the last-K rule is visible."""
    offset = {"sac": 0.5, "ppo": 0.3, "sac:small": 0.4}.get(method, 0.2)
    if task == "synthetic/succ":
        offset /= 2
    return np.asarray(offset + 0.1 * seed + 0.01 * np.arange(len(steps)), dtype=float)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    suite = SyntheticSuite(
        "synth",
        TASKS,
        ["sac", "ppo"],
        SEEDS,
        known_curve,
        evaluations=10,
        variants=[
            {"name": "small", "algorithms": ["sac"], "overrides": {"batch_size": 64}},
            {"name": "lr", "algorithms": ["sac"], "grid": {"policy_lr": [1.0e-4, 1.0e-3]}},
        ],
        statuses={
            ("ppo", "synthetic/ret", 3): "failed",
            ("ppo", "synthetic/succ", 2): "unfinished",
            ("sac:small", "synthetic/ret", 1): "missing",
        },
    )
    return write_synthetic_results(tmp_path_factory.mktemp("results") / "synth", suite)


@pytest.fixture(scope="module")
def report(synthetic: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    options = ReportOptions(lookup=synthetic_lookup(TASKS), **FAST)
    return generate_report(synthetic, tmp_path_factory.mktemp("report") / "out", options)


def _hand_final(results: Path, task: SyntheticTask, method: str, seed: int, k: int = 3) -> float:
    """Read evals.csv, normalise by hand, average the last k."""
    algorithm, _, variant = method.partition(":")
    suffix = f"-{variant}" if variant else ""
    prefix = f"{algorithm}-{task.name.replace('/', '_')}{suffix}-s{seed}-"
    (folder,) = [p for p in results.iterdir() if p.name.startswith(prefix)]
    with (folder / "evals.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    if task.score is None:
        values = [float(r["return"]) for r in rows]
    elif task.score.kind == "success":
        values = [float(r["success"]) for r in rows]
    else:
        low, high = task.score.low, task.score.high
        values = [(float(r["return"]) - low) / (high - low) for r in rows]
    return sum(values[-k:]) / k


def test_final_scores_follow_the_stated_rule(synthetic: Path, report) -> None:  # type: ignore[no-untyped-def]
    table = report.tables["final_scores"].records()
    for task in TASKS:
        runs = [_hand_final(synthetic, task, "sac", s) for s in SEEDS]
        # the curve's last three values: offset + 0.1 seed + 0.07, 0.08, 0.09 → mean +0.08
        offset = 0.5 if task.name != "synthetic/succ" else 0.25
        assert runs == pytest.approx([offset + 0.1 * s + 0.08 for s in SEEDS])
        (row,) = [r for r in table if r["method"] == "sac" and r["task"] == task.name]
        assert row["mean"] == pytest.approx(sum(runs) / len(runs))
        assert row["runs"] == 4
        assert row["score"] == ("raw return" if task.score is None else "normalised")
    assert "mean of the last 3 evaluations" in report.markdown.read_text()


def test_last_k_changes_the_final_score(synthetic: Path, tmp_path: Path) -> None:
    options = ReportOptions(lookup=synthetic_lookup(TASKS), last_k=1, **FAST)
    out = generate_report(synthetic, tmp_path / "k1", options)
    (row,) = [
        r
        for r in out.tables["final_scores"].records()
        if r["method"] == "sac" and r["task"] == "synthetic/ret"
    ]
    assert row["mean"] == pytest.approx(0.5 + 0.1 * 1.5 + 0.09)
    assert "mean of the last 1 evaluations" in out.markdown.read_text()


def test_aggregates_equal_hand_computations(synthetic: Path, report) -> None:  # type: ignore[no-untyped-def]
    normalised = [t for t in TASKS if t.score is not None]  # the raw task is left out
    scores = np.array([[_hand_final(synthetic, t, "sac", s) for t in normalised] for s in SEEDS])
    flat = np.sort(scores.ravel())  # 8 values: IQM is the mean of the middle 4
    hand = {
        "IQM": flat[2:6].mean(),
        "Mean": scores.mean(axis=0).mean(),
        "Median": np.median(scores.mean(axis=0)),
        "Optimality gap": 1 - np.minimum(scores, 1).mean(),
    }
    for metric, value in hand.items():
        assert report.aggregates["sac"][metric].estimate == pytest.approx(value), metric
    assert hand["IQM"] == pytest.approx(scipy.stats.trim_mean(scores, 0.25, axis=None))
    rows = report.tables["aggregates"].records()
    assert {
        (r["method"], r["runs_per_task"], r["tasks"]) for r in rows if r["metric"] == "IQM"
    } == {
        ("sac", 4, 2),
        ("sac:small", 3, 2),  # one missing cell: every task keeps its first 3 seeds
        ("ppo", 3, 2),  # one failed, one unfinished
    }
    for method in report.aggregates:
        for interval in report.aggregates[method].values():
            assert interval.low <= interval.estimate + 1e-12 <= interval.high + 2e-12


def test_metric_functions_equal_rliables() -> None:
    rng = np.random.default_rng(3)
    for shape in [(5, 3), (10, 4), (7, 1), (3, 6)]:
        x, y = rng.uniform(-0.2, 1.3, shape), rng.uniform(-0.2, 1.3, shape)
        y[:, 0] = x[:, 0]  # a tied task
        expected = [
            metrics.aggregate_median(x),
            metrics.aggregate_iqm(x),
            metrics.aggregate_mean(x),
            metrics.aggregate_optimality_gap(x),
        ]
        np.testing.assert_allclose(agg.all_aggregates(x), expected, rtol=1e-12)
        assert agg.iqm(x) == pytest.approx(metrics.aggregate_iqm(x))
        assert agg.probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y)
        )
        taus = np.linspace(0, 1, 11)
        from rliable.library import score_distributions

        np.testing.assert_allclose(agg.score_distribution(x, taus), score_distributions(x, taus))


def test_intervals_are_seeded_and_leave_the_global_rng_alone() -> None:
    x = np.random.default_rng(0).uniform(size=(6, 4))
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    first = agg.aggregate_intervals({"a": x, "b": x + 0.1}, reps=200, seed=5)
    assert np.array_equal(np.random.get_state()[1], before)
    again = agg.aggregate_intervals({"a": x}, reps=200, seed=5)
    assert first["a"] == again["a"]  # the same, whatever else is estimated alongside
    other = agg.aggregate_intervals({"a": x}, reps=200, seed=6)
    assert other["a"]["IQM"] != first["a"]["IQM"]


def test_statuses_are_reported_not_hidden(synthetic: Path, report) -> None:  # type: ignore[no-untyped-def]
    results = load_results(synthetic, synthetic_lookup(TASKS))
    status = {(c.method, c.task, c.seed): c for c in results.cells}
    assert status[("ppo", "synthetic/ret", 3)].status == "failed"
    assert "NaN in loss" in status[("ppo", "synthetic/ret", 3)].reason
    assert status[("ppo", "synthetic/succ", 2)].status == "unfinished"
    assert status[("sac:small", "synthetic/ret", 1)].status == "missing"
    assert sum(c.status == "done" for c in results.cells) == len(results.cells) - 3
    markdown = report.markdown.read_text()
    for method, task, seed in status:
        cell = status[(method, task, seed)]
        if cell.status != "done":
            assert (
                f"| {cell.status} | {method} on {task}, seed {seed} | {cell.folder} |" in markdown
            )
    cells = {r["folder"]: r for r in report.tables["cells"].records()}
    assert cells[status[("ppo", "synthetic/ret", 3)].folder]["final_score"] is None
    final = report.tables["final_scores"].records()
    (row,) = [r for r in final if r["method"] == "ppo" and r["task"] == "synthetic/ret"]
    assert (row["runs"], row["cells"], row["failed"]) == (3, 4, 1)
    assert "synthetic/raw" in " ".join(report.notes)  # the raw-return task is flagged
    # the run time of the finished runs only: ppo's done seeds of its 4 x 3 cells
    ppo = [c for c in results.cells if c.method == "ppo" and c.status == "done"]
    hours = sum(60.0 * (c.seed + 1) for c in ppo) / 3600
    steps_per_s = len(ppo) * 9000 / (hours * 3600)
    assert f"| ppo | {len(ppo)} | {hours:.2f} | 1-4 | {steps_per_s:.0f} |" in markdown


def test_ablation_sweep_and_reference_tables(synthetic: Path, report) -> None:  # type: ignore[no-untyped-def]
    ablation = report.tables["ablation"].records()
    (per_task,) = [
        r for r in ablation if r["tasks"] == "synthetic/succ" and r["metric"] == "mean difference"
    ]
    # sac:small's offset is 0.4/2 against sac's 0.5/2 on the success task, same seeds
    assert per_task["difference"] == pytest.approx(-0.05)
    assert per_task["difference_ci_low"] <= -0.05 <= per_task["difference_ci_high"]
    sweep = report.tables["sweep"].records()
    points = {r["point"] for r in sweep}
    assert points == {"base", "lr[policy_lr=0.0001]", "lr[policy_lr=0.001]"}
    assert {r["policy_lr"] for r in sweep if r["point"] != "base"} == {1.0e-4, 1.0e-3}
    (ref,) = report.tables["references"].records()
    assert ref["published_on_our_scale"] == pytest.approx(0.7)  # (-30 - -100) / 100
    names = {p.name for p in report.figures}
    assert names == {
        "sample_efficiency.png",
        "eval_returns.png",
        "aggregates.png",
        "performance_profiles.png",
        "probability_of_improvement.png",
        "ablation.png",
        "sweep_sac_lr.png",
    }


def test_same_inputs_give_byte_identical_outputs(synthetic: Path, report, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    options = ReportOptions(lookup=synthetic_lookup(TASKS), **FAST)
    again = generate_report(synthetic, tmp_path / "again", options)
    first = sorted(p.relative_to(report.out) for p in report.out.rglob("*") if p.is_file())
    second = sorted(p.relative_to(again.out) for p in again.out.rglob("*") if p.is_file())
    assert first == second
    for relative in first:
        assert (report.out / relative).read_bytes() == (again.out / relative).read_bytes(), relative


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m benchmark")
    add_report_command(parser.add_subparsers())
    return parser


def test_cli_exits_2_without_suite_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = _parser().parse_args(["report", str(tmp_path)])
    assert args.handler(args) == 2
    assert "no suite.json" in capsys.readouterr().err
    assert not (Path("reports") / tmp_path.name).exists()


def test_cli_writes_the_report(
    synthetic: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # tasks unknown to the registry: the report still works, with raw returns, and says so
    monkeypatch.chdir(tmp_path)
    args = _parser().parse_args(["report", str(synthetic), "--reps", "100", "--profile-reps", "50"])
    assert args.handler(args) == 0
    out = tmp_path / "reports" / "synth"  # the default: reports/<suite name>/
    assert (out / "index.html").is_file() and (out / "report.md").is_file()
    assert (out / "tables" / "final_scores.csv").is_file()
    text = (out / "report.md").read_text()
    assert "task metadata unavailable" in text
    assert "no aggregates" in text
    assert "report of synth" in capsys.readouterr().out


TRAINING_TASKS = [
    SyntheticTask(
        "synthetic/ret",
        Score("return", -100.0, 0.0),
        (
            Reference(
                "Paper (2022), Fig. 2",
                "sac",
                "return",
                -20.0,
                measure="training",
                read_from="figure",
                env_steps_per_worker=600,
                workers=15,
            ),
            Reference("Paper (2022), Table 1", "sac", "return", -30.0, 9000),
            Reference("Other (2023)", "sac", "return", -40.0, measure="unspecified"),
        ),
    ),
    SyntheticTask("synthetic/raw", None),
]


@pytest.fixture(scope="module")
def training(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    suite = SyntheticSuite(
        "train", TRAINING_TASKS, ["sac", "ppo"], [0, 1, 2], known_curve, episodes_per_interval=4
    )
    results = write_synthetic_results(tmp_path_factory.mktemp("results") / "train", suite)
    options = ReportOptions(lookup=synthetic_lookup(TRAINING_TASKS), **FAST)
    return generate_report(results, tmp_path_factory.mktemp("report") / "out", options)


def test_training_curves_from_the_episode_logs(training) -> None:  # type: ignore[no-untyped-def]
    assert "training_returns.png" in {p.name for p in training.figures}
    rows = training.tables["training_curves"].records()
    sac = [r for r in rows if r["method"] == "sac" and r["task"] == "synthetic/ret"]
    # 36 episodes of 250 steps in 9000 steps: 36 of the 50 bins (180 steps) hold one each
    assert len(sac) == 36 and sac[-1]["step_to"] == 9000.0
    # episode j scores 0.5 + 0.1·seed + 0.01·j: mean over seeds 0-2 at j = 35
    assert sac[-1]["mean"] == pytest.approx(0.5 + 0.1 + 0.35)
    assert {r["task"] for r in rows} == {"synthetic/ret", "synthetic/raw"}


def test_references_compare_like_with_like(training) -> None:  # type: ignore[no-untyped-def]
    refs = {r["measure"]: r for r in training.tables["references"].records()}
    assert set(refs) == {"training", "eval", "unspecified"}
    assert refs["training"]["published_on_our_scale"] == pytest.approx(0.8)
    assert refs["training"]["env_steps"] == 9000  # 600 per worker × 15
    assert refs["training"]["ours"] == pytest.approx(0.95)  # the training curve's last bin
    assert refs["eval"]["ours"] == pytest.approx(0.5 + 0.1 + 0.08)  # final eval score, last 3
    assert refs["unspecified"]["ours"] is None and "not drawn" in refs["unspecified"]["note"]
    assert refs["training"]["read_from"] == "figure" and refs["training"]["workers"] == 15


def test_report_lines_by_measure(training) -> None:  # type: ignore[no-untyped-def]
    info = training.results.tasks["synthetic/ret"]
    (train,) = reference_lines(info, "training")
    (evaluation,) = reference_lines(info, "eval")
    assert (train.value, train.env_steps) == (pytest.approx(0.8), 9000)
    assert (evaluation.value, evaluation.env_steps) == (pytest.approx(0.7), 9000)


def test_provenance_shows_each_commits_last_audit_and_the_unscored_runs(tmp_path: Path) -> None:
    tasks = [SyntheticTask("synthetic/succ", Score("success", 0.0, 1.0))]
    suite = SyntheticSuite("audit", tasks, ["sac"], [0, 1], known_curve, evaluations=4)
    results = write_synthetic_results(tmp_path / "audit", suite)
    same, other = sorted(p.name for p in results.iterdir() if p.is_dir())
    extra = "sac-synthetic_succ-s7-0123456789ab"  # a run of an earlier version of the suite
    shutil.copytree(results / same, results / extra)
    first_audit = {
        "time": "2031-04-05T06:07:08+00:00",
        "results": str(results.resolve()),
        "sample": 2,
        "steps": 2000,
        "seed": 5,
        "finished_cells": 2,
        "drawn_from": 1,
        "ok": False,
        "checkout": {"git": {"sha": "a" * 40}},
        "cells": [
            {
                "folder": other,
                "verdict": "differs",
                "rows_compared": 3,
                "rerun_steps": 2100,
                "differences": ["step 1000: return stored 0.5, rerun 0.25"],
                "provenance_differences": ["package torch: run '2.0', now '2.1'"],
            },
        ],
    }
    second_audit = dict(first_audit, time="2031-04-06T00:00:00+00:00", steps=None, ok=True)
    second_audit["cells"] = [
        {"folder": same, "verdict": "same", "rows_compared": 3, "rerun_steps": 2000}
    ]
    audits = {"a" * 40: first_audit, "b" * 40: second_audit}
    (results / "verify.json").write_text(json.dumps({"audits": audits}))
    options = ReportOptions(lookup=synthetic_lookup(tasks), **FAST)
    output = generate_report(results, tmp_path / "out", options)
    text = output.markdown.read_text()
    provenance = text[text.index("## Provenance") :]
    # one summary per checkout commit, one table of both audits' cells
    assert "From `aaaaaaaaaaaa`, the last `python -m benchmark verify` ran at 2031-04-05" in text
    assert "1 of 1 finished cells run at that commit (2 in all)" in provenance
    assert "for at least 2000 env steps" in provenance and "1 differ." in provenance
    assert "From `bbbbbbbbbbbb`" in provenance and "for their whole budget" in provenance
    assert "every one the same." in provenance
    assert f"| bbbbbbbbbbbb | {same} | same | 2000 | 3 | – |" in provenance
    assert (
        f"| aaaaaaaaaaaa | {other} | differs | 2100 | 3 | 2: step 1000: return stored 0.5, "
        "rerun 0.25 … |" in provenance
    )
    assert f"| {extra} | not scored | finished |" in provenance
    assert extra not in text[: text.index("## Provenance")]  # not scored anywhere else
    html = output.index.read_text()
    assert '<td class="status-differs">differs</td>' in html and extra in html
    source = json.loads((tmp_path / "out" / "source.json").read_text())
    assert source["runs_not_in_suite"] == [extra]

    # a verify.json of the earlier one-audit form reads as that audit's commit
    (results / "verify.json").write_text(json.dumps(first_audit))
    text = generate_report(results, tmp_path / "out", options).markdown.read_text()
    assert f"| aaaaaaaaaaaa | {other} | differs |" in text and "bbbbbbbbbbbb" not in text

    # without an audit the section says so; a corrupt one is named, not fatal
    (results / "verify.json").unlink()
    text = generate_report(results, tmp_path / "out", options).markdown.read_text()
    assert "No audit: `verify.json` is absent" in text
    (results / "verify.json").write_text("{not json")
    text = generate_report(results, tmp_path / "out", options).markdown.read_text()
    assert "`verify.json` cannot be read" in text
