"""`python -m benchmark verify RESULTS [--sample N] [--steps K] [--seed S]`: does a rerun give the
same numbers?

It draws N finished cells of a results folder (seeded: the same S draws the same cells), reruns
each from its own config.yaml into a scratch folder (a temporary one, removed afterwards, unless
`--scratch` names one) for at least K env steps (the rerun stops at the first episode start after
K; without `--steps`, the whole budget), and compares its evaluation rows with the stored ones:
every stored row up to the rerun's last evaluated step, every column but wall_time, exactly (the
files hold repr-exact floats). It also compares the provenance that can change numbers: the git
commit and dirty flag and the package versions the run recorded against this checkout's. A finished
run whose files changed since done.json recorded their checksums is reported as such. A skill model
the artifact store lacks is taken from the results folder's copy (`benchmark.artifacts.carried`),
so a clone of the folder verifies with a fresh store, training nothing.

Each cell gets a verdict (`same`, or `differs` with the differences); the exit status is 1 if any
differs, 0 otherwise (2: nothing to verify). The audit goes to RESULTS/verify.json (the last one;
the report may show it).
"""

from __future__ import annotations

import argparse
import datetime
import random
import shutil
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import ArtifactStore, CorruptArtifact
from benchmark.files import read_json, write_json
from benchmark.resolved import ResolvedRun
from benchmark.status import StatusError, read_suite_record
from benchmark.store import EVAL_COLUMNS, RunFolder, read_eval_rows

AUDIT_FILE = "verify.json"
COMPARED_COLUMNS = tuple(c for c in EVAL_COLUMNS if c != "wall_time")
EXIT_OK, EXIT_DIFFERS, EXIT_BAD_INPUT = 0, 1, 2


@dataclass
class CellVerdict:
    folder: str
    verdict: str = "same"
    """same, or differs (see `differences`)."""
    rows_compared: int = 0
    rerun_steps: int = 0
    differences: list[str] = field(default_factory=list)
    provenance_differences: list[str] = field(default_factory=list)

    def finish(self) -> CellVerdict:
        self.verdict = "differs" if self.differences or self.provenance_differences else "same"
        return self


def compare_rows(
    stored: Sequence[Mapping[str, float]], rerun: Sequence[Mapping[str, float]]
) -> tuple[int, list[str]]:
    """(rows compared, differences) of the stored rows up to the rerun's last step."""
    if not rerun:
        return 0, ["the rerun wrote no evaluation"]
    last = max(int(r["step"]) for r in rerun)
    mine = {int(r["step"]): r for r in rerun}
    theirs = {int(r["step"]): r for r in stored if int(r["step"]) <= last}
    differences = []
    for step in sorted(set(mine) | set(theirs)):
        if step not in theirs:
            differences.append(f"step {step}: evaluated by the rerun, not in the stored evals.csv")
            continue
        if step not in mine:
            differences.append(f"step {step}: in the stored evals.csv, not evaluated by the rerun")
            continue
        for column in COMPARED_COLUMNS:
            a, b = theirs[step].get(column), mine[step].get(column)
            if a != b:
                differences.append(f"step {step}: {column} stored {a!r}, rerun {b!r}")
    return len(theirs), differences


def compare_provenance(recorded: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """What differs between a run's recorded session and this checkout, among what can change
    numbers: the commit, the dirty flag and the package versions."""
    out = []
    old_git, new_git = recorded.get("git") or {}, current.get("git") or {}
    for key in ("sha", "dirty"):
        if old_git.get(key) != new_git.get(key):
            out.append(f"git {key}: run {old_git.get(key)!r}, now {new_git.get(key)!r}")
    old_packages, new_packages = recorded.get("packages") or {}, current.get("packages") or {}
    for name in sorted(set(old_packages) | set(new_packages)):
        if old_packages.get(name) != new_packages.get(name):
            out.append(
                f"package {name}: run {old_packages.get(name)!r}, now {new_packages.get(name)!r}"
            )
    return out


def finished_cells(results: Path) -> list[str]:
    """Folder names of the finished cells suite.json lists."""
    names = [Path(entry.folder).name for entry in read_suite_record(results).cells]
    return [name for name in names if RunFolder(results / name).is_done()]


def verify_cell(
    folder: Path, scratch: Path, steps: int | None, artifacts: Path, current: Mapping[str, Any]
) -> CellVerdict:
    """Rerun one finished run folder into `scratch` and compare (see the module docstring)."""
    from benchmark.runner import RunOptions, run_cell

    run = RunFolder(folder)
    verdict = CellVerdict(folder.name)
    modified = run.modified_files()
    if modified:
        verdict.differences.append(
            f"modified after it finished (checksums in done.json): {', '.join(modified)}"
        )
    resolved = run.read_run()
    try:
        import_used_skills(resolved, folder.parent, artifacts)
    except CorruptArtifact as error:
        verdict.differences.append(f"its skill model is not rerun with: {error}")
        return verdict.finish()
    reached = {"steps": 0}

    def progress(message: Mapping[str, Any]) -> None:
        reached["steps"] = int(message.get("steps", reached["steps"]))

    def should_stop() -> bool:
        return steps is not None and reached["steps"] >= steps

    result = run_cell(
        resolved,
        scratch / folder.name,
        progress=progress,
        should_stop=should_stop,
        options=RunOptions(False, artifacts),
    )
    verdict.rerun_steps = result.steps
    if result.status == "failed":
        verdict.differences.append(f"the rerun failed: {result.reason}")
        return verdict.finish()
    try:
        stored = read_eval_rows(run.evals)
    except (OSError, ValueError, KeyError, TypeError) as error:
        verdict.differences.append(f"the stored evals.csv cannot be read: {error}")
        stored = []
    rerun = read_eval_rows(RunFolder(scratch / folder.name).evals)
    verdict.rows_compared, differences = compare_rows(stored, rerun)
    verdict.differences += differences
    try:
        sessions = read_json(run.provenance).get("sessions") or []
    except (OSError, ValueError, AttributeError):
        sessions = []
    if not sessions:
        verdict.provenance_differences.append("no provenance.json sessions to compare")
    for i, session in enumerate(sessions):
        prefix = f"session {i + 1}: " if len(sessions) > 1 else ""
        verdict.provenance_differences += [prefix + d for d in compare_provenance(session, current)]
    return verdict.finish()


def import_used_skills(resolved: ResolvedRun, results: Path, artifacts: Path) -> None:
    """Import into the store the results folder's copy of the skill model a run used, where the
    store lacks it (the rerun, in the scratch folder, would otherwise train it anew).

    Raises:
        CorruptArtifact: the copy does not match its manifest (it is not imported).
    """
    from benchmark.artifacts.carried import import_carried
    from benchmark.artifacts.plan import plan_artifacts

    store = ArtifactStore(artifacts)
    for model in plan_artifacts([resolved], store).importable(results):
        import_carried(store, model.path, results)


def verify(
    results: Path,
    sample: int = 1,
    steps: int | None = None,
    seed: int = 0,
    artifacts: Path = Path("artifacts"),
    scratch: Path | None = None,
    report: Any = print,
) -> dict[str, Any]:
    """Verify `sample` finished cells of `results`; returns (and writes) the audit record."""
    import torch

    from benchmark import provenance
    from benchmark.launchers.local import TORCH_THREADS

    results = Path(results)
    done = finished_cells(results)
    if not done:
        raise StatusError(f"{results}: no finished cell to verify")
    chosen = sorted(random.Random(seed).sample(sorted(done), min(sample, len(done))))
    current = {"git": provenance.git_state(), "packages": provenance.package_versions()}
    torch.set_num_threads(TORCH_THREADS)  # as the launchers run them: the numbers depend on it
    own_scratch = scratch is None
    where = Path(tempfile.mkdtemp(prefix="verify-")) if scratch is None else Path(scratch)
    verdicts = []
    try:
        for name in chosen:
            verdict = verify_cell(results / name, where, steps, artifacts.resolve(), current)
            verdicts.append(verdict)
            report(f"{verdict.verdict:<8} {name} ({verdict.rows_compared} rows compared)")
            for line in verdict.differences + verdict.provenance_differences:
                report(f"    {line}")
    finally:
        if own_scratch:
            shutil.rmtree(where, ignore_errors=True)
    audit = {
        "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "results": str(results.resolve()),
        "sample": sample,
        "steps": steps,
        "seed": seed,
        "finished_cells": len(done),
        "ok": all(v.verdict == "same" for v in verdicts),
        "checkout": current,
        "cells": [asdict(v) for v in verdicts],
    }
    write_json(results / AUDIT_FILE, audit)
    return audit


def add_verify_command(subparsers: Any) -> argparse.ArgumentParser:
    command = subparsers.add_parser(
        "verify",
        help="rerun a sample of finished cells and compare their evaluations and provenance",
        description="Rerun N finished cells of a results folder (drawn with --seed) from their "
        "own config.yaml into a scratch folder, for at least K env steps, and compare their "
        "evaluation rows (every column but wall_time) and provenance (commit, package "
        "versions) with the stored ones. Prints a verdict per cell, writes RESULTS/verify.json "
        "and exits 1 on any difference.",
    )
    command.add_argument("results", type=Path, help="results folder holding suite.json")
    command.add_argument("--sample", type=int, default=1, metavar="N", help="cells (default 1)")
    command.add_argument(
        "--steps",
        type=int,
        default=None,
        metavar="K",
        help="rerun at least K env steps (default: the whole budget)",
    )
    command.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    command.add_argument(
        "--artifacts",
        type=Path,
        default=Path("artifacts"),
        help="artifact store (default artifacts/)",
    )
    command.add_argument(
        "--scratch",
        type=Path,
        default=None,
        help="keep the reruns here (default: a temporary folder, removed)",
    )
    command.set_defaults(handler=run_verify_command)
    return command


def run_verify_command(args: argparse.Namespace) -> int:
    for flag, value in (("--sample", args.sample), ("--steps", args.steps)):
        if value is not None and value < 1:
            print(f"{flag}: expected a positive integer, got {value}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        audit = verify(
            args.results, args.sample, args.steps, args.seed, args.artifacts, args.scratch
        )
    except StatusError as error:
        print(f"verify: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    differing = sum(1 for c in audit["cells"] if c["verdict"] != "same")
    print(
        f"{len(audit['cells'])} of {audit['finished_cells']} finished cells verified: "
        + (f"{differing} differ" if differing else "all the same")
        + f" (audit in {Path(args.results) / AUDIT_FILE})"
    )
    return EXIT_DIFFERS if differing else EXIT_OK
