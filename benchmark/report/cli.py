"""`python -m benchmark report RESULTS [--out DIR]`: register it with `add_report_command`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def add_report_command(subparsers: Any) -> argparse.ArgumentParser:
    """Add the `report` command to a `parser.add_subparsers()` object; returns its parser."""
    from benchmark.report.aggregates import AGGREGATE_REPS, PROFILE_REPS
    from benchmark.report.scores import DEFAULT_LAST_K

    report = subparsers.add_parser(
        "report",
        help="write the report of a results folder (HTML, Markdown, figures, CSV tables)",
        description="Score every finished run of a results folder (from `run`) and write "
        "index.html (self-contained), report.md, figures/ and tables/: per-task final scores, "
        "aggregates across tasks with stratified bootstrap CIs (rliable), performance profiles, "
        "probability of improvement, ablations, sweeps and provenance. Failed, unfinished and "
        "missing cells are named, not hidden.",
    )
    report.add_argument(
        "results", type=Path, help="results folder holding suite.json, e.g. results/smoke"
    )
    report.add_argument(
        "--out",
        type=Path,
        default=None,
        help="report folder (default: reports/<results folder name>; refused if it holds the "
        "report of another results folder)",
    )
    report.add_argument(
        "--last-k",
        type=int,
        default=DEFAULT_LAST_K,
        metavar="K",
        help=f"final score = mean of a run's last K evaluations (default {DEFAULT_LAST_K})",
    )
    report.add_argument(
        "--reps",
        type=int,
        default=AGGREGATE_REPS,
        help=f"bootstrap replicates of aggregate CIs (default {AGGREGATE_REPS}, rliable's)",
    )
    report.add_argument(
        "--profile-reps",
        type=int,
        default=PROFILE_REPS,
        help=f"replicates of profiles and P(X > Y) (default {PROFILE_REPS})",
    )
    report.add_argument("--seed", type=int, default=0, help="seed of every bootstrap (default 0)")
    report.set_defaults(handler=run_report_command)
    return report


def run_report_command(args: argparse.Namespace) -> int:
    """The `report` command's handler: exit 0, or 2 with a message for a bad RESULTS."""
    from benchmark.report.build import generate_report
    from benchmark.report.context import ReportOptions
    from benchmark.report.load import ResultsError

    for name in ("last_k", "reps", "profile_reps"):
        if getattr(args, name) < 1:
            flag = "--" + name.replace("_", "-")
            value = getattr(args, name)
            print(f"{flag}: expected a positive integer, got {value}", file=sys.stderr)
            return EXIT_BAD_INPUT
    options = ReportOptions(
        last_k=args.last_k, reps=args.reps, profile_reps=args.profile_reps, seed=args.seed
    )
    try:
        output = generate_report(args.results, args.out, options)
    except ResultsError as error:
        print(f"report: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    statuses = ("done", "failed", "unfinished", "missing")
    counts = {s: len(output.results.by_status(s)) for s in statuses}
    print(
        f"report of {output.results.name}: {counts['done']}/{len(output.results.cells)} cells "
        f"done ({counts['failed']} failed, {counts['unfinished']} unfinished, "
        f"{counts['missing']} missing) in {output.seconds:.1f} s\n"
        f"  {output.index}\n  {output.markdown}\n  {output.out / 'figures'}/ "
        f"({len(output.figures)} figures)\n  {output.out / 'tables'}/ ({len(output.tables)} tables)"
    )
    import json

    record = json.loads((output.out / "source.json").read_text())
    print(f"  {record['cells']['completeness']}")
    unlisted = record.get("runs_not_in_suite", [])
    if unlisted:
        print(
            f"  not scored: {len(unlisted)} run folders on disk that suite.json does not list "
            "(earlier versions of the suite, see suite-history/): " + ", ".join(unlisted)
        )
    return EXIT_OK
