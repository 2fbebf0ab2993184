"""The results store: one folder per run, every write atomic (write a temp file, then rename).

    results/<suite>/
        suite.json         the suite last run into the folder and its cells (`SuiteRecord`)
        suite-history/     earlier, different suite.json files (`keep_in_history`)
        replaced/          finished runs modified since, moved aside to rerun (`prepare_results`)
        skills/<hash>/     the skill models its runs used (`benchmark.artifacts.carried`)
    results/<suite>/<run-dir>/
        config.yaml        the resolved run (`benchmark.resolved.ResolvedRun`): algorithm and full
                           config, task, seed, budget, eval
        provenance.json    git SHA and dirty flag, versions, Python, platform, seeds, config hash,
                           the skill model's hash and weight digests
        evals.csv          step,return,return_std,success,episode_length,wall_time (a row per eval)
        episodes.csv       step,episode,return,length,success[,extras] (a row per training episode)
        diagnostics.jsonl  training diagnostics, one JSON object per logged step
        failed.json        why the last attempt failed (removed when a retry succeeds)
        done.json          written last: the run is finished and is never rerun
        scratch/           not part of the record (`.gitignore` leaves out every `scratch/`):
          checkpoint.pt    the latest resume point (self-verifying: a header with its sha256)
          tb/              the diagnostics as TensorBoard events (if tensorboard is installed)

Everything but `scratch/` is the record: committing a results folder commits exactly that, and a
clone of it resumes the suite (with a fresh artifact store: the skill models come with it). Nothing
here knows about algorithms; the folder works on a shared filesystem (renames are atomic within a
directory on POSIX filesystems, NFS included). The atomic writes and the hashes are
`benchmark.files`.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import hashlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from pydantic import ValidationError

from benchmark.files import (
    atomic_write_text,
    atomic_write_with,
    content_hash,
    file_sha256,
    read_json,
    write_json,
)
from benchmark.resolved import ResolvedRun
from benchmark.variants import BASE_VARIANT, VariantKind, variant_kind

EVAL_COLUMNS = ("step", "return", "return_std", "success", "episode_length", "wall_time")
EPISODE_COLUMNS = ("step", "episode", "return", "length", "success")
"""episodes.csv's leading columns; an algorithm's per-episode extras follow them, sorted by name."""
CHECKPOINT_FORMAT = "skillbench-checkpoint/1"
CHECKSUMMED = ("config.yaml", "provenance.json", "evals.csv", "episodes.csv")
"""The files of a finished run whose sha256 done.json records (`checksums`)."""
SCRATCH = "scratch"
"""A run folder's scratch: what resuming and watching a run need but its record does not (the
checkpoint, TensorBoard events); the project's `.gitignore` leaves out every folder of this name."""
LEGACY_CHECKPOINT = "checkpoint.pt"
"""Where run folders written before `SCRATCH` keep their checkpoint (still resumed from)."""


class CorruptCheckpoint(RuntimeError):
    """A checkpoint file whose content does not match the hash in its header."""


class NotARun(ValueError):
    """A config.yaml that is YAML but holds no resolved run (`benchmark.resolved`)."""


def format_eval_rows(rows: Sequence[Mapping[str, float]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=EVAL_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        # repr-exact floats: two identical runs give byte-identical files
        writer.writerow(
            {k: repr(row[k]) if isinstance(row[k], float) else row[k] for k in EVAL_COLUMNS}
        )
    return out.getvalue()


def read_eval_rows(path: Path) -> list[dict[str, float]]:
    with path.open(newline="") as handle:
        return [
            {k: (int(v) if k == "step" else float(v)) for k, v in row.items()}
            for row in csv.DictReader(handle)
        ]


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    return repr(value) if isinstance(value, float) else str(value)


def _csv_line(values: Sequence[Any]) -> str:
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow([_csv_cell(v) for v in values])
    return out.getvalue()


class EpisodeLog:
    """episodes.csv, the training-episode log: a row per finished training episode, appended.

    Columns: `EPISODE_COLUMNS` (env step at the episode's end, episode index from 0, undiscounted
    return, length in env steps, success: 1/0 if the env reports `info["success"]`, else empty),
    then the extras an algorithm attached (`TrainContext.annotate_episode`), sorted by name,
    empty where a row has none. Rows are appended and flushed one by one (a SIGKILL can leave at
    most a last line without its newline); a new extra's column rewrites the file (atomically).
    `open(keep_episodes=n)` on resume keeps the complete rows of episodes 0..n-1 only: the rows an
    interrupted session wrote after its last checkpoint go."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.columns: list[str] = list(EPISODE_COLUMNS)
        self._handle: io.TextIOWrapper | None = None

    def open(self, keep_episodes: int | None = None) -> None:
        """Start the log afresh (`keep_episodes` None) or keep episodes 0..keep_episodes-1."""
        rows: list[dict[str, str]] = []
        if keep_episodes is not None and self.path.exists():
            header, rows = self._read_complete()
            self.columns = list(EPISODE_COLUMNS) + [c for c in header if c not in EPISODE_COLUMNS]
            rows = [r for r in rows if int(r["episode"]) < keep_episodes]
        self._rewrite(rows)

    def _read_complete(self) -> tuple[list[str], list[dict[str, str]]]:
        """The header and every row that ends with its newline (a torn last line is dropped)."""
        text = self.path.read_text()
        if not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        reader = csv.DictReader(io.StringIO(text))
        rows = [r for r in reader if r.get("episode") not in (None, "")]
        return list(reader.fieldnames or EPISODE_COLUMNS), rows

    def _rewrite(self, rows: Sequence[Mapping[str, Any]]) -> None:
        self.close()
        lines = [_csv_line(self.columns)]
        lines += [_csv_line([row.get(c) for c in self.columns]) for row in rows]
        atomic_write_text(self.path, "".join(lines))
        self._handle = self.path.open("a", newline="")

    def append(self, row: Mapping[str, Any]) -> None:
        new = sorted(k for k in row if k not in self.columns)
        if new:  # a new extra: rewrite the rows so far under the wider header
            self.columns = list(EPISODE_COLUMNS) + sorted(
                {*self.columns[len(EPISODE_COLUMNS) :], *new}
            )
            self.close()
            _, rows = self._read_complete()
            self._rewrite(rows)
        assert self._handle is not None, "EpisodeLog.append before open"
        self._handle.write(_csv_line([row.get(c) for c in self.columns]))
        self._handle.flush()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def read_episode_rows(path: Path) -> list[dict[str, float | None]]:
    """episodes.csv as rows of numbers (`step`, `episode`, `length` ints; empty cells None)."""
    integer = {"step", "episode", "length"}
    with path.open(newline="") as handle:
        return [
            {
                k: None if v in (None, "") else int(v) if k in integer else float(v)
                for k, v in row.items()
            }
            for row in csv.DictReader(handle)
        ]


def rows_sessions(provenance: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The sessions of a run's provenance.json whose work its files hold: those from its last
    fresh start on. A session that started at step 0 after another (the other's checkpoint did
    not come with the folder: it stayed on that machine's disk) wrote the run's logs afresh, so
    what the sessions before it ran is in none of the rows.

    Args:
        provenance: the run's provenance.json, read.

    Returns:
        Its `sessions` from the last one with `resumed_at_step` 0 on (all of them where none
        records it).
    """
    sessions = list(provenance.get("sessions") or [])
    starts = [i for i, session in enumerate(sessions) if session.get("resumed_at_step") == 0]
    return sessions[starts[-1] :] if starts else sessions


class RunFolder:
    """Reads and writes one run's folder."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    config = property(lambda self: self.path / "config.yaml")
    provenance = property(lambda self: self.path / "provenance.json")
    evals = property(lambda self: self.path / "evals.csv")
    episodes = property(lambda self: self.path / "episodes.csv")
    diagnostics = property(lambda self: self.path / "diagnostics.jsonl")
    failed = property(lambda self: self.path / "failed.json")
    done = property(lambda self: self.path / "done.json")
    scratch = property(lambda self: self.path / SCRATCH)
    tensorboard = property(lambda self: self.path / SCRATCH / "tb")

    @property
    def checkpoint(self) -> Path:
        """The latest resume point: `scratch/checkpoint.pt`, or the top-level checkpoint.pt of
        a run folder written before the scratch folder while it has no other."""
        current = self.scratch / "checkpoint.pt"
        legacy = self.path / LEGACY_CHECKPOINT
        return legacy if legacy.exists() and not current.exists() else current

    def is_done(self) -> bool:
        return self.done.exists()

    def write_run(self, run: ResolvedRun) -> None:
        """Write config.yaml: the run's dump, in its field order.

        Args:
            run: the resolved run this folder holds.
        """
        atomic_write_text(self.config, yaml.safe_dump(run.dump(), sort_keys=False))

    def read_config(self) -> dict[str, Any]:
        """config.yaml as the plain mapping it holds, for readers that take what they can from
        any config (of an older layout, or a partial one): the report and `status`.

        Returns:
            The mapping. Raises OSError if the file cannot be read, yaml.YAMLError if it is not
            YAML, and `NotARun` if it holds no mapping.
        """
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the C parser where there is one
        value = yaml.load(self.config.read_text(), Loader=loader)
        if not isinstance(value, dict):
            raise NotARun(f"{self.config} holds no mapping")
        return value

    def read_run(self) -> ResolvedRun:
        """The resolved run config.yaml holds.

        Returns:
            The run, as `write_run` wrote it. Raises what `read_config` raises, and `NotARun` if
            the mapping is not a resolved run.
        """
        try:
            return ResolvedRun.model_validate(self.read_config())
        except ValidationError as error:
            raise NotARun(f"{self.config} does not hold a resolved run: {error}") from None

    def write_evals(self, rows: Sequence[Mapping[str, float]]) -> None:
        atomic_write_text(self.evals, format_eval_rows(rows))

    def save_checkpoint(self, state: Mapping[str, Any], step: int) -> None:
        """One file, one rename: a JSON header line with the payload's sha256, then the payload.

        The payload goes to a temporary file first and is copied behind the header in blocks, so
        a checkpoint holding a large replay buffer never sits in memory twice."""
        import torch  # here, not at the top: listing and reporting need no torch

        target = self.scratch / "checkpoint.pt"
        self.scratch.mkdir(parents=True, exist_ok=True)
        fd, payload_tmp = tempfile.mkstemp(prefix=".payload.", dir=self.scratch)
        os.close(fd)
        try:
            torch.save(dict(state), payload_tmp)
            header = {
                "format": CHECKPOINT_FORMAT,
                "step": step,
                "sha256": file_sha256(Path(payload_tmp)),
                "bytes": os.path.getsize(payload_tmp),
            }

            def header_then_payload(out: BinaryIO) -> None:
                out.write(json.dumps(header).encode() + b"\n")
                with open(payload_tmp, "rb") as payload:
                    shutil.copyfileobj(payload, out, 1 << 20)

            atomic_write_with(target, header_then_payload)
        finally:
            os.unlink(payload_tmp)
        (self.path / LEGACY_CHECKPOINT).unlink(missing_ok=True)  # superseded: one resume point

    def load_checkpoint(self) -> dict[str, Any] | None:
        """The latest checkpoint (None if none); `CorruptCheckpoint` if it fails its hash."""
        if not self.checkpoint.exists():
            return None
        raw = self.checkpoint.read_bytes()
        newline = raw.find(b"\n")
        try:
            header = json.loads(raw[:newline])
            ok = header.get("format") == CHECKPOINT_FORMAT
        except ValueError:
            ok = False
        payload = raw[newline + 1 :]
        if not ok or hashlib.sha256(payload).hexdigest() != header.get("sha256"):
            raise CorruptCheckpoint(
                f"{self.checkpoint} is corrupt (its content does not match its header's sha256); "
                "delete it to restart this run from scratch"
            )
        import torch

        state: dict[str, Any] = torch.load(io.BytesIO(payload), weights_only=False)
        return state

    def mark_failed(self, reason: str, traceback_text: str, step: int) -> None:
        write_json(self.failed, {"reason": reason, "traceback": traceback_text, "step": step})

    def mark_done(self, summary: Mapping[str, Any]) -> None:
        if self.failed.exists():
            self.failed.unlink()
        write_json(self.done, dict(summary))

    def checksums(self) -> dict[str, str]:
        """sha256 of each `CHECKSUMMED` file present (what done.json records at the end)."""
        return {
            name: file_sha256(self.path / name)
            for name in CHECKSUMMED
            if (self.path / name).is_file()
        }

    def modified_files(self) -> list[str]:
        """Files of a finished run that changed (edited, truncated, removed) since done.json
        recorded their checksums; [] for a run that is not done or recorded none (older runs)."""
        if not self.done.exists():
            return []
        try:
            recorded = read_json(self.done).get("checksums") or {}
        except (OSError, ValueError, AttributeError):
            return ["done.json"]
        changed = []
        for name, digest in sorted(recorded.items()):
            path = self.path / name
            if not path.is_file() or file_sha256(path) != digest:
                changed.append(name)
        return changed

    def status(self) -> str:
        """'done', 'failed', 'interrupted' (has a checkpoint or evals), or 'pending'."""
        if self.done.exists():
            return "done"
        if self.failed.exists():
            return "failed"
        if self.checkpoint.exists() or self.evals.exists():
            return "interrupted"
        return "pending"


# ---- suite.json: the suite a results folder holds ----------------------------------------------

SUITE_RECORD = "suite.json"
SUITE_HISTORY = "suite-history"
"""Where earlier, different suite.json files of a results folder are kept."""


class SuiteRecordError(ValueError):
    """A suite.json that cannot be read, or does not hold a suite record."""


@dataclass(frozen=True)
class SuiteCell:
    """A cell as suite.json lists it: its folder and what it runs."""

    folder: str
    """The run folder's name (`ResolvedRun.folder_name`)."""
    run_id: str
    algorithm: str
    task: str
    seed: int | None
    """None only in a suite.json that lacks it (not one `run` wrote)."""
    variant: str
    """The variant label (`benchmark.variants`)."""

    @classmethod
    def of(cls, run: ResolvedRun) -> SuiteCell:
        """The entry of a planned run."""
        return cls(run.folder_name, run.run_id, run.algorithm, run.task, run.seed, run.variant)

    @property
    def variant_kind(self) -> VariantKind:
        """'base', 'ablation' or 'sweep'."""
        return variant_kind(self.variant)


@dataclass(frozen=True)
class SuiteRecord:
    """suite.json: the suite last run into a results folder, how it was given, and its cells."""

    suite: dict[str, Any]
    """The validated suite, dumped as JSON (`benchmark.spec.Suite`)."""
    source: str
    """The suite file it was read from."""
    set_values: list[str]
    """The `--set KEY=VALUE` overrides it was run with."""
    cells: list[SuiteCell]

    @property
    def name(self) -> str | None:
        """The suite's name (None in a record without one)."""
        name = self.suite.get("name")
        return None if name is None else str(name)

    def same_plan(self, other: SuiteRecord) -> bool:
        """Whether two records plan the same runs (the same suite, overrides and cells)."""
        return (self.suite, self.set_values, self.cells) == (
            other.suite,
            other.set_values,
            other.cells,
        )

    def dump(self) -> dict[str, Any]:
        """The JSON value of suite.json."""
        return {
            "suite": self.suite,
            "source": self.source,
            "set": list(self.set_values),
            "cells": [dataclasses.asdict(cell) for cell in self.cells],
        }

    @classmethod
    def parse(cls, data: Any) -> SuiteRecord:
        """The record a suite.json value holds; entries without a folder name are left out.

        Args:
            data: the parsed JSON of a suite.json.

        Returns:
            The record. Raises SuiteRecordError if `data` holds no list of cells.
        """
        if not isinstance(data, dict) or not isinstance(data.get("cells"), list):
            raise SuiteRecordError("no list of cells in it")
        suite = data.get("suite") or {}
        if not isinstance(suite, dict):
            raise SuiteRecordError("its suite is not a mapping")
        cells = [_suite_cell(e) for e in data["cells"] if _names_folder(e)]
        set_values = [str(s) for s in data.get("set") or []]
        return cls(dict(suite), str(data.get("source", "")), set_values, cells)

    def write(self, results: Path) -> None:
        """Write `results/suite.json` (atomically)."""
        write_json(Path(results) / SUITE_RECORD, self.dump())

    @classmethod
    def read(cls, results: Path) -> SuiteRecord:
        """The record of a results folder.

        Args:
            results: the results folder.

        Returns:
            Its record. Raises FileNotFoundError if it has no suite.json, and SuiteRecordError
            (saying why) if that cannot be read or holds no record.
        """
        path = Path(results) / SUITE_RECORD
        if not path.is_file():
            raise FileNotFoundError(path)
        try:
            data = read_json(path)
        except (OSError, ValueError) as error:
            raise SuiteRecordError(f"cannot be read ({error})") from None
        return cls.parse(data)


def _names_folder(entry: Any) -> bool:
    return isinstance(entry, dict) and isinstance(entry.get("folder"), str)


def _suite_cell(entry: Mapping[str, Any]) -> SuiteCell:
    seed = entry.get("seed")
    return SuiteCell(
        folder=entry["folder"],
        run_id=str(entry.get("run_id", "")),
        algorithm=str(entry.get("algorithm", "")),
        task=str(entry.get("task", "")),
        seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        variant=str(entry.get("variant", BASE_VARIANT)),
    )


def keep_in_history(results: Path, stamp: str) -> Path:
    """Move a results folder's suite.json into its suite history.

    Args:
        results: the results folder (it has a suite.json).
        stamp: the time of the move, e.g. `20250101T120000Z`.

    Returns:
        Where it was kept: `suite-history/<stamp>-<hash of its JSON>.json`.
    """
    path = Path(results) / SUITE_RECORD
    try:
        value = read_json(path)
    except ValueError:
        value = {"unreadable": True}
    kept = Path(results) / SUITE_HISTORY / f"{stamp}-{content_hash(value, length=8)}.json"
    kept.parent.mkdir(exist_ok=True)
    os.replace(path, kept)
    return kept


# ---- preparing a results folder for a run --------------------------------------------------------

REPLACED = "replaced"
"""Where a results folder keeps run folders set aside: finished runs modified since
(`prepare_results`, to rerun them), or unfinished ones a merged finished copy replaced."""


@dataclass(frozen=True)
class SetAside:
    """A finished run modified since it finished, whose folder was moved aside to rerun it."""

    folder: str
    """The run folder's name."""
    changed: list[str]
    """Its files that changed (`RunFolder.modified_files`)."""
    kept: Path
    """Where the old folder is kept: `replaced/<folder>-<stamp>`."""


@dataclass(frozen=True)
class PreparedResults:
    """What `prepare_results` did to a results folder, or why it stopped."""

    other_suite: str | None = None
    """The name of the other suite the folder holds, when it refused to run into it (then it
    changed nothing)."""
    history: Path | None = None
    """Where the folder's previous, different suite.json was kept (`keep_in_history`)."""
    set_aside: list[SetAside] = field(default_factory=list)
    """The modified finished runs moved aside to rerun (with `rerun_modified`)."""
    modified: list[str] = field(default_factory=list)
    """The folders of modified finished runs left as they are (without `rerun_modified`)."""
    error: OSError | None = None
    """The failed write that stopped it midway (what it did before is listed all the same)."""

    @property
    def ready(self) -> bool:
        """Whether the folder is ready for the run."""
        return self.other_suite is None and self.error is None


def prepare_results(
    results: Path,
    record: SuiteRecord,
    cells: Sequence[ResolvedRun],
    *,
    replace_suite: bool = False,
    rerun_modified: bool = False,
) -> PreparedResults:
    """Make a results folder ready for a run of `record`: create it and write its suite.json.

    A results folder keeps the history of its suites: suite.json is the latest suite run into it;
    an earlier, different one is moved to suite-history/ first, never lost, and its runs stay on
    disk (`status` and the report name them). Another suite (by name) is refused unless
    `replace_suite`. Finished cells modified since they finished are moved to replaced/ (so that
    they run again) with `rerun_modified`, and listed otherwise.

    Args:
        results: the results folder (created if missing).
        record: the suite about to run into it.
        cells: the suite's cells (`record.cells` as planned runs).
        replace_suite: run into a folder that holds another suite (by name).
        rerun_modified: move modified finished runs aside instead of listing them.

    Returns:
        What was done; not `ready` if the folder holds another suite (nothing was changed) or a
        write failed (its `error`, after what was done before it).
    """
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
    history: Path | None = None
    set_aside: list[SetAside] = []
    modified: list[str] = []
    try:
        results.mkdir(parents=True, exist_ok=True)
        keep, other_suite = _make_way(results, record, replace_suite)
        if other_suite is not None:
            return PreparedResults(other_suite=other_suite)
        if keep:
            history = keep_in_history(results, stamp)
        record.write(results)
        for cell in cells:
            run = RunFolder(cell.folder(results))
            changed = run.modified_files()
            if changed and not rerun_modified:
                modified.append(cell.folder_name)
            elif changed:
                kept = results / REPLACED / f"{cell.folder_name}-{stamp}"
                kept.parent.mkdir(exist_ok=True)
                os.replace(run.path, kept)
                set_aside.append(SetAside(cell.folder_name, changed, kept))
    except OSError as error:
        return PreparedResults(history=history, set_aside=set_aside, error=error)
    return PreparedResults(history=history, set_aside=set_aside, modified=modified)


def _make_way(results: Path, record: SuiteRecord, replace: bool) -> tuple[bool, str | None]:
    """Whether the folder's suite.json goes to the history before `record` replaces it (it is
    another plan, or unreadable), and the name of the other suite it holds if that refuses the
    replacement (without `replace`)."""
    try:
        previous: SuiteRecord | None = SuiteRecord.read(results)
    except FileNotFoundError:
        return False, None
    except SuiteRecordError:
        previous = None  # unreadable: kept in the history all the same
    held = previous.name if previous is not None else None
    if held not in (None, record.name) and not replace:
        return False, held
    return previous is None or not previous.same_plan(record), None
