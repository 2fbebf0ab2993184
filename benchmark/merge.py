"""`python -m benchmark merge SRC... --into DEST`: bring results folders of one suite together, e.g.
the shards of `run --shard K/N` run on machines that share no filesystem.

Every check comes first; a refusal exits 2, names the paths and writes nothing. It refuses
- a SRC that is not a results folder, or SRC and DEST folders of different suites (by name);
- a finished run (done.json) of a SRC, or DEST's copy of one, whose files no longer match the
  checksums done.json recorded (`RunFolder.modified_files`), and a skill model under
  `SRC/skills/<hash>/` (or DEST's of the same hash) that fails its manifest
  (`benchmark.artifacts.store.verify`);
- two finished copies of one run folder that are not the same run. Identical checksummed files
  are the same run. Two honest runs of one cell on two machines differ in their wall times and
  provenance, so copies whose config.yaml, episodes.csv and evals.csv in every column but
  wall_time agree hold the same result: DEST's copy (else the first SRC's) is kept, and the
  output says so.

Then DEST (created if missing) gets, each folder copied into a temporary folder inside DEST and
renamed into place:
- suite.json: the first SRC's when DEST has none. A SRC suite.json that plans other runs than
  DEST's goes into DEST's suite-history/ (named as `store.keep_in_history` names it), and so do
  the SRCs' own suite-history files that DEST lacks;
- the skill models under `SRC/skills/<hash>/` that DEST lacks;
- the finished runs DEST lacks; an unfinished copy in DEST is moved to replaced/ first, as
  `run --rerun-modified` does.
Unfinished runs of a SRC (no done.json) are not copied (their checkpoints are a machine's scratch):
the output names them, and `run` into DEST runs them there.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import MANIFEST, CorruptArtifact, verify
from benchmark.files import atomic_write_bytes, content_hash, read_json
from benchmark.status import RUNNING_WINDOW_S, StatusError, cell_status, read_suite_record
from benchmark.store import REPLACED, SUITE_HISTORY, SUITE_RECORD, RunFolder, SuiteRecord

EXIT_OK, EXIT_WRITE_FAILED, EXIT_REFUSED = 0, 1, 2
SKILLS = "skills"
"""Where a results folder keeps the skill models its runs used: `skills/<hash>/`."""
WALL_TIME = "wall_time"
"""The one column of evals.csv that measures the machine (`verify` leaves it out too)."""


class MergeRefused(ValueError):
    """Folders that cannot be merged; the message names the paths and says why."""


@dataclass
class MergePlan:
    """What a merge writes into DEST, decided before anything is written."""

    dest: Path
    suite_record: Path | None = None
    """A SRC's suite.json to copy as DEST's (DEST has none)."""
    history: dict[str, bytes] = field(default_factory=dict)
    """suite-history/ file name -> content, for the suite records DEST lacks."""
    skills: list[Path] = field(default_factory=list)
    """Skill model folders of the SRCs to copy."""
    runs: list[Path] = field(default_factory=list)
    """Finished run folders of the SRCs to copy."""
    replaced: list[str] = field(default_factory=list)
    """DEST's unfinished run folders that a finished copy replaces."""
    present: list[str] = field(default_factory=list)
    """Finished runs of the SRCs that DEST already holds."""
    skipped: list[str] = field(default_factory=list)
    """One line per unfinished SRC run left out."""
    notes: list[str] = field(default_factory=list)
    """What else the output should say (same results kept once, suite records kept, ...)."""


def plan_merge(sources: list[Path], dest: Path) -> MergePlan:
    """Check the folders and decide what to copy (see the module docstring); writes nothing.

    Args:
        sources: the results folders to merge.
        dest: the results folder to merge into (it need not exist).

    Returns:
        The plan. Raises MergeRefused, naming the paths, if the folders cannot be merged.
    """
    plan = MergePlan(Path(dest))
    sources = _distinct_sources(sources, plan)
    records, dest_record = _check_suites(sources, plan.dest)
    _plan_history(plan, sources, records, dest_record)
    _plan_skills(plan, sources)
    _plan_runs(plan, sources)
    listed = {Path(c.folder).name for c in (dest_record or records[0]).cells}
    unlisted = [f.name for f in plan.runs if f.name not in listed]
    if unlisted:
        plan.notes.append(
            f"{len(unlisted)} copied runs are not in {plan.dest / SUITE_RECORD} (`status` lists "
            "them as not in the suite): " + ", ".join(unlisted)
        )
    return plan


def _distinct_sources(sources: list[Path], plan: MergePlan) -> list[Path]:
    """The SRCs, each once, without DEST itself (noted in the plan)."""
    seen: set[Path] = set()
    kept = []
    for source in map(Path, sources):
        if source.resolve() == plan.dest.resolve():
            plan.notes.append(f"{source} is DEST itself: left out")
            continue
        if source.resolve() in seen:
            plan.notes.append(f"{source} is given twice: merged once")
            continue
        seen.add(source.resolve())
        kept.append(source)
    if not kept:
        raise MergeRefused("no SRC folder to merge other than DEST itself")
    return kept


def _check_suites(sources: list[Path], dest: Path) -> tuple[list[SuiteRecord], SuiteRecord | None]:
    """The SRCs' suite records and DEST's (None if it has no suite.json), all of one suite."""
    try:
        records = [read_suite_record(source) for source in sources]
        dest_record = read_suite_record(dest) if (dest / SUITE_RECORD).exists() else None
    except StatusError as error:
        raise MergeRefused(str(error)) from None
    named = list(zip(sources, records, strict=True))
    if dest_record is not None:
        named.insert(0, (dest, dest_record))
    first_path, first = named[0]
    for path, record in named[1:]:
        if record.name != first.name:
            raise MergeRefused(
                f"{first_path} holds suite {first.name!r} and {path} suite {record.name!r}: "
                "only results folders of one suite merge"
            )
    return records, dest_record


def _plan_history(
    plan: MergePlan,
    sources: list[Path],
    records: list[SuiteRecord],
    dest_record: SuiteRecord | None,
) -> None:
    """DEST's suite.json if it has none, and the suite-history files it lacks (by content hash)."""
    stamp = _stamp()
    kept = {_history_hash(p.name) for p in (plan.dest / SUITE_HISTORY).glob("*.json")}
    current = dest_record
    if current is None:
        plan.suite_record, current = sources[0] / SUITE_RECORD, records[0]

    def keep(name: str, data: bytes) -> None:
        if _history_hash(name) not in kept:
            kept.add(_history_hash(name))
            plan.history[name] = data

    for source, record in zip(sources, records, strict=True):
        if not record.same_plan(current):
            path = source / SUITE_RECORD
            keep(f"{stamp}-{content_hash(read_json(path), length=8)}.json", path.read_bytes())
            plan.notes.append(f"{path} plans other runs than DEST's suite.json: kept in history")
        for old in sorted((source / SUITE_HISTORY).glob("*.json")):
            keep(old.name, old.read_bytes())


def _history_hash(name: str) -> str:
    """The content hash in a suite-history file name, `<stamp>-<hash>.json`."""
    return name.removesuffix(".json").rsplit("-", 1)[-1]


def _plan_skills(plan: MergePlan, sources: list[Path]) -> None:
    """The SRCs' skill models DEST lacks, every one (and DEST's of the same hash) verified."""
    chosen: dict[str, Path] = {}
    for source in sources:
        root = source / SKILLS
        folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        for folder in (f for f in folders if not f.name.startswith(".")):
            ours = plan.dest / SKILLS / folder.name
            kept = ours if ours.exists() else chosen.setdefault(folder.name, folder)
            for checked in dict.fromkeys([folder, kept]):
                try:
                    verify(checked)
                except CorruptArtifact as error:
                    raise MergeRefused(f"skill model {error}") from None
            if _weights_digest(folder) != _weights_digest(kept):
                raise MergeRefused(
                    f"{folder} and {kept} hold different weights for skill model {folder.name}: "
                    "a results folder keeps one model per hash"
                )
    plan.skills = list(chosen.values())


def _weights_digest(model: Path) -> str | None:
    """The sha256 of a (verified) skill model's weights, as its manifest records it."""
    from algorithms.skills.model import WEIGHTS_FILE  # here: it imports torch, the CLI need not

    manifest = read_json(model / MANIFEST)
    return manifest.get(WEIGHTS_FILE) if isinstance(manifest, dict) else None


def _plan_runs(plan: MergePlan, sources: list[Path]) -> None:
    """The finished runs DEST lacks, each checked against its checksums and every other copy."""
    in_dest = _run_folders(plan.dest)
    copies: dict[str, list[Path]] = {
        name: [folder] for name, folder in in_dest.items() if RunFolder(folder).is_done()
    }
    unfinished = []
    for source in sources:
        for name, folder in _run_folders(source).items():
            if RunFolder(folder).is_done():
                copies.setdefault(name, []).append(folder)
            else:
                unfinished.append(folder)
    for name, found in copies.items():
        if found == [in_dest.get(name)]:
            continue  # DEST's alone
        for folder in found:
            _check_intact(folder)
        kept = found[0]
        for other in found[1:]:
            _check_same_run(kept, other, plan)
        if name in in_dest and RunFolder(in_dest[name]).is_done():
            plan.present.append(name)
            continue
        if name in in_dest:
            _check_not_running(in_dest[name], kept)
            plan.replaced.append(name)
        elif (plan.dest / name).exists():
            raise MergeRefused(f"{plan.dest / name} is in the way of {kept}: not a run folder")
        plan.runs.append(kept)
    for folder in unfinished:
        state, superseded = RunFolder(folder).status(), folder.name in copies
        where = "a finished copy is in the merge" if superseded else "`run` into DEST runs it"
        plan.skipped.append(f"{folder} ({state}; not copied: {where})")


def _run_folders(results: Path) -> dict[str, Path]:
    """The run folders of a results folder (those with a config.yaml), by name."""
    if not results.is_dir():
        return {}
    return {
        p.name: p
        for p in sorted(results.iterdir())
        if p.is_dir() and not p.name.startswith(".") and (p / "config.yaml").is_file()
    }


def _check_intact(folder: Path) -> None:
    modified = RunFolder(folder).modified_files()
    if modified:
        raise MergeRefused(
            f"{folder}: modified after it finished (its files no longer match the checksums in "
            f"done.json): {', '.join(modified)}"
        )


def _check_same_run(kept: Path, other: Path, plan: MergePlan) -> None:
    """Refuse two finished copies of one run folder that are not the same run."""
    if RunFolder(kept).checksums() == RunFolder(other).checksums():
        return
    differing = result_differences(kept, other)
    if not differing:
        plan.notes.append(
            f"{other} holds the same result as {kept} (wall times and provenance aside): "
            f"{kept} is kept"
        )
        return
    raise MergeRefused(
        f"{kept} and {other} are two different finished runs of one cell (their "
        f"{', '.join(differing)} differ, wall_time aside); keep one of them and merge again"
    )


def result_differences(a: Path, b: Path) -> list[str]:
    """The files in which two run folders' results differ: config.yaml, episodes.csv, and
    evals.csv in every column but wall_time (text compared: the files are repr-exact).

    Args:
        a: a run folder.
        b: another.

    Returns:
        The names of the files that differ ([]: the same result; a file missing from both
        agrees).
    """
    differing = [
        name
        for name in ("config.yaml", "episodes.csv")
        if _read_or_none(a / name) != _read_or_none(b / name)
    ]
    if _eval_table(a) != _eval_table(b):
        differing.append("evals.csv")
    return sorted(differing)


def _read_or_none(path: Path) -> bytes | None:
    return path.read_bytes() if path.is_file() else None


def _eval_table(folder: Path) -> list[list[str]] | None:
    """evals.csv's cells without its wall_time column (None if there is no evals.csv)."""
    path = RunFolder(folder).evals
    if not path.is_file():
        return None
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    keep = [i for i, name in enumerate(rows[0] if rows else []) if name != WALL_TIME]
    return [[row[i] for i in keep if i < len(row)] for row in rows]


def _check_not_running(unfinished: Path, finished: Path) -> None:
    if cell_status(unfinished).status == "running":
        raise MergeRefused(
            f"{unfinished} is running (written in the last {RUNNING_WINDOW_S:.0f} s) and the "
            f"finished {finished} would replace it: merge again once it has stopped"
        )


def apply_merge(plan: MergePlan) -> None:
    """Write what `plan_merge` decided into DEST.

    Args:
        plan: a plan from `plan_merge`.

    Returns:
        None. Raises OSError if DEST cannot be written (each folder already copied is whole).
    """
    plan.dest.mkdir(parents=True, exist_ok=True)
    if plan.suite_record is not None:
        atomic_write_bytes(plan.dest / SUITE_RECORD, plan.suite_record.read_bytes())
    for name, data in plan.history.items():
        atomic_write_bytes(plan.dest / SUITE_HISTORY / name, data)
    for folder in plan.skills:
        _copy_folder(folder, plan.dest / SKILLS)
    stamp = _stamp()
    for name in plan.replaced:
        aside = plan.dest / REPLACED / f"{name}-{stamp}"
        aside.parent.mkdir(exist_ok=True)
        os.replace(plan.dest / name, aside)
        plan.notes.append(f"{plan.dest / name} was unfinished: kept as {aside}")
    for folder in plan.runs:
        _copy_folder(folder, plan.dest)


def _copy_folder(folder: Path, parent: Path) -> None:
    """Copy `folder` into `parent` whole or not at all: into a temporary folder there, renamed."""
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".merge-{folder.name}-", dir=parent))
    try:
        # copytree gives tmp the source folder's mode (mkdtemp's is 0o700); dotfiles are
        # leftovers of interrupted atomic writes
        shutil.copytree(folder, tmp, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".*"))
        os.rename(tmp, parent / folder.name)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _stamp() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")


def summary_lines(plan: MergePlan) -> list[str]:
    """What a merge did, for its output.

    Args:
        plan: the applied plan.

    Returns:
        A line per run copied, run skipped and note, then one of counts.
    """
    lines = [f"copied   {folder}" for folder in plan.runs]
    lines += [f"skipped  {line}" for line in plan.skipped]
    lines += [f"note: {note}" for note in plan.notes]
    lines.append(
        f"merged into {plan.dest}: {len(plan.runs)} runs copied, {len(plan.present)} already "
        f"present, {len(plan.skipped)} unfinished skipped, {len(plan.skills)} skill models copied"
    )
    return lines


def add_merge_command(subparsers: Any) -> argparse.ArgumentParser:
    """Add `merge SRC... --into DEST` to the CLI.

    Args:
        subparsers: the CLI's subcommands (`argparse` subparsers).

    Returns:
        The command's parser.
    """
    command = subparsers.add_parser(
        "merge",
        help="merge results folders of one suite (e.g. the shards of run --shard K/N)",
        description="Copy into DEST the finished runs and skill models of each SRC that DEST "
        "lacks, and keep the SRCs' suite records in DEST's suite history. Every finished run "
        "is checked against its done.json checksums first; folders of different suites, "
        "modified runs and two different finished copies of one cell are refused (exit 2, "
        "nothing written). Unfinished runs are not copied.",
    )
    command.add_argument("sources", nargs="+", type=Path, metavar="SRC", help="results folders")
    command.add_argument(
        "--into",
        dest="dest",
        type=Path,
        required=True,
        metavar="DEST",
        help="the results folder to merge into (created if missing)",
    )
    command.set_defaults(handler=run_merge_command)
    return command


def run_merge_command(args: argparse.Namespace) -> int:
    """Merge `args.sources` into `args.dest` and print what was done.

    Args:
        args: the parsed `merge` arguments.

    Returns:
        0 when merged, 2 when refused (nothing written), 1 when DEST could not be written.
    """
    try:
        plan = plan_merge(args.sources, args.dest)
    except MergeRefused as error:
        print(f"merge: refused, nothing written: {error}", file=sys.stderr)
        return EXIT_REFUSED
    try:
        apply_merge(plan)
    except OSError as error:
        print(
            f"merge: cannot write {args.dest}: {error}. Every folder copied so far is whole; "
            "fix the cause and merge again to finish",
            file=sys.stderr,
        )
        return EXIT_WRITE_FAILED
    print("\n".join(summary_lines(plan)))
    return EXIT_OK
