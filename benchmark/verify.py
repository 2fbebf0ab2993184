"""`python -m benchmark verify RESULTS [--sample N] [--steps K] [--seed S]`: does a rerun give the
same numbers?

It draws N finished cells of a results folder (seeded: the same S draws the same cells), reruns
each from its own config.yaml into a scratch folder (a temporary one, removed afterwards, unless
`--scratch` names one) for at least K env steps (the rerun stops at the first episode start after
K; without `--steps`, the whole budget), and compares its evaluation rows with the stored ones:
every stored row up to the rerun's last evaluated step, every column but wall_time, exactly (the
files hold repr-exact floats). It also compares the provenance that can change numbers: the git
commit and dirty flag and the package versions the run recorded against this checkout's. A finished
run whose files changed since done.json recorded their checksums is reported as such, drawn or
not: every finished cell's checksums are checked first.

A seeded run gives the same rows only on CPUs with the same kernels (its numerics platform,
`benchmark.provenance.numerics_platform`, which provenance.json records per session), so the
draw is among the cells that ran on this machine's platform (or recorded none); the others are
counted and left to a machine of theirs. A checkout vouches only for the cells that ran at its
own commit, so the draw is among those; a folder whose cells ran at several commits (an
algorithm rerun after a fix) is verified once from a checkout of each, and each checkout's audit
is kept beside the others'. `--any-commit` draws from every finished cell instead, to ask whether
this checkout reproduces numbers of another commit (a commit that differs is then a difference).
A skill model the artifact store lacks is taken from the results folder's copy
(`benchmark.artifacts.carried`), so a clone of the folder verifies with a fresh store, training
nothing.

Each cell gets a verdict (`same`, or `differs` with the differences); the exit status is 1 if any
differs or any finished cell was modified, 0 otherwise (2: nothing to verify). The audit goes to
RESULTS/verify.json, the last one per checkout commit (the report shows them).
"""

from __future__ import annotations

import argparse
import datetime
import random
import shutil
import sys
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import ArtifactStore, CorruptArtifact
from benchmark.files import read_json, write_json
from benchmark.resolved import ResolvedRun
from benchmark.status import StatusError, read_suite_record
from benchmark.store import EVAL_COLUMNS, RunFolder, read_eval_rows, rows_sessions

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


def _sessions_value(folder: Path, key: Callable[[Mapping[str, Any]], Any]) -> str:
    """One value of the provenance sessions that a run folder's rows come from (`rows_sessions`):
    "unknown" where none records it (or provenance.json cannot be read), "mixed" where they
    differ."""
    try:
        sessions = rows_sessions(read_json(RunFolder(folder).provenance))
        values = {key(session) for session in sessions}
    except (OSError, ValueError, AttributeError):
        return "unknown"
    values.discard(None)
    if not values:
        return "unknown"
    return str(values.pop()) if len(values) == 1 else "mixed"


def cell_commit(folder: Path) -> str:
    """The commit a run folder's sessions ran at: its git sha, "unknown" where provenance.json
    records none (or cannot be read), "mixed" where its sessions ran at different commits."""
    return _sessions_value(folder, lambda session: (session.get("git") or {}).get("sha"))


def cell_platform(folder: Path) -> str:
    """The numerics platform a run folder's sessions ran on (e.g. "AVX2-AuthenticAMD"),
    "unknown" where provenance.json records none, "mixed" where its sessions differ."""
    return _sessions_value(folder, lambda session: session.get("numerics"))


def split_by_platform(
    results: Path, names: Sequence[str], platform: str
) -> tuple[list[str], dict[str, list[str]]]:
    """The cells a machine of `platform` can rerun to the same rows (those that ran on it, or
    recorded no platform), and the others grouped by their platform."""
    here: list[str] = []
    elsewhere: dict[str, list[str]] = {}
    for name in names:
        recorded = cell_platform(results / name)
        if recorded in (platform, "unknown"):
            here.append(name)
        else:
            elsewhere.setdefault(recorded, []).append(name)
    return here, elsewhere


def by_commit(results: Path, names: Sequence[str]) -> dict[str, list[str]]:
    """The folder names grouped by `cell_commit`."""
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(cell_commit(results / name), []).append(name)
    return groups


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
    any_commit: bool = False,
    each_commit: bool = False,
) -> dict[str, dict[str, Any]]:
    """Verify `sample` finished cells of `results` run at this checkout's commit (of any commit
    with `any_commit`), and with `each_commit` as many of every other commit's from a worktree of
    it (`benchmark.verify_worktree`). Keeps each audit in RESULTS/verify.json.

    Returns:
        The audits made, by checkout commit.

    Raises:
        StatusError: nothing to draw from (the message names the commits there are), or a
            commit's worktree could not be made.
    """
    from benchmark import provenance

    results = Path(results)
    finished = finished_cells(results)
    if not finished:
        raise StatusError(f"{results}: no finished cell to verify")
    modified = modified_cells(results, finished)
    report(_checksums_line(len(finished), modified))
    platform = provenance.numerics_platform()
    done, elsewhere = split_by_platform(results, finished, platform)
    if not done:
        raise StatusError(
            f"{results}: none of its {len(finished)} finished cells ran on this machine's "
            f"numerics platform {platform} ({_counted_on(elsewhere)}); a seeded run "
            "reproduces its rows only there: verify them on a machine of that platform"
        )
    if elsewhere:
        report(f"{len(finished) - len(done)} finished cells ran on other numerics platforms")
        report(f"    ({_counted_on(elsewhere)}): not drawn; a machine of theirs verifies them")
    current = {"git": provenance.git_state(), "packages": provenance.package_versions()}
    commit = str((current["git"] or {}).get("sha") or "unknown")
    groups = by_commit(results, done)
    others = {c: names for c, names in sorted(groups.items()) if c != commit}
    pool = done if any_commit else groups.get(commit, [])
    if not pool and not each_commit:
        raise StatusError(
            f"{results}: none of its {len(done)} finished cells ran at this checkout's commit "
            f"{commit[:12]} ({_counted(others)}); pass --each-commit to verify them from a "
            "worktree of their commit, or --any-commit to compare them with this one"
        )
    audits = {}
    if pool:
        chosen = sorted(random.Random(seed).sample(sorted(pool), min(sample, len(pool))))
        audits[commit] = verify_here(results, chosen, steps, artifacts, scratch, current, report)
        audits[commit].update(sample=sample, seed=seed, finished_cells=len(finished))
        audits[commit].update(drawn_from=len(pool), any_commit=any_commit, platform=platform)
    if each_commit and not any_commit:  # (with any_commit they were in the draw above)
        for other, names in others.items():
            audit = _verify_other(results, other, names, sample, steps, seed, artifacts, report)
            audits[other] = {**audit, "finished_cells": len(finished), "any_commit": False}
            audits[other]["platform"] = platform
    elif others and not any_commit:
        report(f"{sum(map(len, others.values()))} finished cells ran at other commits")
        report(f"    ({_counted(others)}): not drawn; --each-commit verifies them too")
    for audit in audits.values():
        audit["modified_cells"] = modified
    write_json(results / AUDIT_FILE, {"audits": _kept_audits(results, audits)})
    return audits


def modified_cells(results: Path, names: Sequence[str]) -> dict[str, list[str]]:
    """The finished cells whose files changed since their done.json recorded the checksums,
    each with those files: every finished cell is checked, drawn or not."""
    changed = {name: RunFolder(results / name).modified_files() for name in names}
    return {name: files for name, files in changed.items() if files}


def _checksums_line(finished: int, modified: Mapping[str, Sequence[str]]) -> str:
    if not modified:
        return f"checksums: all {finished} finished cells match their done.json"
    listed = "; ".join(f"{name} ({', '.join(files)})" for name, files in sorted(modified.items()))
    changed = f"{len(modified)} of {finished} finished cells changed since their done.json"
    return f"checksums: {changed}: {listed}"


def verify_here(
    results: Path,
    chosen: Sequence[str],
    steps: int | None,
    artifacts: Path,
    scratch: Path | None,
    current: Mapping[str, Any],
    report: Any = print,
) -> dict[str, Any]:
    """Rerun the cells `chosen` with this checkout's code; returns their audit (the draw's
    settings are the caller's to add)."""
    import torch

    from benchmark.launchers.local import TORCH_THREADS

    torch.set_num_threads(TORCH_THREADS)  # as the launchers run them: the numbers depend on it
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
        if scratch is None:
            shutil.rmtree(where, ignore_errors=True)
    return {
        "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "results": str(results.resolve()),
        "steps": steps,
        "ok": all(v.verdict == "same" for v in verdicts),
        "checkout": dict(current),
        "cells": [asdict(v) for v in verdicts],
    }


def _verify_other(
    results: Path,
    commit: str,
    names: Sequence[str],
    sample: int,
    steps: int | None,
    seed: int,
    artifacts: Path,
    report: Any,
) -> dict[str, Any]:
    """The audit of another commit's cells, from a worktree of it; a commit that cannot be
    checked out ("unknown", "mixed") gets an audit that says so."""
    from benchmark.verify_worktree import verify_at_commit

    if len(commit) != 40:
        report(f"{len(names)} finished cells of commit {commit!r}: cannot be checked out")
        return {"ok": False, "steps": steps, "cells": [], "error": f"commit {commit}"}
    report(f"{len(names)} finished cells ran at {commit[:12]}: verifying from a worktree of it")
    options = [
        "--sample",
        str(sample),
        "--seed",
        str(seed),
        "--artifacts",
        str(artifacts.resolve()),
    ]
    return verify_at_commit(
        results,
        commit,
        names,
        options=[*options, *(["--steps", str(steps)] if steps else [])],
        report=report,
    )


def _counted(groups: Mapping[str, Sequence[str]]) -> str:
    """ "4 at db3e44f75bae, 6 at ea165d72cc6d" (or "no other commit")."""
    return ", ".join(f"{len(n)} at {c[:12]}" for c, n in groups.items()) or "no other commit"


def _counted_on(platforms: Mapping[str, Sequence[str]]) -> str:
    """ "2 on AVX2-AuthenticAMD, 1 on AVX512-AuthenticAMD" (by platform name)."""
    return ", ".join(f"{len(n)} on {p}" for p, n in sorted(platforms.items()))


def read_audits(results: Path) -> dict[str, dict[str, Any]]:
    """The audits RESULTS/verify.json keeps, by checkout commit (a file of the earlier one-audit
    form reads as that audit's). Raises OSError or ValueError where it cannot be read."""
    record = read_json(results / AUDIT_FILE)
    if not isinstance(record, dict):
        raise ValueError("expected an object")
    audits = record.get("audits", {"": record})
    if not isinstance(audits, dict) or not all(
        isinstance(a, dict) and isinstance(a.get("cells"), list) for a in audits.values()
    ):
        raise ValueError("expected audits, each with a list of cells")
    return {
        key or str(((a.get("checkout") or {}).get("git") or {}).get("sha") or "unknown"): a
        for key, a in audits.items()
    }


def _kept_audits(results: Path, audits: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The audits of verify.json with those of these commits replaced (an unreadable file is
    replaced whole: it is only a record of reruns, which the next verify makes again)."""
    try:
        kept: dict[str, Any] = read_audits(results) if (results / AUDIT_FILE).exists() else {}
    except (OSError, ValueError):
        kept = {}
    kept.update(audits)
    return dict(sorted(kept.items()))


def add_verify_command(subparsers: Any) -> argparse.ArgumentParser:
    command = subparsers.add_parser(
        "verify",
        help="rerun a sample of finished cells and compare their evaluations and provenance",
        description="Rerun N finished cells of a results folder (drawn with --seed among those "
        "run at this checkout's commit) from their own config.yaml into a scratch folder, for "
        "at least K env steps, and compare their evaluation rows (every column but wall_time) "
        "and provenance (commit, package versions) with the stored ones. Prints a verdict per "
        "cell, keeps the audit in RESULTS/verify.json (the last per checkout commit) and exits 1 "
        "on any difference.",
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
    command.add_argument(
        "--any-commit",
        action="store_true",
        help="draw from every finished cell, not only those run at this checkout's commit "
        "(does this checkout reproduce another commit's numbers?)",
    )
    command.add_argument(
        "--each-commit",
        action="store_true",
        help="also verify the cells of every other commit, --sample of each, with that "
        "commit's own code (a temporary git worktree of it)",
    )
    command.set_defaults(handler=run_verify_command)
    return command


def run_verify_command(args: argparse.Namespace) -> int:
    for flag, value in (("--sample", args.sample), ("--steps", args.steps)):
        if value is not None and value < 1:
            print(f"{flag}: expected a positive integer, got {value}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        audits = verify(
            args.results,
            args.sample,
            args.steps,
            args.seed,
            args.artifacts,
            args.scratch,
            any_commit=args.any_commit,
            each_commit=args.each_commit,
        )
    except StatusError as error:
        print(f"verify: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    modified = next(iter(audits.values()), {}).get("modified_cells") or {}
    differing = len(modified)
    for commit, audit in audits.items():
        differ = sum(1 for c in audit["cells"] if c.get("verdict") != "same")
        differing += differ + bool(audit.get("error"))
        print(
            f"{commit[:12]}: {len(audit['cells'])} of {audit.get('drawn_from', '?')} finished "
            + ("cells of any commit" if audit.get("any_commit") else "cells run at it")
            + f" ({audit['finished_cells']} in all) verified: "
            + (
                audit["error"]
                if audit.get("error")
                else f"{differ} differ"
                if differ
                else "all the same"
            )
        )
    if modified:
        print(f"{len(modified)} finished cells modified after they finished (checksums)")
    print(f"audits in {Path(args.results) / AUDIT_FILE}")
    return EXIT_DIFFERS if differing else EXIT_OK
