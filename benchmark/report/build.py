"""`generate_report`: a results folder → `index.html`, `report.md`, `figures/`, `tables/`.

The steps: load the cells (`load`), score the finished runs (`scores`), estimate per-task means and
aggregates across tasks (`aggregates`), draw (`figures`), tabulate (`tables`) and render (`render`).
Everything is seeded from `ReportOptions.seed`: the same results give byte-identical tables and
Markdown (and, on the same matplotlib, identical figures).
"""

from __future__ import annotations

import importlib.metadata
import itertools
import json
import math
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.load import (
    CellRecord,
    Results,
    ResultsError,
    TaskInfo,
    TaskLookup,
    load_results,
    method_label,
)
from benchmark.report.render import (
    Block,
    BulletList,
    FigureBlock,
    Heading,
    Paragraph,
    Table,
    render_html,
    render_markdown,
)
from benchmark.report.scores import (
    FinalScoreRule,
    RunScore,
    eval_scores,
    run_scores,
    score_matrix,
    scores_by_cell,
)
from benchmark.report.tables import (
    DataTable,
    Value,
    interval_columns,
    interval_values,
    rows_of,
    shown,
    shown_interval,
)
from benchmark.store import RunFolder, atomic_write_text
from benchmark.tasks.base import Reference
from benchmark.variants import BASE_VARIANT
from benchmark.verify import AUDIT_FILE

REPORT_PACKAGES = ("rliable", "arch", "numpy", "scipy", "pandas", "matplotlib", "seaborn")
CURVE_REPS = 2_000
TRAINING_BINS = 50
"""Training-episode curves: each run's episodes are averaged in this many equal env-step bins."""


@dataclass(frozen=True)
class ReportOptions:
    """What the report computes and how (every choice is stated in the report)."""

    last_k: int = 3
    """Final score: the mean of a run's last K evaluations."""
    reps: int = agg.AGGREGATE_REPS
    """Bootstrap replicates of the aggregate and ablation intervals (rliable's 50,000)."""
    profile_reps: int = agg.PROFILE_REPS
    """Replicates of performance profiles and probabilities of improvement (rliable's 2,000)."""
    task_reps: int = agg.TASK_REPS
    """Replicates of the per-task intervals."""
    curve_reps: int = CURVE_REPS
    """Replicates of the sample-efficiency bands."""
    seed: int = 0
    """Seed of every bootstrap."""
    lookup: TaskLookup | None = None
    """Task metadata (default: the task registry)."""


@dataclass
class ReportOutput:
    """What `generate_report` wrote and computed."""

    out: Path
    index: Path
    markdown: Path
    figures: list[Path]
    tables: dict[str, DataTable]
    aggregates: dict[str, dict[str, Interval]]
    results: Results
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _seed(options: ReportOptions, *parts: str) -> int:
    return agg.derive_seed(options.seed, *parts)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def text_rows(rows: Iterable[Sequence[object]]) -> tuple[tuple[str, ...], ...]:
    """Rows of already formatted report cells."""
    return tuple(tuple(str(c) for c in row) for row in rows)


def _fmt_value(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


class _Report:
    """The analysis of one results folder (built once, then written)."""

    def __init__(
        self,
        results: Results,
        options: ReportOptions,
        out: Path,
        unlisted: Sequence[str] = (),
    ) -> None:
        self.results = results
        self.options = options
        self.out = out
        self.unlisted = list(unlisted)
        """Run folders on disk that suite.json does not list (not scored)."""
        self.rule = FinalScoreRule(options.last_k)
        self.scores: list[RunScore] = run_scores(results, self.rule)
        self.by_cell = scores_by_cell(self.scores)
        self.tasks: list[str] = list(results.tasks)
        self.normalised = [t for t in self.tasks if results.tasks[t].normalised]
        self.methods = list(dict.fromkeys(c.method for c in results.cells))
        self.cells_of: dict[tuple[str, str], list[CellRecord]] = {}
        for cell in results.cells:
            self.cells_of.setdefault((cell.method, cell.task), []).append(cell)
        self.variant_of = {c.method: results.variants[c.variant] for c in results.cells}
        self.algorithm_of = {c.method: c.algorithm for c in results.cells}
        self.main = [m for m in self.methods if not self.variant_of[m].is_sweep]
        self.colors = fig.method_colors(self.main)
        self.notes: list[str] = []
        self.tables: dict[str, DataTable] = {}
        self.figures: list[Path] = []
        self.blocks: list[Block] = []
        self.aggregates: dict[str, dict[str, Interval]] = {}
        self.matrices: dict[str, np.ndarray] = {}
        self.training_final: dict[tuple[str, str], Interval] = {}
        """(method, task) → mean training score in the last bin of the training curve."""

    # ------------------------------------------------------------------ per-task estimates

    def task_interval(self, method: str, task: str) -> Interval | None:
        runs = self.by_cell.get((method, task), [])
        if not runs:
            return None
        mean, low, high = agg.bootstrap_mean(
            np.array([r.score for r in runs]),
            _seed(self.options, "task", method, task),
            self.options.task_reps,
        )
        return Interval(float(mean[0]), float(low[0]), float(high[0]))

    def ylabel(self, task: str) -> str:
        info = self.results.tasks[task]
        if info.score is None:
            return "raw return (not normalised)"
        return "success rate" if info.score.kind == "success" else "normalised return"

    # ------------------------------------------------------------------ sections

    def final_scores(self) -> None:
        rows: list[tuple[Value, ...]] = []
        shown_rows = []
        for method in self.methods:
            for task in self.tasks:
                cells = self.cells_of.get((method, task), [])
                if not cells:
                    continue
                status = Counter(c.status for c in cells)
                interval = self.task_interval(method, task)
                runs = len(self.by_cell.get((method, task), []))
                info = self.results.tasks[task]
                variant = self.variant_of[method]
                rows.append(
                    (
                        method,
                        self.algorithm_of[method],
                        variant.label,
                        task,
                        "normalised" if info.normalised else "raw return",
                        runs,
                        len(cells),
                        *interval_values(interval),
                        status["failed"],
                        status["unfinished"],
                        status["missing"],
                    )
                )
                not_done = ", ".join(
                    f"{status[s]} {s}" for s in ("failed", "unfinished", "missing") if status[s]
                )
                shown_rows.append(
                    (
                        method,
                        task + ("" if info.normalised else " (raw return)"),
                        shown_interval(interval),
                        f"{runs}/{len(cells)}",
                        not_done or "–",
                    )
                )
        table = DataTable(
            "final_scores",
            (
                "method",
                "algorithm",
                "variant",
                "task",
                "score",
                "runs",
                "cells",
                *interval_columns("mean"),
                "failed",
                "unfinished",
                "missing",
            ),
            rows_of(rows),
        )
        self.tables[table.name] = table
        self.blocks += [
            Heading("Final scores per task"),
            Paragraph(
                f"Final score of a run: {self.rule.describe()}. Mean over runs with a percentile "
                f"bootstrap 95% CI ({self.options.task_reps} resamples of the runs); 'runs' counts "
                "finished runs of the cells planned. With few runs these intervals are too narrow "
                "(the tests measure about 81% coverage at 5 runs and 92% at 10 for a nominal 95%)."
            ),
            Table(
                ("method", "task", "mean [95% CI]", "runs", "not shown"),
                text_rows(shown_rows),
                "Final score per method × task",
                "tables/final_scores.csv",
            ),
        ]

    def curves(self) -> None:
        curves: dict[str, dict[str, fig.Curve]] = {}
        for task in self.tasks:
            info = self.results.tasks[task]
            per_method: dict[str, fig.Curve] = {}
            for method in self.main:
                done = [c for c in self.cells_of.get((method, task), []) if c.status == "done"]
                if not done:
                    continue
                common = sorted(set.intersection(*(set(c.steps.tolist()) for c in done)))
                if not common:
                    continue
                matrix = np.array(
                    [eval_scores(c, info)[np.searchsorted(c.steps, common)] for c in done]
                )
                mean, low, high = agg.bootstrap_mean(
                    matrix, _seed(self.options, "curve", method, task), self.options.curve_reps
                )
                per_method[method] = fig.Curve(np.array(common), mean, low, high, len(done))
            curves[task] = per_method
        references = {t: self.reference_lines(t, "eval") for t in self.tasks}
        path = fig.sample_efficiency(
            curves,
            references,
            {t: self.ylabel(t) for t in self.tasks},
            self.colors,
            self.out / "figures" / "sample_efficiency.png",
        )
        self.figures.append(path)
        extra = (
            " Sweep points are left out here (see the sweep section)."
            if len(self.main) < len(self.methods)
            else ""
        )
        self.blocks.append(
            FigureBlock(
                "figures/sample_efficiency.png",
                "Score at each evaluation, mean over finished runs with a 95% bootstrap band; "
                "grey lines: published numbers of evaluations (a dot where the source gives the "
                "env steps)." + extra,
            )
        )

    def training_scores(self, cell: CellRecord, info: TaskInfo) -> np.ndarray | None:
        """Each training episode's score on the task's scale (None: the env reports no success
        on a success-scored task)."""
        if info.score is None:
            return cell.episode_returns.astype(float)
        if info.score.kind == "success":
            successes = cell.episode_successes
            return None if np.isnan(successes).any() else successes.astype(float)
        return (cell.episode_returns - info.score.low) / (info.score.high - info.score.low)

    def training_curves(self) -> None:
        """Training-episode returns (the exploring policy, as ReSkill's published curves) beside
        the evaluations: each finished run's episodes.csv averaged in `TRAINING_BINS` bins of
        env steps, then mean over runs with a bootstrap band. Runs without episodes.csv (older
        runs) are left out; without any, there is no figure."""
        curves: dict[str, dict[str, fig.Curve]] = {}
        rows: list[tuple[Value, ...]] = []
        for task in self.tasks:
            info = self.results.tasks[task]
            per_method: dict[str, fig.Curve] = {}
            for method in self.main:
                done = [
                    c
                    for c in self.cells_of.get((method, task), [])
                    if c.status == "done" and len(c.episode_steps)
                ]
                for cell in done:
                    if cell.episode_problem:
                        self.notes.append(f"{cell.folder}: {cell.episode_problem}")
                runs = [
                    (c, scores)
                    for c in done
                    if (scores := self.training_scores(c, info)) is not None
                ]
                if not runs:
                    continue
                budget = max(c.budget or int(c.episode_steps[-1]) for c, _ in runs)
                edges = np.linspace(0.0, float(budget), TRAINING_BINS + 1)
                binned = []
                for cell, scores in runs:  # an episode ending at step s: edges[i] < s <= edges[i+1]
                    index = np.clip(np.searchsorted(edges, cell.episode_steps) - 1, 0, None)
                    index = np.minimum(index, TRAINING_BINS - 1)
                    sums = np.bincount(index, scores, minlength=TRAINING_BINS)
                    counts = np.bincount(index, minlength=TRAINING_BINS)
                    with np.errstate(invalid="ignore", divide="ignore"):
                        binned.append(np.where(counts > 0, sums / counts, np.nan))
                matrix = np.array(binned)
                keep = np.isfinite(matrix).all(axis=0)  # bins every run has episodes in
                if not keep.any():
                    continue
                mean, low, high = agg.bootstrap_mean(
                    matrix[:, keep],
                    _seed(self.options, "training", method, task),
                    self.options.curve_reps,
                )
                ends = edges[1:][keep]
                per_method[method] = fig.Curve(ends, mean, low, high, len(runs))
                self.training_final[(method, task)] = Interval(
                    float(mean[-1]), float(low[-1]), float(high[-1])
                )
                starts = edges[:-1][keep]
                for i in range(len(ends)):
                    rows.append(
                        (
                            method,
                            task,
                            float(starts[i]),
                            float(ends[i]),
                            len(runs),
                            float(mean[i]),
                            float(low[i]),
                            float(high[i]),
                        )
                    )
            if per_method:
                curves[task] = per_method
        if not curves:
            return
        self.tables["training_curves"] = DataTable(
            "training_curves",
            ("method", "task", "step_from", "step_to", "runs", *interval_columns("mean")),
            rows_of(rows),
        )
        workers: dict[str, int] = {}
        for task in curves:
            known = [r.workers for r in self.results.tasks[task].references if r.workers]
            if known:
                workers[task] = max(known)
        path = fig.sample_efficiency(
            curves,
            {t: self.reference_lines(t, "training") for t in curves},
            {t: self.ylabel(t) for t in curves},
            self.colors,
            self.out / "figures" / "training_returns.png",
            title="Training episodes: mean over runs of each run's binned mean, shaded 95% "
            "bootstrap CI",
            workers=workers,
        )
        self.figures.append(path)
        self.blocks.append(
            FigureBlock(
                "figures/training_returns.png",
                "Score of the training episodes (the algorithm's own exploring policy, as "
                f"ReSkill's published curves), each run's episodes averaged in {TRAINING_BINS} "
                "equal bins of env steps (plotted at each bin's end; bins where a run has no "
                "episode ending are left out), mean over finished runs with a 95% bootstrap band; "
                "grey lines: published numbers of training episodes. A top axis in env steps per "
                "worker where the reference trained with several workers (its curves show one "
                "worker's episodes against that worker's steps). Table: "
                "tables/training_curves.csv.",
            )
        )

    def reference_value(self, info: TaskInfo, metric: str, value: float) -> float | None:
        """A published number on the task's score axis, or None where it is not comparable."""
        if info.score is None:
            return value if metric == "return" else None
        if info.score.kind != metric:
            return None
        if metric == "return":
            return info.score.normalise(value, 0.0)
        return info.score.normalise(0.0, value)

    def reference_lines(self, task: str, measure: str) -> list[fig.ReferenceLine]:
        """The task's published numbers of this measure ('eval' or 'training') on our scale."""
        info = self.results.tasks[task]
        lines = []
        for ref in info.references:
            if ref.measure != measure:
                continue
            value = self.reference_value(info, ref.metric, ref.value)
            if value is not None:
                label = f"{ref.algorithm}: {ref.source}"
                lines.append(fig.ReferenceLine(label, value, reference_total_steps(ref)))
        return lines

    def references(self) -> None:
        rows: list[tuple[Value, ...]] = []
        for task in self.tasks:
            info = self.results.tasks[task]
            for ref in info.references:
                value = self.reference_value(info, ref.metric, ref.value)
                ours = (
                    self.task_interval(ref.algorithm, task)
                    if ref.measure == "eval"
                    else self.training_final.get((ref.algorithm, task))
                    if ref.measure == "training"
                    else None
                )
                note = ref.note
                if value is None:
                    note = (note + "; " if note else "") + (
                        f"not comparable: published {ref.metric}, our score is "
                        + ("raw return" if info.score is None else info.score.kind)
                    )
                if ref.measure == "unspecified":
                    note = (note + "; " if note else "") + (
                        "not drawn: the source does not say whether training or evaluation"
                    )
                rows.append(
                    (
                        task,
                        ref.algorithm,
                        ref.source,
                        ref.metric,
                        ref.value,
                        reference_total_steps(ref),
                        value,
                        *interval_values(ours),
                        note,
                        ref.measure,
                        ref.read_from,
                        ref.env_steps_per_worker,
                        ref.workers,
                    )
                )
        table = DataTable(
            "references",
            (
                "task",
                "algorithm",
                "source",
                "metric",
                "published",
                "env_steps",
                "published_on_our_scale",
                *interval_columns("ours"),
                "note",
                "measure",
                "read_from",
                "env_steps_per_worker",
                "workers",
            ),
            rows_of(rows),
        )
        self.tables[table.name] = table
        budget = self.results.suite.get("budget")
        self.blocks += [
            Heading("Published numbers"),
            Paragraph(
                "Each task's published reference numbers next to ours (the same algorithm's base "
                f"variant, at this suite's budget of {budget} env steps; a published number read "
                "at another budget is not a like-for-like comparison). Like with like: a number "
                "of evaluation episodes is set against our final score, one of training episodes "
                "against our training curve's last bin, and one whose source does not say "
                "which is listed only. 'read from': a table, the text, or read off a figure "
                "(approximate)."
            ),
            Table(
                (
                    "task",
                    "algorithm",
                    "source",
                    "measure",
                    "read from",
                    "published",
                    "on our scale",
                    "ours",
                    "note",
                ),
                text_rows(
                    [
                        (
                            str(r[0]),
                            str(r[1]),
                            str(r[2]),
                            str(r[11]),
                            str(r[12]),
                            f"{shown(r[4])} {r[3]}"
                            + (f" at {r[5]} steps" if r[5] is not None else "")
                            + (f" ({r[13]} per worker × {r[14]})" if r[13] is not None else ""),
                            shown(r[6]),
                            shown_interval(
                                None
                                if r[7] is None
                                else Interval(float(r[7]), float(r[8]), float(r[9]))  # type: ignore[arg-type]
                            ),
                            str(r[10]) or "–",
                        )
                        for r in rows
                    ]
                ),
                "Published numbers beside ours",
                "tables/references.csv",
            ),
        ]

    def aggregate_section(self) -> None:
        self.blocks.append(Heading("Aggregates across tasks"))
        raw = [t for t in self.tasks if t not in self.normalised]
        if raw:
            self.notes.append(
                "left out of the aggregates (no normalisation, raw returns): " + ", ".join(raw)
            )
        if not self.normalised:
            self.blocks.append(
                Paragraph("No task has a normalised score, so there are no aggregates.")
            )
            return
        dropped_text = []
        for method in self.main:
            matrix = score_matrix(self.by_cell, method, self.normalised)
            if matrix is None:
                self.notes.append(
                    f"{method}: left out of the aggregates (no finished run on some task)"
                )
                continue
            self.matrices[method] = matrix.scores
            if matrix.dropped:
                dropped_text.append(
                    f"{method}: {matrix.scores.shape[0]} runs per task, {matrix.dropped} "
                    "further runs left out"
                )
        if dropped_text:
            self.notes.append(
                "aggregates need the same number of runs on every task; tasks with more keep "
                "their first runs in seed order: " + "; ".join(dropped_text)
            )
        if not self.matrices:
            self.blocks.append(Paragraph("No method has finished runs on every normalised task."))
            return
        self.aggregates = agg.aggregate_intervals(
            self.matrices, reps=self.options.reps, seed=self.options.seed
        )
        rows = []
        for method, metrics in self.aggregates.items():
            shape = self.matrices[method].shape
            for metric, interval in metrics.items():
                rows.append((method, metric, *interval_values(interval), shape[0], shape[1]))
        table = DataTable(
            "aggregates",
            ("method", "metric", *interval_columns("estimate"), "runs_per_task", "tasks"),
            rows_of(rows),
        )
        self.tables[table.name] = table
        path = fig.aggregate_plot(
            self.aggregates, self.colors, self.out / "figures" / "aggregates.png"
        )
        self.figures.append(path)
        self.blocks += [
            Paragraph(
                f"Over the {len(self.normalised)} normalised tasks ("
                + ", ".join(self.normalised)
                + "): median and mean of the per-task mean scores, IQM (the mean of the middle "
                "50% of all runs' scores) and optimality gap (1 − mean of min(score, 1)), each "
                f"with a stratified bootstrap percentile 95% CI (rliable, {self.options.reps} "
                f"replicates, runs resampled within each task, seeded: base seed "
                f"{self.options.seed})."
            ),
            Table(
                ("method", "runs × tasks", *agg.AGGREGATE_METRICS),
                text_rows(
                    [
                        (
                            m,
                            "{} × {}".format(*self.matrices[m].shape),
                            *(shown_interval(self.aggregates[m][k]) for k in agg.AGGREGATE_METRICS),
                        )
                        for m in self.aggregates
                    ]
                ),
                "Aggregate scores [95% CI]",
                "tables/aggregates.csv",
            ),
            FigureBlock("figures/aggregates.png", "Aggregate metrics with 95% CIs"),
        ]
        self.profiles()
        self.improvements()

    def profiles(self) -> None:
        values = np.concatenate([m.ravel() for m in self.matrices.values()])
        low = min(0.0, math.floor(float(values.min()) * 10) / 10)
        high = max(1.0, math.ceil(float(values.max()) * 10) / 10)
        taus = np.linspace(low, high, 101)
        profiles = agg.performance_profiles(
            self.matrices, taus, reps=self.options.profile_reps, seed=self.options.seed
        )
        rows = [
            (method, float(t), float(p), float(lo), float(hi))
            for method, (profile, lower, upper) in profiles.items()
            for t, p, lo, hi in zip(taus, profile, lower, upper, strict=True)
        ]
        self.tables["performance_profiles"] = DataTable(
            "performance_profiles",
            ("method", "tau", *interval_columns("fraction")),
            rows_of(rows),
        )
        path = fig.profile_plot(
            taus, profiles, self.colors, self.out / "figures" / "performance_profiles.png"
        )
        self.figures.append(path)
        self.blocks.append(
            FigureBlock(
                "figures/performance_profiles.png",
                "Performance profiles: the fraction of all runs (all normalised tasks) scoring "
                f"above τ, with stratified bootstrap 95% bands ({self.options.profile_reps} "
                "replicates)",
            )
        )

    def improvements(self) -> None:
        # each pair reads P(better > worse): X is the one with the higher IQM (ties: suite order)
        methods = sorted(self.matrices, key=lambda m: -self.aggregates[m]["IQM"].estimate)
        if len(methods) < 2:
            return
        pairs = []
        for x, y in itertools.combinations(methods, 2):
            interval = agg.improvement_interval(
                self.matrices[x],
                self.matrices[y],
                f"{x} > {y}",
                reps=self.options.profile_reps,
                seed=self.options.seed,
            )
            pairs.append((x, y, interval))
        self.tables["probability_of_improvement"] = DataTable(
            "probability_of_improvement",
            ("x", "y", *interval_columns("p_x_better")),
            rows_of([(x, y, *interval_values(p)) for x, y, p in pairs]),
        )
        path = fig.improvement_plot(
            pairs, self.colors, self.out / "figures" / "probability_of_improvement.png"
        )
        self.figures.append(path)
        self.blocks += [
            Paragraph(
                "Probability of improvement P(X > Y): the chance that a run of X scores above "
                "a run of Y on the same task (ties count half), averaged over tasks (X: the one "
                "with the higher IQM), with an "
                f"independent stratified bootstrap 95% CI ({self.options.profile_reps} replicates)."
            ),
            Table(
                ("X", "Y", "P(X > Y) [95% CI]"),
                text_rows([(x, y, shown_interval(p)) for x, y, p in pairs]),
                "Probability of improvement",
                "tables/probability_of_improvement.csv",
            ),
            FigureBlock("figures/probability_of_improvement.png", "Probability of improvement"),
        ]

    def ablations(self) -> None:
        variants = [m for m in self.main if self.variant_of[m].kind == "ablation"]
        if not variants:
            return
        rows: list[tuple[Value, ...]] = []
        plot_rows = []
        shown_rows = []
        for method in variants:
            base = method_label(self.algorithm_of[method], BASE_VARIANT)
            overrides = ", ".join(
                f"{k}={_fmt_value(v)}" for k, v in self.variant_of[method].overrides.items()
            )
            if method in self.matrices and base in self.matrices:
                diffs = agg.difference_intervals(
                    self.matrices[method],
                    self.matrices[base],
                    f"{method} - {base}",
                    reps=self.options.reps,
                    seed=self.options.seed,
                )
                poi = agg.improvement_interval(
                    self.matrices[method],
                    self.matrices[base],
                    f"{method} > {base}",
                    reps=self.options.profile_reps,
                    seed=self.options.seed,
                )
                for metric, interval in [*diffs.items(), ("P(variant > base)", poi)]:
                    rows.append(
                        (
                            method,
                            base,
                            overrides,
                            "all normalised tasks",
                            metric,
                            *interval_values(interval),
                            self.matrices[method].shape[0],
                            self.matrices[base].shape[0],
                        )
                    )
                plot_rows.append((method, diffs))
                shown_rows.append(
                    (
                        method,
                        base,
                        overrides,
                        "all normalised tasks",
                        shown_interval(diffs["IQM"]),
                        shown_interval(diffs["Mean"]),
                        shown_interval(poi),
                    )
                )
            else:
                self.notes.append(
                    f"ablation {method}: no aggregate comparison with {base} "
                    "(one of them lacks finished runs on a normalised task)"
                )
            for task in self.tasks:
                x = [r.score for r in self.by_cell.get((method, task), [])]
                y = [r.score for r in self.by_cell.get((base, task), [])]
                if not x or not y:
                    continue
                interval = agg.bootstrap_difference(
                    np.array(x),
                    np.array(y),
                    _seed(self.options, "ablation", method, task),
                    self.options.task_reps,
                )
                rows.append(
                    (
                        method,
                        base,
                        overrides,
                        task,
                        "mean difference",
                        *interval_values(interval),
                        len(x),
                        len(y),
                    )
                )
                shown_rows.append(
                    (method, base, overrides, task, "–", shown_interval(interval), "–")
                )
        self.tables["ablation"] = DataTable(
            "ablation",
            (
                "variant",
                "base",
                "overrides",
                "tasks",
                "metric",
                *interval_columns("difference"),
                "runs_variant",
                "runs_base",
            ),
            rows_of(rows),
        )
        self.blocks += [
            Heading("Ablations"),
            Paragraph(
                "Each named variant against its algorithm's base: the difference of the IQM and "
                "of the mean across normalised tasks (independent stratified bootstrap 95% CI, "
                f"{self.options.reps} replicates), P(variant > base), and per task the "
                "difference of the mean final scores (independent bootstrap 95% CI). A CI "
                "that includes 0 does not show a difference."
            ),
            Table(
                (
                    "variant",
                    "base",
                    "overrides",
                    "tasks",
                    "IQM diff",
                    "mean diff",
                    "P(variant > base)",
                ),
                text_rows(shown_rows),
                "Ablations: variant − base [95% CI]",
                "tables/ablation.csv",
            ),
        ]
        if plot_rows:
            path = fig.ablation_plot(
                plot_rows,
                [self.colors[m] for m, _ in plot_rows],
                self.out / "figures" / "ablation.png",
            )
            self.figures.append(path)
            self.blocks.append(
                FigureBlock("figures/ablation.png", "Ablations: difference from the base, 95% CI")
            )

    def sweeps(self) -> None:
        groups: dict[tuple[str, str], list[str]] = {}
        for method in self.methods:
            variant = self.variant_of[method]
            if variant.is_sweep:
                groups.setdefault((self.algorithm_of[method], variant.name), []).append(method)
        if not groups:
            return
        self.blocks += [
            Heading("Sweeps"),
            Paragraph(
                "Each sweep point's final score per task (mean over runs, bootstrap 95% CI) and "
                "the mean over the normalised tasks (runs resampled within each task); the base "
                "row is the suite's configuration without the variant. Sweep points are not in "
                "the aggregates above."
            ),
        ]
        all_rows: list[tuple[Value, ...]] = []
        all_keys = list(
            dict.fromkeys(
                k for ms in groups.values() for m in ms for k in self.variant_of[m].overrides
            )
        )
        for (algorithm, name), methods in groups.items():
            keys = list(dict.fromkeys(k for m in methods for k in self.variant_of[m].overrides))
            base = method_label(algorithm, BASE_VARIANT)
            entries: list[tuple[str, dict[str, Any]]] = [(base, {})] if base in self.methods else []
            entries += [(m, self.variant_of[m].overrides) for m in methods]
            points = []
            shown_rows = []
            base_task: dict[str, Interval] = {}
            base_overall: Interval | None = None
            for method, values in entries:
                per_task = {}
                for task in self.tasks:
                    interval = self.task_interval(method, task)
                    if interval is None:
                        continue
                    per_task[task] = interval
                    runs = len(self.by_cell[(method, task)])
                    all_rows.append(
                        (
                            algorithm,
                            name,
                            self.variant_of[method].label,
                            *(values.get(k) for k in all_keys),
                            task,
                            runs,
                            *interval_values(interval),
                        )
                    )
                columns = [
                    np.array([r.score for r in self.by_cell.get((method, t), [])])
                    for t in self.normalised
                ]
                overall = None
                if self.normalised and all(len(c) for c in columns):
                    overall = agg.bootstrap_task_mean(
                        columns, _seed(self.options, "sweep", method), self.options.task_reps
                    )
                    all_rows.append(
                        (
                            algorithm,
                            name,
                            self.variant_of[method].label,
                            *(values.get(k) for k in all_keys),
                            "mean over normalised tasks",
                            min(len(c) for c in columns),
                            *interval_values(overall),
                        )
                    )
                shown_rows.append(
                    (
                        "base"
                        if method == base
                        else ", ".join(f"{k}={_fmt_value(values[k])}" for k in keys if k in values),
                        *(shown_interval(per_task.get(t)) for t in self.tasks),
                        shown_interval(overall) if len(self.normalised) > 1 else "",
                    )
                )
                if method == base:
                    base_task, base_overall = per_task, overall
                else:
                    points.append(fig.SweepPoint(values, per_task, overall))
            filename = f"sweep_{_slug(algorithm)}_{_slug(name)}.png"
            if points:
                path = fig.sweep_plot(
                    f"{name} ({algorithm})",
                    keys,
                    points,
                    base_task,
                    base_overall,
                    self.sweep_groups(),
                    self.out / "figures" / filename,
                )
                self.figures.append(path)
            headers = ("point", *self.tasks, "mean over tasks" if len(self.normalised) > 1 else "")
            if len(self.normalised) <= 1:
                headers = headers[:-1]
                shown_rows = [r[:-1] for r in shown_rows]
            self.blocks += [
                Heading(f"{name} ({algorithm}): {', '.join(keys)}", 3),
                Table(
                    headers,
                    text_rows(shown_rows),
                    f"Sweep {name}: final score [95% CI]",
                    "tables/sweep.csv",
                ),
            ]
            if points:
                self.blocks.append(
                    FigureBlock(
                        f"figures/{filename}",
                        f"Sweep {name}: final score against each swept hyperparameter (per task, "
                        "95% CI; dotted: the base configuration)",
                    )
                )
        self.tables["sweep"] = DataTable(
            "sweep",
            ("algorithm", "sweep", "point", *all_keys, "task", "runs", *interval_columns("mean")),
            rows_of(all_rows),
        )

    def sweep_groups(self) -> list[tuple[str, list[str]]]:
        """Tasks sharing a y axis in sweep plots: the normalised ones, then each raw one alone."""
        groups: list[tuple[str, list[str]]] = []
        if self.normalised:
            groups.append(("normalised final score", list(self.normalised)))
        groups += [(f"{t}: raw return", [t]) for t in self.tasks if t not in self.normalised]
        return groups

    def provenance(self) -> None:
        results = self.results
        suite = results.suite
        counts = Counter(c.status for c in results.cells)
        self.blocks.append(Heading("Provenance"))
        evaluation = suite.get("eval", {})
        budgets = sorted({c.budget for c in results.cells if c.budget is not None})
        self.blocks += [
            Heading("Evaluation protocol", 3),
            BulletList(
                (
                    f"budget: {suite.get('budget')} env steps per run, the same for every "
                    "algorithm"
                    + (
                        f" (run configs: {', '.join(map(str, budgets))})"
                        if budgets and budgets != [suite.get("budget")]
                        else ""
                    ),
                    f"evaluation: at step 0, every {evaluation.get('interval')} env steps and at "
                    f"the end of the budget, {evaluation.get('episodes')} episodes of the "
                    "deterministic policy on a separate eval env; episode i of every evaluation "
                    "starts from the same seed, derived from the run seed",
                    f"final score: {self.rule.describe()}",
                    "success: an episode in which info['success'] was ever true",
                    f"seeds: {', '.join(str(s) for s in suite.get('seeds', []))}",
                    f"bootstrap: base seed {self.options.seed}; aggregates and ablations "
                    f"{self.options.reps} replicates, profiles and P(X > Y) "
                    f"{self.options.profile_reps}, per task {self.options.task_reps}, curves "
                    f"{self.options.curve_reps}",
                )
            ),
            Table(
                ("task", "score", "low", "high", "source"),
                text_rows(
                    [
                        (
                            t,
                            "raw return" if i.score is None else i.score.kind,
                            "–" if i.score is None else f"{i.score.low:g}",
                            "–" if i.score is None else f"{i.score.high:g}",
                            i.note if i.score is None else (i.score.source or "–"),
                        )
                        for t, i in results.tasks.items()
                    ]
                ),
                "Score normalisation per task (raw-return tasks are flagged and left out of "
                "the aggregates)",
            ),
        ]
        self.blocks += [
            Heading("Runs", 3),
            Paragraph(
                f"Results folder `{results.path}`, suite `{results.name}` from "
                f"`{results.source or '?'}`"
                + (f" with --set {' '.join(results.set_values)}" if results.set_values else "")
                + f": {len(results.cells)} cells; "
                + ", ".join(f"{counts[s]} {s}" for s in ("done", "failed", "unfinished", "missing"))
                + "."
            ),
        ]
        not_done = [c for c in results.cells if c.status != "done"]
        self.blocks.append(
            Table(
                ("status", "cell", "folder", "reason"),
                text_rows(
                    [
                        (c.status, f"{c.method} on {c.task}, seed {c.seed}", c.folder, c.reason)
                        for c in not_done
                    ]
                ),
                "Cells not in the scores (failed, unfinished or missing)",
            )
        )
        if self.unlisted:
            self.blocks.append(
                Table(
                    ("folder", "status", "on disk"),
                    text_rows([(n, "not scored", self._disk_state(n)) for n in self.unlisted]),
                    "Run folders on disk that suite.json does not list (earlier versions of the "
                    "suite; see suite-history/): not scored",
                )
            )
        if self.notes:
            self.blocks += [Paragraph("Left out, and why:"), BulletList(tuple(self.notes))]
        packages: dict[str, set[str]] = {}
        git: Counter[str] = Counter()
        pythons: Counter[str] = Counter()
        for cell in results.cells:
            for session in cell.provenance.get("sessions", []):
                for name, version in (session.get("packages") or {}).items():
                    packages.setdefault(name, set()).add(str(version))
                info = session.get("git") or {}
                sha = str(info.get("sha", "unknown"))
                git[sha[:12] + (" (dirty)" if info.get("dirty") else "")] += 1
                where = f"Python {session.get('python', '?')} on {session.get('platform', '?')}"
                pythons[where] += 1
        self.blocks += [
            Table(
                ("package", "versions in the runs"),
                text_rows(
                    [(n, ", ".join(sorted(v))) for n, v in sorted(packages.items())]
                    + [("(git)", ", ".join(f"{k}: {v} sessions" for k, v in sorted(git.items())))]
                    + [
                        (
                            "(python)",
                            "; ".join(f"{k}: {v} sessions" for k, v in sorted(pythons.items())),
                        )
                    ]
                ),
                "Versions recorded in the runs' provenance.json (a package with two versions "
                "means runs differ)",
            ),
            Table(
                ("package", "version"),
                text_rows([(p, _version(p)) for p in REPORT_PACKAGES]),
                "The report's own environment",
            ),
        ]
        rows = []
        score_of = {s.folder: s.score for s in self.scores}
        for c in results.cells:
            rows.append(
                (
                    c.folder,
                    c.algorithm,
                    c.variant,
                    c.task,
                    c.seed,
                    c.status,
                    len(c.steps),
                    c.last_step,
                    c.budget,
                    score_of.get(c.folder),
                    c.reason,
                )
            )
        self.tables["cells"] = DataTable(
            "cells",
            (
                "folder",
                "algorithm",
                "variant",
                "task",
                "seed",
                "status",
                "evaluations",
                "last_step",
                "budget",
                "final_score",
                "reason",
            ),
            rows_of(rows),
        )
        self.blocks.append(
            Table(
                ("folder", "status", "evaluations", "last step", "final score"),
                text_rows(
                    [(str(r[0]), str(r[5]), str(r[6]), shown(r[7]), shown(r[9])) for r in rows]
                ),
                "Every run folder of the suite",
                "tables/cells.csv",
            )
        )
        self.audit()

    def _disk_state(self, name: str) -> str:
        run = RunFolder(self.results.path / name)
        return "finished" if run.is_done() else "failed" if run.failed.is_file() else "unfinished"

    def audit(self) -> None:
        """The last reproducibility audit (`benchmark verify`, RESULTS/verify.json), if any."""
        self.blocks.append(Heading("Reproducibility audit", 3))
        path = self.results.path / AUDIT_FILE
        if not path.is_file():
            self.blocks.append(
                Paragraph(
                    f"No audit: `{AUDIT_FILE}` is absent (`python -m benchmark verify RESULTS` "
                    "reruns a sample of finished cells and compares their evaluation rows)."
                )
            )
            return
        try:
            audit = json.loads(path.read_text())
            if not isinstance(audit, dict) or not isinstance(audit.get("cells"), list):
                raise ValueError("expected an object with a list of cells")
            cells = audit["cells"]
            rows = []
            for entry in cells:
                folder = str(entry.get("folder", "?"))
                differences = list(entry.get("differences") or []) + list(
                    entry.get("provenance_differences") or []
                )
                rows.append(
                    (
                        folder,
                        str(entry.get("verdict", "?")),
                        str(entry.get("rerun_steps", "?")),
                        str(entry.get("rows_compared", "?")),
                        "–"
                        if not differences
                        else f"{len(differences)}: {differences[0]}"
                        + (" …" if len(differences) > 1 else ""),
                    )
                )
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            self.blocks.append(Paragraph(f"`{AUDIT_FILE}` cannot be read ({error}); not shown."))
            return
        steps = audit.get("steps")
        differ = sum(r[1] != "same" for r in rows)
        listed = {Path(c.folder).name for c in self.results.cells}
        elsewhere = [r[0] for r in rows if r[0] not in listed]
        self.blocks.append(
            Paragraph(
                f"The last `python -m benchmark verify` ran at {audit.get('time', '?')} "
                + (
                    f"on `{audit['results']}` "
                    if audit.get("results") not in (None, str(self.results.path.resolve()))
                    else ""
                )
                + f"(seed {audit.get('seed', '?')}): {len(rows)} of "
                f"{audit.get('finished_cells', '?')} finished cells rerun from their config.yaml "
                + (f"for at least {steps} env steps" if steps else "for their whole budget")
                + ", their evaluation rows (every column but wall time) and provenance (commit, "
                "package versions) compared with the stored ones: "
                + (f"{differ} differ." if differ else "every one the same.")
                + (
                    f" Audited folders not in this suite ({len(elsewhere)}): "
                    + ", ".join(f"`{n}`" for n in elsewhere)
                    + "."
                    if elsewhere
                    else ""
                )
            )
        )
        self.blocks.append(
            Table(
                ("folder", "verdict", "env steps rerun", "eval rows compared", "differences"),
                text_rows(rows),
                f"Verdict per audited cell ({AUDIT_FILE})",
            )
        )

    def summary(self) -> list[Block]:
        results = self.results
        counts = Counter(c.status for c in results.cells)
        description = str(results.suite.get("description") or "").strip()
        text = (
            f"{len(results.cells)} cells ({len(self.methods)} methods × {len(self.tasks)} tasks "
            f"× {len(results.suite.get('seeds', []))} seeds): "
            + ", ".join(f"{counts[s]} {s}" for s in ("done", "failed", "unfinished", "missing"))
            + f". Final score: {self.rule.describe()}."
        )
        blocks: list[Block] = [Paragraph(description)] if description else []
        blocks.append(Paragraph(text))
        not_done = counts["failed"] + counts["unfinished"] + counts["missing"]
        if not_done:
            blocks.append(
                Paragraph(
                    f"{not_done} cells are not in the scores; the Provenance section names each "
                    "with its reason."
                )
            )
        return blocks

    def build(self) -> None:
        short = [s for s in self.scores if s.evaluations <= self.rule.last_k]
        if short:
            self.notes.append(
                f"{len(short)} finished runs have {self.rule.last_k} evaluations or fewer, so "
                "their final score averages every evaluation, the one at step 0 included"
            )
        self.aggregate_section()  # the headline first, then the per-task detail
        self.final_scores()
        self.curves()
        self.training_curves()
        self.ablations()
        self.sweeps()
        if any(self.results.tasks[t].references for t in self.tasks):
            self.references()
        final_blocks = self.blocks
        self.blocks = []
        self.provenance()
        provenance = self.blocks
        self.blocks = self.summary() + final_blocks + provenance


def reference_total_steps(ref: Reference) -> int | None:
    """A reference's env steps over all its workers (per worker × workers if only that is given)."""
    if ref.env_steps is not None:
        return ref.env_steps
    if ref.env_steps_per_worker is not None and ref.workers is not None:
        return ref.env_steps_per_worker * ref.workers
    return None


def generate_report(
    results_dir: Path | str, out: Path | str | None = None, options: ReportOptions | None = None
) -> ReportOutput:
    """Write the report of a results folder (default out: reports/<results folder's name>/, which
    is reports/<suite name>/ for the default results/<suite name>). The report records the folder
    it was built from in source.json, with the run folders on disk that suite.json does not list
    (earlier versions of the suite: not scored, and named so in its Provenance section, beside the
    last `benchmark verify` audit of RESULTS/verify.json if there is one); a default out that
    holds the report of another results folder is refused (ResultsError: pass `out`)."""
    start = time.perf_counter()
    options = options or ReportOptions()
    results = load_results(results_dir, options.lookup)
    source = Path(results_dir).resolve()
    out_dir = Path(out) if out is not None else Path("reports") / source.name
    recorded = out_dir / "source.json"
    if out is None and recorded.is_file():
        try:
            earlier = json.loads(recorded.read_text()).get("results")
        except (OSError, ValueError, AttributeError):
            earlier = None
        if earlier not in (None, str(source)):
            raise ResultsError(
                f"{out_dir} holds the report of another results folder ({earlier}); "
                "choose a folder for this one with --out"
            )
    listed = {Path(c.folder).name for c in results.cells}
    unlisted = sorted(
        p.name
        for p in source.iterdir()
        if p.is_dir() and p.name not in listed and (p / "config.yaml").is_file()
    )
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    (out_dir / "tables").mkdir(parents=True, exist_ok=True)
    report = _Report(results, options, out_dir, unlisted)
    report.build()
    for table in report.tables.values():
        table.write(out_dir / "tables")
    title = f"Report: suite {results.name}"
    markdown = out_dir / "report.md"
    atomic_write_text(markdown, render_markdown(title, report.blocks))
    index = out_dir / "index.html"
    atomic_write_text(index, render_html(title, report.blocks, out_dir))
    atomic_write_text(
        recorded,
        json.dumps(
            {"results": str(source), "suite": results.name, "runs_not_in_suite": unlisted},
            indent=2,
        )
        + "\n",
    )
    return ReportOutput(
        out=out_dir,
        index=index,
        markdown=markdown,
        figures=report.figures,
        tables=report.tables,
        aggregates=report.aggregates,
        results=results,
        seconds=time.perf_counter() - start,
        notes=report.notes,
    )
