"""Provenance: the evaluation protocol, every cell and its status (each one not scored named with
its reason), what the report left out, the package versions of the runs and of the report, the
code and the run time of each method."""

from __future__ import annotations

import importlib.metadata
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from benchmark.report.context import ReportContext
from benchmark.report.render import Block, BulletList, Heading, Paragraph, Table
from benchmark.report.section import Section, joined
from benchmark.report.sections.runtime import runtime
from benchmark.report.tables import DataTable, Value, shown, text_rows
from benchmark.store import RunFolder

REPORT_PACKAGES = ("rliable", "arch", "numpy", "scipy", "pandas", "matplotlib", "seaborn")
"""The report's own dependencies, whose versions it states."""

STATUS_ORDER = ("done", "failed", "unfinished", "missing")

CELL_COLUMNS = (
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
    "state",
    "commit",
    "platform",
)


@dataclass(frozen=True)
class CellRow:
    """One run folder of the suite: its cell, status, progress and final score."""

    folder: str
    algorithm: str
    variant: str
    task: str
    seed: int
    status: str
    evaluations: int
    last_step: int | None
    budget: int | None
    final_score: float | None
    """None unless the run finished."""
    reason: str
    state: str
    """`finished`, `not started`, `interrupted at step S`, `failed: reason`, ..."""
    commit: str
    """The code its sessions ran (`cell_commits`), e.g. `db3e44f755ba`; empty if none ran."""
    platform: str
    """The numerics platforms its sessions ran on, e.g. `AVX2-AuthenticAMD`; empty if none ran."""

    def values(self) -> tuple[Value, ...]:
        """The row of tables/cells.csv (CELL_COLUMNS)."""
        return (
            self.folder,
            self.algorithm,
            self.variant,
            self.task,
            self.seed,
            self.status,
            self.evaluations,
            self.last_step,
            self.budget,
            self.final_score,
            self.reason,
            self.state,
            self.commit,
            self.platform,
        )

    def shown(self) -> tuple[str, ...]:
        """The row as the report shows it."""
        return (
            self.folder,
            self.status,
            str(self.evaluations),
            shown(self.last_step),
            shown(self.final_score),
        )


def provenance(context: ReportContext, notes: Sequence[str]) -> Section:
    """The Provenance section (the audit follows it: `sections.audit`).

    Args:
        context: the scored results.
        notes: what the context and the other sections left out, and why, in report order.

    Returns:
        The protocol, the runs and their statuses, the notes, the versions and the cells table.
    """
    return joined(
        Section(blocks=(Heading("Provenance"),)),
        _protocol(context),
        _runs(context),
        _notes(notes),
        _versions(context),
        _commits(context),
        runtime(context),
        _cells(context),
    )


def cell_commits(sessions: Sequence[dict]) -> list[str]:
    """The commits a run's sessions ran, in order, each once: the first 12 hex digits of the
    SHA, `(dirty)` where tracked files differed from it, `unknown` where git was not there.

    Args:
        sessions: the sessions its rows come from (`CellRecord.sessions`).

    Returns:
        The commits (more than one: the run was resumed on other code).
    """
    commits: dict[str, None] = {}
    for session in sessions:
        info = session.get("git") or {}
        sha = str(info.get("sha") or "unknown")[:12]
        commits[sha + (" (dirty)" if info.get("dirty") else "")] = None
    return list(commits)


def cell_platforms(sessions: Sequence[dict]) -> list[str]:
    """The numerics platforms a run's sessions ran on, in order, each once (`unknown` where a
    session recorded none)."""
    return list(dict.fromkeys(str(s.get("numerics") or "unknown") for s in sessions))


def _counts(values: Sequence[Sequence[str]]) -> dict[str, int]:
    """How many cells name each value (a cell naming several counts once for each)."""
    counts: dict[str, int] = {}
    for cell_values in values:
        for value in cell_values:
            counts[value] = counts.get(value, 0) + 1
    return counts


def _shown_counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{v} ({n} cells)" for v, n in sorted(counts.items())) or "none ran"


def _commits(context: ReportContext) -> Section:
    """Per method, the commits its cells ran, each method with more than one flagged: its
    cells measured different code; and the numerics platforms they ran on."""
    sessions: dict[str, list[Sequence[dict]]] = {}
    for cell in context.results.cells:
        sessions.setdefault(cell.method, []).append(cell.sessions)
    commits = {m: _counts([cell_commits(s) for s in runs]) for m, runs in sessions.items()}
    platforms = {m: _counts([cell_platforms(s) for s in runs]) for m, runs in sessions.items()}
    mixed = sorted(m for m, counts in commits.items() if len(counts) > 1)
    rows = [
        (
            method,
            _shown_counts(counts),
            "mixed: its cells ran different code" if method in mixed else "one commit",
            _shown_counts(platforms[method]),
        )
        for method, counts in commits.items()
    ]
    blocks: list[Block] = [
        Table(
            ("method", "commits (cells)", "", "numerics platforms (cells)"),
            text_rows(rows),
            "The code each method's cells ran (from their provenance; a resumed cell counts "
            "every commit its sessions ran), and the CPU kernels they ran on: the same seeded "
            "cell gives other last digits, and so another trajectory, on another platform; "
            "`verify` reruns each cell on a machine of its own platform",
        )
    ]
    if mixed:
        blocks.append(
            Paragraph(
                f"Mixed code: {', '.join(mixed)} ran more than one commit; their cells may not "
                "measure the same algorithm (tables/cells.csv gives each cell's commit)."
            )
        )
    return Section(tuple(blocks))


def _protocol(context: ReportContext) -> Section:
    """The evaluation protocol and each task's score normalisation."""
    results = context.results
    suite = results.suite
    evaluation = suite.get("eval", {})
    budgets = sorted({c.budget for c in results.cells if c.budget is not None})
    options = context.options
    protocol = BulletList(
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
            f"final score: {context.rule.describe()}",
            "success: an episode in which info['success'] was ever true",
            f"seeds: {', '.join(str(s) for s in suite.get('seeds', []))}",
            f"bootstrap: base seed {options.seed}; aggregates and ablations "
            f"{options.reps} replicates, profiles and P(X > Y) "
            f"{options.profile_reps}, per task {options.task_reps}, curves "
            f"{options.curve_reps}",
        )
    )
    normalisation = Table(
        ("task", "score", "low", "high", "source"),
        text_rows(
            (
                t,
                "raw return" if i.score is None else i.score.kind,
                "–" if i.score is None else f"{i.score.low:g}",
                "–" if i.score is None else f"{i.score.high:g}",
                i.note if i.score is None else (i.score.source or "–"),
            )
            for t, i in results.tasks.items()
        ),
        "Score normalisation per task (raw-return tasks are flagged and left out of "
        "the aggregates)",
    )
    return Section((Heading("Evaluation protocol", 3), protocol, normalisation))


def _disk_state(context: ReportContext, name: str) -> str:
    """What a run folder that suite.json does not list holds: finished, failed or unfinished."""
    run = RunFolder(context.results.path / name)
    return "finished" if run.is_done() else "failed" if run.failed.is_file() else "unfinished"


def _runs(context: ReportContext) -> Section:
    """The results folder, its cells by status, those not scored and the unlisted folders."""
    results = context.results
    counts = Counter(c.status for c in results.cells)
    blocks: list[Block] = [
        Heading("Runs", 3),
        Paragraph(
            f"Results folder `{results.path}`, suite `{results.name}` from "
            f"`{results.source or '?'}`"
            + (f" with --set {' '.join(results.set_values)}" if results.set_values else "")
            + f": {len(results.cells)} cells; "
            + ", ".join(f"{counts[s]} {s}" for s in STATUS_ORDER)
            + "."
        ),
        Table(
            ("status", "cell", "folder", "reason"),
            text_rows(
                (c.status, f"{c.method} on {c.task}, seed {c.seed}", c.folder, c.reason)
                for c in results.cells
                if c.status != "done"
            ),
            "Cells not in the scores (failed, unfinished or missing)",
        ),
    ]
    if context.unlisted:
        blocks.append(
            Table(
                ("folder", "status", "on disk"),
                text_rows((n, "not scored", _disk_state(context, n)) for n in context.unlisted),
                "Run folders on disk that suite.json does not list (earlier versions of the "
                "suite; see suite-history/): not scored",
            )
        )
    return Section(tuple(blocks))


def _notes(notes: Sequence[str]) -> Section:
    if not notes:
        return Section()
    return Section((Paragraph("Left out, and why:"), BulletList(tuple(notes))))


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _run_versions(context: ReportContext) -> list[tuple[str, str]]:
    """(package, its versions) from the runs' provenance.json, then (git) and (python) rows."""
    packages: dict[str, set[str]] = {}
    git: Counter[str] = Counter()
    pythons: Counter[str] = Counter()
    for cell in context.results.cells:
        for session in cell.sessions:
            for name, version in (session.get("packages") or {}).items():
                packages.setdefault(name, set()).add(str(version))
            info = session.get("git") or {}
            sha = str(info.get("sha", "unknown"))
            git[sha[:12] + (" (dirty)" if info.get("dirty") else "")] += 1
            where = f"Python {session.get('python', '?')} on {session.get('platform', '?')}"
            pythons[where] += 1
    return [
        *((n, ", ".join(sorted(v))) for n, v in sorted(packages.items())),
        ("(git)", ", ".join(f"{k}: {v} sessions" for k, v in sorted(git.items()))),
        ("(python)", "; ".join(f"{k}: {v} sessions" for k, v in sorted(pythons.items()))),
    ]


def _versions(context: ReportContext) -> Section:
    """The versions the runs recorded, and the report's own."""
    runs = Table(
        ("package", "versions in the runs"),
        text_rows(_run_versions(context)),
        "Versions recorded in the runs' provenance.json (a package with two versions "
        "means runs differ)",
    )
    own = Table(
        ("package", "version"),
        text_rows((p, _version(p)) for p in REPORT_PACKAGES),
        "The report's own environment",
    )
    return Section((runs, own))


def _cells(context: ReportContext) -> Section:
    """Every run folder of the suite: the cells table and its rendering."""
    score_of = {s.folder: s.score for s in context.scores}
    rows = [
        CellRow(
            folder=c.folder,
            algorithm=c.algorithm,
            variant=c.variant,
            task=c.task,
            seed=c.seed,
            status=c.status,
            evaluations=len(c.steps),
            last_step=c.last_step,
            budget=c.budget,
            final_score=score_of.get(c.folder),
            reason=c.reason,
            state=progress.state,
            commit=" + ".join(cell_commits(c.sessions)),
            platform=" + ".join(cell_platforms(c.sessions)),
        )
        for c, progress in zip(context.results.cells, context.progress, strict=True)
    ]
    table = DataTable("cells", CELL_COLUMNS, tuple(r.values() for r in rows))
    block = Table(
        ("folder", "status", "evaluations", "last step", "final score"),
        text_rows(r.shown() for r in rows),
        "Every run folder of the suite",
        "tables/cells.csv",
    )
    return Section((block,), (table,))
