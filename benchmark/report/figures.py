"""The report's figures (matplotlib with seaborn's styles), written as PNG files.

Every figure is saved with fixed PNG metadata, so the same inputs give the same bytes on the same
matplotlib version.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from benchmark.report.aggregates import AGGREGATE_METRICS, Interval

DPI = 110
STYLE = "whitegrid"


# Okabe & Ito's colourblind-safe colours, reordered so that the first six (a suite's usual
# methods) are far apart: seaborn's "colorblind" order puts orange, vermillion and brown among
# them. Black is left out: the reference lines are dark grey.
DISTINCT_COLORS = (
    "#0072B2",  # blue
    "#E69F00",  # orange
    "#009E73",  # bluish green
    "#CC79A7",  # reddish purple
    "#56B4E9",  # sky blue
    "#999999",  # grey
    "#D55E00",  # vermillion
    "#F0E442",  # yellow
)


def method_colors(methods: Sequence[str]) -> dict[str, tuple[float, float, float]]:
    """A stable colour per method (`DISTINCT_COLORS` in order, husl for more methods)."""
    palette = (
        sns.color_palette(DISTINCT_COLORS[: len(methods)])
        if len(methods) <= len(DISTINCT_COLORS)
        else sns.color_palette("husl", len(methods))
    )
    return {
        m: (float(c[0]), float(c[1]), float(c[2])) for m, c in zip(methods, palette, strict=True)
    }


def _steps_label(x: float, _: object) -> str:
    """An env-step tick in thousands (`20k`)."""
    return f"{x / 1000:g}k"


def save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return path


@dataclass(frozen=True)
class Curve:
    """One method's mean score over a task's evaluation steps, with a 95% CI band."""

    steps: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: int


@dataclass(frozen=True)
class ReferenceLine:
    """A published number drawn beside ours."""

    label: str
    value: float
    env_steps: int | None


def _panels(count: int, ncols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    """A figure of `count` panels, `ncols` a row at most (each `size` inches), extras hidden."""
    ncols = min(ncols, count)
    nrows = math.ceil(count / ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(size[0] * ncols, size[1] * nrows),
        squeeze=False,
        layout="constrained",
    )
    for ax in list(axes.flat)[count:]:
        ax.set_visible(False)
    return fig, axes


def _curves(
    ax: plt.Axes,
    curves: Mapping[str, Curve],
    colors: Mapping[str, Any],
    lw: float,
    handles: dict[str, Any],
) -> None:
    """Each curve's mean line and (where finite) its band, its first line kept in `handles`."""
    for label, curve in curves.items():
        (line,) = ax.plot(curve.steps, curve.mean, color=colors[label], lw=lw)
        handles.setdefault(label, line)
        if np.isfinite(curve.low).any():
            ax.fill_between(curve.steps, curve.low, curve.high, color=colors[label], alpha=0.2)


def _legend_below(fig: Figure, handles: Mapping[str, Any]) -> None:
    fig.legend(
        list(handles.values()),
        list(handles),
        loc="outside lower center",
        ncols=min(4, len(handles)),
        fontsize=9,
        frameon=False,
    )


def sample_efficiency(
    curves: Mapping[str, Mapping[str, Curve]],
    references: Mapping[str, Sequence[ReferenceLine]],
    ylabels: Mapping[str, str],
    colors: Mapping[str, tuple[float, float, float]],
    path: Path,
    title: str = "Sample efficiency: mean over runs, shaded 95% bootstrap CI",
    workers: Mapping[str, int] | None = None,
    notes: Mapping[str, str] | None = None,
) -> Path:
    """A panel per task: each method's mean score against env steps, 95% CI band, references.

    `workers` (task → the reference's worker count): such a panel gets a second x axis on top
    in env steps per worker (total / workers), the axis the reference's own curves use. `notes`
    (task → text): written in the panel's top left corner (its partial and missing methods)."""
    tasks = list(curves)
    with sns.axes_style(STYLE):
        fig, axes = _panels(len(tasks), 3, (4.6, 3.4))
        handles: dict[str, Any] = {}
        for ax, task in zip(axes.flat, tasks, strict=False):
            _curves(ax, curves[task], colors, 1.8, handles)
            for i, ref in enumerate(references.get(task, [])):
                line = ax.axhline(
                    ref.value, color="0.25", ls=("--", ":", "-.")[i % 3], lw=1.2, zorder=1
                )
                handles.setdefault(ref.label, line)
                if ref.env_steps is not None:
                    ax.plot([ref.env_steps], [ref.value], marker="o", color="0.25", ms=4)
            ax.set_title(task, fontsize=10)
            note = (notes or {}).get(task)
            if note:
                _corner_note(ax, note)
            ax.set_xlabel("env steps")
            ax.set_ylabel(ylabels.get(task, "score"))
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
            n = (workers or {}).get(task)
            if n:
                top = ax.secondary_xaxis(
                    "top", functions=(lambda x, n=n: x / n, lambda x, n=n: x * n)
                )
                top.set_xlabel(f"env steps per worker (÷ {n}, as the reference's)", fontsize=8)
                # thousands on the tick labels: an offset text ("1e4") would sit on the title
                top.xaxis.set_major_formatter(FuncFormatter(_steps_label))
        _legend_below(fig, handles)
        fig.suptitle(title, fontsize=11)
    return save(fig, path)


def _corner_note(ax: plt.Axes, note: str, width: int = 62) -> None:
    """`note` in the panel's top left corner, wrapped, with head room above the data and the
    reference lines so that it covers neither."""
    lines = textwrap.wrap(note, width)
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + (0.02 + 0.07 * len(lines)) * (high - low))
    ax.text(
        0.01,
        0.99,
        "\n".join(lines),
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=7,
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1},
    )


def _interval_axis(
    ax: plt.Axes,
    labels: Sequence[str],
    intervals: Sequence[Interval],
    colors: Sequence[tuple[float, float, float]],
) -> None:
    """Horizontal CI bars with the point estimate marked, one row per label (first on top)."""
    for row, (interval, color) in enumerate(zip(intervals, colors, strict=True)):
        y = len(labels) - 1 - row
        if math.isfinite(interval.low) and math.isfinite(interval.high):
            ax.barh(
                y,
                interval.high - interval.low,
                left=interval.low,
                height=0.6,
                color=color,
                alpha=0.75,
            )
        ax.plot([interval.estimate] * 2, [y - 0.3, y + 0.3], color="k", lw=2)
    ax.set_yticks(range(len(labels)), list(reversed(labels)))
    ax.set_ylim(-0.6, len(labels) - 0.4)
    # Room on both sides, so that an interval never looks like the whole axis.
    ax.use_sticky_edges = False  # bars would pin the axis to their left edge
    ax.margins(x=0.25)


def aggregate_plot(
    aggregates: Mapping[str, Mapping[str, Interval]],
    colors: Mapping[str, tuple[float, float, float]],
    path: Path,
) -> Path:
    """rliable's interval plot: a panel per aggregate metric, a bar (95% CI) per method."""
    methods = list(aggregates)
    with sns.axes_style(STYLE):
        fig, axes = plt.subplots(
            1,
            len(AGGREGATE_METRICS),
            figsize=(3.2 * len(AGGREGATE_METRICS), 1.4 + 0.45 * len(methods)),
            sharey=True,
            layout="constrained",
        )
        for ax, metric in zip(axes, AGGREGATE_METRICS, strict=True):
            _interval_axis(
                ax,
                methods,
                [aggregates[m][metric] for m in methods],
                [colors[m] for m in methods],
            )
            ax.set_title(metric + (" (lower is better)" if metric == "Optimality gap" else ""))
            ax.set_xlabel("normalised score")
        fig.suptitle(
            "Aggregates across tasks: point estimate (black) and stratified bootstrap 95% CI",
            fontsize=11,
        )
    return save(fig, path)


def profile_plot(
    taus: np.ndarray,
    profiles: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    colors: Mapping[str, tuple[float, float, float]],
    path: Path,
) -> Path:
    """Performance profiles: fraction of runs with a score above τ, with 95% CI bands."""
    with sns.axes_style(STYLE):
        fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
        for method, (profile, low, high) in profiles.items():
            ax.plot(taus, profile, color=colors[method], lw=2, label=method)
            ax.fill_between(taus, low, high, color=colors[method], alpha=0.2)
        ax.set_xlabel("normalised score τ")
        ax.set_ylabel("fraction of runs with score > τ")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title("Performance profiles (score distributions), 95% CI bands", fontsize=11)
        ax.legend(fontsize=9, frameon=False)
    return save(fig, path)


def improvement_plot(
    pairs: Sequence[tuple[str, str, Interval]],
    colors: Mapping[str, tuple[float, float, float]],
    path: Path,
) -> Path:
    """P(X > Y) for each pair, with 95% CIs; 0.5 (no difference) marked."""
    labels = [f"P({x} > {y})" for x, y, _ in pairs]
    with sns.axes_style(STYLE):
        fig, ax = plt.subplots(figsize=(6.4, 1.4 + 0.45 * len(pairs)), layout="constrained")
        _interval_axis(ax, labels, [p for _, _, p in pairs], [colors[x] for x, _, _ in pairs])
        ax.axvline(0.5, color="0.3", ls="--", lw=1)
        ax.set_xlim(0, 1)
        ax.set_xlabel("probability of improvement")
        ax.set_title("Probability of improvement, stratified bootstrap 95% CI", fontsize=11)
    return save(fig, path)


def ablation_plot(
    rows: Sequence[tuple[str, Mapping[str, Interval]]],
    colors: Sequence[tuple[float, float, float]],
    path: Path,
) -> Path:
    """Each ablation's IQM and mean difference from its base (95% CI); 0 marked."""
    labels = [label for label, _ in rows]
    with sns.axes_style(STYLE):
        fig, axes = plt.subplots(
            1, 2, figsize=(9.6, 1.4 + 0.5 * len(rows)), sharey=True, layout="constrained"
        )
        for ax, metric in zip(axes, ("IQM", "Mean"), strict=True):
            _interval_axis(ax, labels, [d[metric] for _, d in rows], list(colors))
            ax.axvline(0.0, color="0.3", ls="--", lw=1)
            ax.set_title(f"{metric}(variant) − {metric}(base)")
            ax.set_xlabel("difference in normalised score")
        fig.suptitle("Ablations against their base, bootstrap 95% CI", fontsize=11)
    return save(fig, path)


@dataclass(frozen=True)
class SweepPoint:
    """One sweep configuration's scores."""

    values: Mapping[str, object]
    per_task: Mapping[str, Interval]
    overall: Interval | None
    """Mean over the normalised tasks (None if no task is normalised or one lacks runs)."""


def _numeric(values: Sequence[object]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def sweep_plot(
    name: str,
    keys: Sequence[str],
    points: Sequence[SweepPoint],
    base: Mapping[str, Interval],
    base_overall: Interval | None,
    groups: Sequence[tuple[str, Sequence[str]]],
    path: Path,
) -> Path:
    """Score against each swept hyperparameter (like DSR's Fig. 9).

    A column per swept key; a row per group of tasks sharing a y axis (`(ylabel, tasks)`: the
    normalised tasks together, each raw-return task on its own). Each task is a series with 95%
    CIs; the mean over the normalised tasks is drawn in black (first group); dotted lines are the
    base configuration.
    """
    all_tasks = [t for _, tasks in groups for t in tasks]
    task_colors = dict(zip(all_tasks, sns.color_palette("colorblind", len(all_tasks)), strict=True))
    with sns.axes_style(STYLE):
        fig, axes = plt.subplots(
            len(groups),
            len(keys),
            figsize=(4.8 * len(keys), 3.4 * len(groups)),
            squeeze=False,
            layout="constrained",
        )
        for row, (ylabel, tasks) in enumerate(groups):
            for ax, key in zip(axes[row], keys, strict=True):
                _sweep_axis(ax, key, len(keys) == 1, points, tasks, task_colors, base)
                if row == 0 and base_overall is not None and len(tasks) > 1:
                    _sweep_series(
                        ax,
                        key,
                        len(keys) == 1,
                        points,
                        [p.overall for p in points],
                        (0.0, 0.0, 0.0),
                        2.2,
                        "mean over normalised tasks",
                    )
                    ax.axhline(base_overall.estimate, color="k", ls=":", lw=1.2)
                ax.set_xlabel(key)
                ax.set_ylabel(ylabel)
        _sweep_legend(fig, axes, bool(base))
        fig.suptitle(
            f"Sweep '{name}': final score against each hyperparameter (mean, 95% CI)", fontsize=11
        )
    return save(fig, path)


def _sweep_legend(fig: Figure, axes: np.ndarray, with_base: bool) -> None:
    """One legend below the panels: the series of each row's first panel, then the base."""
    handles: list[Any] = []
    labels: list[str] = []
    for ax in axes[:, 0]:
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    if with_base:
        handles.append(plt.Line2D([], [], color="0.3", ls=":"))
        labels.append("base (suite's config)")
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=min(4, len(labels)),
        fontsize=9,
        frameon=False,
    )


def _sweep_x(ax: plt.Axes, key: str, points: Sequence[SweepPoint]) -> list[float]:
    values = [p.values.get(key) for p in points]
    if _numeric(values):
        xs = [float(v) for v in values]  # type: ignore[arg-type]
        if min(xs) > 0 and max(xs) / min(xs) >= 10:
            ax.set_xscale("log")
        return xs
    labels = sorted({str(v) for v in values})
    ax.set_xticks(range(len(labels)), labels)
    return [float(labels.index(str(v))) for v in values]


def _sweep_series(
    ax: plt.Axes,
    key: str,
    connect: bool,
    points: Sequence[SweepPoint],
    intervals: Sequence[Interval | None],
    color: tuple[float, ...],
    lw: float,
    label: str,
) -> bool:
    """Draw one series; False (nothing drawn) where no point has an interval."""
    xs = _sweep_x(ax, key, points)
    order = [i for i in np.argsort(xs, kind="stable") if intervals[i] is not None]
    if not order:
        return False
    chosen = [intervals[i] for i in order]
    est = np.array([iv.estimate for iv in chosen if iv is not None])
    lo = np.array([iv.low for iv in chosen if iv is not None])
    hi = np.array([iv.high for iv in chosen if iv is not None])
    yerr = np.vstack([est - lo, hi - est])
    ax.errorbar(
        [xs[i] for i in order],
        est,
        yerr=np.where(np.isfinite(yerr), yerr, 0.0),
        color=color,
        lw=lw if connect else 0,
        marker="o",
        ms=5,
        capsize=3,
        elinewidth=1,
        label=label,
    )
    return True


def _sweep_axis(
    ax: plt.Axes,
    key: str,
    connect: bool,
    points: Sequence[SweepPoint],
    tasks: Sequence[str],
    colors: Mapping[str, Any],
    base: Mapping[str, Interval],
) -> None:
    for task in tasks:
        drawn = _sweep_series(
            ax,
            key,
            connect,
            points,
            [p.per_task.get(task) for p in points],
            tuple(colors[task]),
            1.2,
            task,
        )
        if task in base:
            # A task no sweep point has reached yet (a partial suite) shows only its base line,
            # which then needs its own legend entry.
            label = None if drawn else f"{task} (base only: no sweep point yet)"
            ax.axhline(base[task].estimate, color=colors[task], ls=":", lw=1, label=label)


def diagnostics_plot(
    method: str,
    curves: Mapping[str, Mapping[str, Curve]],
    colors: Mapping[str, tuple[float, float, float]],
    path: Path,
) -> Path:
    """A panel per logged quantity of one method: a line per task (its runs' mean), shaded from
    their minimum to their maximum; a log axis where a panel's values are all positive and span
    at least 100x."""
    keys = list(curves)
    with sns.axes_style(STYLE):
        fig, axes = _panels(len(keys), 4, (3.6, 2.6))
        handles: dict[str, Any] = {}
        for ax, key in zip(axes.flat, keys, strict=False):
            _curves(ax, curves[key], colors, 1.4, handles)
            low = min(float(c.low.min()) for c in curves[key].values())
            high = max(float(c.high.max()) for c in curves[key].values())
            if low > 0 and high >= 100 * low:
                ax.set_yscale("log")
            ax.set_title(key, fontsize=9)
            ax.tick_params(labelsize=8)
            ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
        _legend_below(fig, handles)
        fig.suptitle(f"{method}: training diagnostics against env steps", fontsize=11)
    return save(fig, path)
