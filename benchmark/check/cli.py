"""`python -m benchmark check`: the command's options, its output and its exit status."""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmark.check.contract import check_algorithm
from benchmark.check.fresh import FreshProcess
from benchmark.check.results import CheckResult
from benchmark.check.settings import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, FLAT_TASK, SKILL_TASK
from benchmark.check.subject import BadInput, Subject, make_subject


def format_result(result: CheckResult) -> str:
    """A result as the command prints it: `passed  title`, or `FAILED  title` and its problems."""
    mark = "passed" if result.passed else "FAILED"
    lines = [f"  {mark}  {result.name}: {result.title}"]
    lines += [f"            {problem}" for problem in result.problems]
    return "\n".join(lines)


def describe_subject(subject: Subject) -> str:
    """The first line of the command's output: what runs, on what, for how long."""
    cell = subject.cell
    small = ", ".join(f"{k}={v}" for k, v in subject.overrides.items() if k != "skills")
    skills = subject.overrides.get("skills")
    return (
        f"check {subject.entry.name} on {subject.task}: {cell.budget} env steps, evaluated every "
        f"{cell.eval.interval}, seeds 0 and 1"
        + (f"; config: {small}" if small else "; config: its defaults")
        + (f"; skill model: {skills['preset']} preset, tiny" if isinstance(skills, dict) else "")
    )


def add_check_command(subparsers: Any) -> argparse.ArgumentParser:
    command = subparsers.add_parser(
        "check",
        help="check that an algorithm keeps the harness's contract (seconds to a minute)",
        description="Run an algorithm for a few hundred env steps on a small task, through the "
        "harness, and check every promise the harness relies on: config fields documented, "
        "unknown keys rejected, defaults and preset valid; the same seed gives the same rows "
        "and another seed others; training stops at the budget, evaluations at the interval; "
        "a run stopped at a checkpoint, or killed with SIGKILL and resumed in a fresh process, "
        "gives the same rows; load_state_dict(state_dict()) restores the state; a skill-based "
        "algorithm loads the skill model its config names. Exits 0 when all pass, 1 otherwise, "
        "2 for bad input.",
    )
    command.add_argument("algorithm", help="registry name (`python -m benchmark list algorithms`)")
    command.add_argument(
        "--task",
        default=None,
        help=f"task (default: {SKILL_TASK} for a skill-based algorithm, else {FLAT_TASK})",
    )
    command.add_argument(
        "--preset", default=None, help="skill preset of a skill-based algorithm (default: its own)"
    )
    command.add_argument(
        "--set",
        dest="set_values",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field of the algorithm, e.g. --set batch_size=64 (VALUE is "
        "YAML); repeatable",
    )
    command.add_argument(
        "--budget", type=int, default=None, help="env steps per run (default: a few hundred)"
    )
    command.add_argument(
        "--artifacts",
        type=Path,
        default=None,
        help="artifact store for the tiny skill model (default: a temporary one)",
    )
    command.add_argument(
        "--scratch", type=Path, default=None, help="keep the runs here (default: temporary)"
    )
    command.set_defaults(handler=run_check_command)
    return command


def run_check_command(args: argparse.Namespace) -> int:
    """The `check` command: exit 0 all passed, 1 a check failed, 2 bad input."""
    if args.budget is not None and args.budget < 1:
        print(f"--budget: expected a positive integer, got {args.budget}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with contextlib.ExitStack() as stack:
        scratch = args.scratch or Path(stack.enter_context(tempfile.TemporaryDirectory()))
        artifacts = args.artifacts or scratch / "artifacts"
        try:
            subject = make_subject(
                args.algorithm,
                task=args.task,
                preset=args.preset,
                set_values=args.set_values,
                budget=args.budget,
                scratch=Path(scratch) / "runs",
                artifacts=Path(artifacts).resolve(),
            )
        except BadInput as error:
            print(f"check: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        return _run_and_print(subject, stack.enter_context(FreshProcess()))
    return EXIT_FAILED  # not reached


def _run_and_print(subject: Subject, fresh: FreshProcess) -> int:
    started = time.monotonic()
    print(describe_subject(subject), flush=True)
    results = check_algorithm(subject, fresh, lambda r: print(format_result(r), flush=True))
    failed = [r for r in results if not r.passed]
    seconds = time.monotonic() - started
    if not failed:
        print(f"all {len(results)} checks passed ({seconds:.0f} s)")
        return EXIT_OK
    print(
        f"{len(failed)} of {len(results)} checks failed ({seconds:.0f} s): "
        + ", ".join(r.name for r in failed)
    )
    return EXIT_FAILED
