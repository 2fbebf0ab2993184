"""Command line: `python -m benchmark {run,list,report,dataset,skills} ...` (see each `--help`)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from benchmark.launchers.local import Summary
    from benchmark.resolved import ResolvedRun
    from benchmark.runner import RunOptions, RunResult
    from benchmark.spec import Suite
    from benchmark.store import PreparedResults
    from benchmark.tasks import TaskSpec

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_BROKEN_PIPE = 141
"""128 + SIGPIPE: what a shell reports for a writer whose reader left (`list --json | head`)."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        code: int = args.handler(args)
        sys.stdout.flush()  # here, so that a closed pipe is seen here and not at exit
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    return code


def _silence_stdout() -> None:
    """The reader of stdout is gone: point stdout at /dev/null so that the interpreter's own
    flush at exit does not fail again (Python's documented remedy for SIGPIPE)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (tests capture it)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmark",
        description="The reproducibility benchmark for skill-based RL.",
    )
    from benchmark import __version__

    parser.add_argument(
        "--version", action="version", version=f"skillbench {__version__}", help="print the version"
    )
    commands = parser.add_subparsers(metavar="COMMAND")
    _add_run_command(commands)
    _add_list_command(commands)

    from benchmark.artifacts.cli import add_dataset_command, add_skills_command
    from benchmark.report.cli import add_report_command

    add_report_command(commands)
    from benchmark.check import add_check_command
    from benchmark.merge import add_merge_command
    from benchmark.status import add_status_command
    from benchmark.verify import add_verify_command

    add_status_command(commands)
    add_verify_command(commands)
    add_check_command(commands)
    add_merge_command(commands)
    add_dataset_command(commands)
    add_skills_command(commands)
    return parser


def _add_run_command(commands: Any) -> None:
    """The `run` command and its flags."""
    run = commands.add_parser(
        "run",
        help="run every cell of a suite (resumably)",
        description="Run every (task × algorithm × variant × seed) cell of a suite file. Finished "
        "runs are skipped, interrupted ones resume from their last checkpoint. The suite is fully "
        "validated first; a bad one exits 2 having written nothing.",
    )
    run.add_argument("suite", type=Path, help="suite YAML file, e.g. suites/smoke.yaml")
    run.add_argument(
        "--results", type=Path, default=None, help="results folder (default: results/<suite name>)"
    )
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel runs (default: the number of cores); 1 runs in this process",
    )
    run.add_argument(
        "--set",
        dest="set_values",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a suite key, e.g. --set budget=2000 "
        "--set algorithms.sac.batch_size=64 (VALUE is YAML); repeatable",
    )
    run.add_argument(
        "--artifacts",
        type=Path,
        default=Path("artifacts"),
        help="artifact store for datasets and skill models (default: artifacts/)",
    )
    run.add_argument(
        "--skills-from",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="a results folder whose carried skill models (DIR/skills/<hash>/) the store may "
        "take, verified, instead of collecting and training them; repeatable",
    )
    run.add_argument(
        "--launcher",
        choices=["local", "ray"],
        default="local",
        help="local: a process pool on this machine (default); ray: one Ray task per run, on "
        "the cluster at RAY_ADDRESS or a local one (needs the 'ray' extra)",
    )
    _add_run_mode_flags(run)
    _add_run_scope_flags(run)
    run.set_defaults(handler=_cmd_run)


def _add_run_scope_flags(run: argparse.ArgumentParser) -> None:
    """The flags of `run` that choose which part of a suite runs now: a time limit, an
    algorithm subset, a shard."""
    run.add_argument(
        "--time-limit",
        default=None,
        metavar="DURATION",
        help="stop within DURATION (90m, 2h30m, 5400): start only the cells and artifact "
        "builds the cost model predicts to end inside it, checkpoint the running cells at "
        "the limit, exit 0 with a summary; the same command resumes",
    )
    run.add_argument(
        "--fill",
        action="store_true",
        help="with --time-limit: where no queued cell fits any more, start the shortest anyway "
        "(if 10 min are left); it checkpoints at the limit and goes on in the next launch on "
        "this disk",
    )
    run.add_argument(
        "--algorithms",
        default=None,
        metavar="NAME[,NAME]",
        help="run only these algorithms' cells (the results folder still records the whole "
        "suite; the others run in a later command)",
    )
    run.add_argument(
        "--shard",
        default=None,
        metavar="K/N",
        help="run only shard K of N of the suite's cells (a split by cell id, balanced by "
        "predicted cost, the same on every machine); `benchmark merge` joins the shards",
    )


def _add_run_mode_flags(run: argparse.ArgumentParser) -> None:
    """The flags of `run` that change what it does: dry run, replacing, rerunning."""
    run.add_argument(
        "--dry-run",
        action="store_true",
        help="validate, list the cells and estimate the cost without running anything: per "
        "algorithm the cells, env steps and CPU time, the artifacts to build (with their "
        "time) or reuse, the cells already done and the wall time for --workers. Rates come "
        "from finished runs of this machine, or from short probes (cached in --artifacts); "
        "nothing is written to the results folder",
    )
    run.add_argument(
        "--no-probe",
        action="store_true",
        help="with --dry-run: run no probes; estimate from cached probes and finished runs only",
    )
    run.add_argument(
        "--builds-only",
        action="store_true",
        help="build the datasets and skill models the cells need (with --time-limit: what fits, "
        "a model's training kept per epoch in the results folder) and start no cell",
    )
    run.add_argument(
        "--replace-suite",
        action="store_true",
        help="run into a results folder that holds another suite (by name); its suite.json is "
        "kept in suite-history/ and its runs stay on disk",
    )
    run.add_argument(
        "--rerun-modified",
        action="store_true",
        help="rerun finished cells whose files changed since they finished (checksums in "
        "done.json); their old folders are kept under replaced/",
    )


def _add_list_command(commands: Any) -> None:
    """The `list` command and its flags."""
    show = commands.add_parser(
        "list",
        help="show registered algorithms (with config fields) and tasks (with metadata)",
        description="Show every registered algorithm with its config fields and defaults, and "
        "every task with its metadata.",
    )
    show.add_argument(
        "what",
        nargs="?",
        choices=["algorithms", "tasks"],
        default=None,
        help="only algorithms or only tasks",
    )
    show.add_argument("--json", action="store_true", help="machine-readable output")
    show.set_defaults(handler=_cmd_list)


def _cmd_run(args: argparse.Namespace) -> int:
    from benchmark.plan import before_first_update, expand
    from benchmark.spec import SuiteError, load_suite

    if args.workers is not None and args.workers < 1:
        print(f"--workers: expected a positive integer, got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        suite = load_suite(args.suite, args.set_values)
    except SuiteError as error:
        print(f"invalid suite:\n{error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    cells = expand(suite)
    try:
        selected = _selected_cells(cells, args)
    except ValueError as error:
        print(error, file=sys.stderr)
        return EXIT_BAD_INPUT
    for warning in before_first_update(selected):
        print(f"warning: {warning}", file=sys.stderr)
    results = args.results or Path("results") / suite.name
    if args.dry_run:
        _import_skill_models(selected, args)
        return _dry_run(selected, results, args)
    prepared = _prepare_results(results, suite, cells, args)
    if not prepared.ready:
        return EXIT_FAILED if prepared.error is not None else EXIT_BAD_INPUT
    _import_skill_models(selected, args)
    from benchmark.runner import RunOptions  # torch: not before the suite is validated

    # absolute: pool workers and Ray nodes may not share this process's working directory
    options = RunOptions(suite.checkpoint.keep, args.artifacts.resolve())
    try:
        summary = _launch(selected, results, options, args)
    except KeyboardInterrupt:  # the second Ctrl-C: the runs were killed at once
        print(
            "\ninterrupted at once: each run's last checkpoint remains; run the same command "
            "again to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except OSError as error:  # the results folder cannot be written (full disk, permissions)
        print(
            f"stopped: cannot write to {results}: {error}. Finished runs are kept (each "
            "done.json is written last, atomically); fix the cause and run the same command "
            "again to resume",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return _report_launch(summary, selected, results, prepared.modified, _resume_command(args))


def _selected_cells(cells: Sequence[ResolvedRun], args: argparse.Namespace) -> list[ResolvedRun]:
    """The cells this command runs: `--algorithms`, then `--shard`, of the suite's cells; also
    checks `--time-limit` and the launcher it needs. Raises ValueError saying what was wrong."""
    from benchmark.launchers.time_limit import parse_duration

    args.time_limit_s = None
    if args.time_limit is not None:
        try:
            args.time_limit_s = parse_duration(args.time_limit)
        except ValueError as error:
            raise ValueError(f"--time-limit: {error}") from None
        if args.launcher != "local":
            raise ValueError("--time-limit: only the local launcher keeps a time limit")
    if args.fill and args.time_limit is None:
        raise ValueError("--fill: needs --time-limit (it starts cells that end at the limit)")
    if args.builds_only and args.launcher != "local":
        raise ValueError("--builds-only: only the local launcher builds without running")
    for folder in args.skills_from:
        if not folder.is_dir():
            raise ValueError(f"--skills-from: {folder} is not a folder (give a results folder)")
    selected = list(cells)
    if args.algorithms is not None:
        names = [n.strip() for n in args.algorithms.split(",") if n.strip()]
        known = sorted({c.algorithm for c in cells})
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise ValueError(
                f"--algorithms: {', '.join(unknown) or repr(args.algorithms)} not in this suite; "
                f"its algorithms: {', '.join(known)}"
            )
        selected = [c for c in selected if c.algorithm in names]
    if args.shard is not None:
        from benchmark.shards import parse_shard, select_shard

        try:
            k, n = parse_shard(args.shard)
        except ValueError as error:
            raise ValueError(f"--shard: {error}") from None
        selected = select_shard(selected, k, n)
    return selected


def _import_skill_models(cells: Sequence[ResolvedRun], args: argparse.Namespace) -> None:
    """`--skills-from`: take the skill models the cells need and the store lacks from the
    results folders named, before anything plans or builds them."""
    if not args.skills_from:
        return
    from benchmark.artifacts.store import ArtifactStore
    from benchmark.launchers.builds import import_from_folders
    from benchmark.launchers.display import Display

    import_from_folders(cells, ArtifactStore(args.artifacts), args.skills_from, Display(0))


def _resume_command(args: argparse.Namespace) -> str:
    """The command line that carries this launch on (the same cells, results and artifacts)."""
    import shlex

    words = ["python", "-m", "benchmark", "run", str(args.suite)]
    if args.results is not None:
        words += ["--results", str(args.results)]
    words += ["--artifacts", str(args.artifacts)]
    for value in args.set_values:
        words += ["--set", value]
    for folder in args.skills_from:
        words += ["--skills-from", str(folder)]
    for flag in ("workers", "algorithms", "shard", "time_limit"):
        value = getattr(args, flag)
        if value is not None:
            words += [f"--{flag.replace('_', '-')}", str(value)]
    for flag in ("fill", "builds_only"):
        if getattr(args, flag):
            words.append(f"--{flag.replace('_', '-')}")
    return shlex.join(words)


def _launch(
    cells: Sequence[ResolvedRun], results: Path, options: RunOptions, args: argparse.Namespace
) -> Summary:
    """Run the cells with the launcher `--launcher` names."""
    from benchmark.launchers.local import launch

    if args.launcher == "ray":
        from benchmark.launchers.display import Display
        from benchmark.launchers.ray_launcher import launch_ray

        return launch_ray(cells, results, options, Display(len(cells)))
    from benchmark.launchers.time_limit import TimeLimit

    limit = TimeLimit(args.time_limit_s, args.fill) if args.time_limit_s is not None else None
    return launch(
        cells,
        results,
        workers=args.workers,
        options=options,
        time_limit=limit,
        builds_only=args.builds_only,
    )


def _report_launch(
    summary: Summary,
    cells: Sequence[ResolvedRun],
    results: Path,
    modified_left: Sequence[str],
    resume: str,
) -> int:
    """Print what a launch did; returns the exit code of `run`.

    Args:
        summary: the launch's summary.
        cells: the cells the launch was given.
        results: the results folder.
        modified_left: finished cells modified since they finished that were not rerun.
        resume: the command that carries the launch on.

    Returns:
        EXIT_INTERRUPTED if the launch was interrupted, EXIT_FAILED if a cell failed or was
        left modified, EXIT_OK otherwise (a time limit reached included).
    """
    done = summary.count("done") + summary.count("skipped")
    stopped, never_ran = _stopped_and_never_ran(summary)
    not_started = len(never_ran) + len(summary.not_started)
    word = "stopped" if summary.time_limit else "interrupted"
    print(
        f"{done}/{len(cells)} cells done ({summary.count('skipped')} were done already), "
        f"{summary.count('failed')} failed, {len(stopped)} {word}"
        + (f", {not_started} not started" if not_started else "")
        + f"; results in {results}"
    )
    for cell, result in stopped:
        print(
            f"  {word}: {cell.folder_name} at step {result.steps:,} (resumes from its checkpoint)"
        )
    for cell, result in summary.failed:
        print(
            f"  failed: {cell.folder_name}: {result.reason} (see {result.folder}/failed.json)",
            file=sys.stderr,
        )
    if summary.time_limit is not None:
        _report_time_limit(summary, done < len(cells), resume)
    elif summary.builds_only:
        print("--builds-only: no cell started; the same command without it runs them")
    if summary.interrupted:
        print("interrupted: run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if modified_left:
        print(
            f"{len(modified_left)} finished cells were modified after they finished (not "
            "rerun): " + ", ".join(modified_left) + "; --rerun-modified reruns them",
            file=sys.stderr,
        )
    return EXIT_FAILED if summary.failed or modified_left else EXIT_OK


def _stopped_and_never_ran(
    summary: Summary,
) -> tuple[list[tuple[ResolvedRun, RunResult]], list[tuple[ResolvedRun, RunResult]]]:
    """The launch's interrupted cells: those that ran and were stopped, and those a worker was
    handed after the stop, which never ran (their folders hold nothing to resume)."""
    from benchmark.store import RunFolder

    stopped: list[tuple[ResolvedRun, RunResult]] = []
    never_ran: list[tuple[ResolvedRun, RunResult]] = []
    for cell, result in summary.results:
        if result.status == "interrupted":
            ran = RunFolder(result.folder).status() != "pending"
            (stopped if ran else never_ran).append((cell, result))
    return stopped, never_ran


def _report_time_limit(summary: Summary, work_left: bool, resume: str) -> None:
    """The summary lines of a time-limited launch: the limit, what was left and why, the time
    left and the command that resumes."""
    from benchmark.cost import format_duration

    assert summary.time_limit is not None
    limit = summary.time_limit
    used = format_duration(limit.seconds - limit.left())
    reached = "reached" if summary.limit_reached else "not reached"
    print(f"time limit {limit.text} {reached} (ran {used})")
    for cell, why in summary.not_started:
        print(f"  not started: {cell.folder_name}: {why}")
    if work_left:
        print(f"predicted time left on this machine: ~{format_duration(summary.seconds_left)}")
        print(f"resume with: {resume}")


def _prepare_results(
    results: Path, suite: Suite, cells: Sequence[ResolvedRun], args: argparse.Namespace
) -> PreparedResults:
    """`benchmark.store.prepare_results` for this command's suite and flags, with what it did
    (or why it stopped) printed."""
    from benchmark.store import SUITE_HISTORY, SuiteCell, SuiteRecord, prepare_results

    record = SuiteRecord(
        suite=suite.model_dump(mode="json"),
        source=str(args.suite),
        set_values=list(args.set_values),
        cells=[SuiteCell.of(c) for c in cells],
    )
    prepared = prepare_results(
        results,
        record,
        cells,
        replace_suite=args.replace_suite,
        rerun_modified=args.rerun_modified,
    )
    if prepared.other_suite is not None:
        print(
            f"{results} holds the results of suite {prepared.other_suite!r}, not {record.name!r}: "
            "run it into another folder (--results), or pass --replace-suite (the "
            f"old suite.json is then kept in {SUITE_HISTORY}/, its runs stay on disk)",
            file=sys.stderr,
        )
    if prepared.history is not None:
        print(
            f"note: the suite differs from the one last run into {results}; that "
            f"suite.json is kept as {prepared.history}, and its runs stay on disk (`status` lists "
            "them as not in the suite)",
            file=sys.stderr,
        )
    for aside in prepared.set_aside:
        print(
            f"rerunning {aside.folder} (modified: {', '.join(aside.changed)}; the old "
            f"folder is kept as {aside.kept})",
            file=sys.stderr,
        )
    if prepared.error is not None:
        print(f"cannot write the results folder {results}: {prepared.error}", file=sys.stderr)
    return prepared


def _dry_run(cells: Sequence[ResolvedRun], results: Path, args: argparse.Namespace) -> int:
    """List the cells with their estimates and print the suite's cost (writes no results)."""
    from benchmark.artifacts.store import ArtifactStore
    from benchmark.cost import describe, estimate_suite, format_duration
    from benchmark.launchers.local import default_workers

    def report(line: str) -> None:
        print(f"cost: {line}", file=sys.stderr, flush=True)

    estimate = estimate_suite(
        cells,
        results,
        ArtifactStore(args.artifacts),
        args.workers or default_workers(),
        probe=not args.no_probe,
        report=report,
    )
    for cell in estimate.cells:
        shown = "done" if cell.done else f"~{format_duration(cell.seconds)}"
        if cell.resume_step:
            shown += f" (resumes at step {cell.resume_step:,})"
        print(f"{cell.cell.folder_name}  {shown}")
    print(f"{len(cells)} cells; results would go to {results}")
    print()
    print(describe(estimate, results))
    return EXIT_OK


def _cmd_list(args: argparse.Namespace) -> int:
    from algorithms.registry import algorithm_names, get_algorithm
    from benchmark.tasks import get_task, task_names

    listing: dict[str, Any] = {}
    if args.what in (None, "algorithms"):
        listing["algorithms"] = {}
        for name in algorithm_names():
            entry = get_algorithm(name)
            fields = {}
            defaults = entry.make_config({}).model_dump(mode="json")
            for field_name, info in entry.config_class.model_fields.items():
                fields[field_name] = {
                    "type": _type_name(info.annotation),
                    "default": defaults[field_name],
                    "doc": " ".join((info.description or "").split()),
                    "fixed": field_name in entry.preset,
                }
            listing["algorithms"][name] = {
                "description": _paragraphs(entry.description),
                "needs_skills": entry.cls.needs_skills,
                "config": fields,
                "task_defaults": dict(entry.task_defaults),
            }
    if args.what in (None, "tasks"):
        listing["tasks"] = {name: _task_listing(get_task(name)) for name in task_names()}
    failures = _plugin_failures(args.what)
    if failures:  # each was named on stderr when it failed; --json lists them too
        listing["plugin_failures"] = failures
    if args.json:
        print(json.dumps(listing, indent=2, default=str))
        return EXIT_OK
    for name, algo in listing.get("algorithms", {}).items():
        print(f"algorithm {name}: {algo['description']}")
        for field_name, f in algo["config"].items():
            fixed = " (fixed)" if f["fixed"] else ""
            print(f"    {field_name}: {f['type']} = {f['default']!r}{fixed}  {f['doc']}")
    for name, meta in listing.get("tasks", {}).items():
        score = meta["score"]
        shown = (
            "raw return"
            if score is None
            else (f"{score['kind']} [{score['low']:g}, {score['high']:g}]")
        )
        print(
            f"task {name}: horizon {meta['horizon']}, score {shown}"
            + (f", skills from {meta['data_family']}" if meta["data_family"] else "")
            + (f" ({meta['unavailable']})" if meta["unavailable"] else "")
        )
    if "tasks" in listing:
        print("(any gymnasium env id with a time limit is also a task: gym/<id>)")
    return EXIT_OK


def _task_listing(spec: TaskSpec) -> dict[str, Any]:
    """A task's metadata for `list`, with what disables it here ("needs robosuite: pip install
    ...", None when it can run)."""
    from benchmark.requirements import missing_note

    return {**_tidied(spec.metadata()), "unavailable": missing_note(spec.requires)}


def _tidied(value: Any) -> Any:
    """`value` with every string in it as `_paragraphs` gives it (docstrings' line breaks)."""
    if isinstance(value, str):
        return _paragraphs(value)
    if isinstance(value, dict):
        return {key: _tidied(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_tidied(item) for item in value]
    return value


def _paragraphs(text: str) -> str:
    """A docstring's text with one line per paragraph: its hard line breaks and indentation
    joined, its blank lines kept as paragraph breaks."""
    import re

    paragraphs = (" ".join(p.split()) for p in re.split(r"\n\s*\n", text))
    return "\n\n".join(p for p in paragraphs if p)


def _plugin_failures(what: str | None) -> list[dict[str, str]]:
    """The entry points that failed to import, of the registries `list` looked at."""
    from dataclasses import asdict

    from algorithms.registry import ALGORITHMS
    from benchmark.tasks import TASKS

    failures = [*ALGORITHMS.plugin_failures] if what in (None, "algorithms") else []
    failures += TASKS.plugin_failures if what in (None, "tasks") else []
    return [{**asdict(f), "message": str(f)} for f in failures]


def _type_name(annotation: Any) -> str:
    """A config field's type as a reader writes it: `Literal['direct', 'decoder']` (with the
    values allowed), `tuple[int, ...]`, `float | None`; constraints (`Annotated`) left out."""
    import types
    import typing

    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin is typing.Literal:
        return f"Literal[{', '.join(repr(a) for a in args)}]"
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in args)
    if origin is not None:
        shown = ", ".join("..." if a is Ellipsis else _type_name(a) for a in args)
        return f"{getattr(origin, '__name__', origin)}[{shown}]"
    if annotation is type(None):
        return "None"
    return getattr(annotation, "__name__", None) or str(annotation).replace("typing.", "")


if __name__ == "__main__":
    sys.exit(main())
