"""The results store: one folder per run, every write atomic (write a temp file, then rename).

    results/<suite>/<run-dir>/
        config.yaml        the resolved cell: algorithm and full config, task, seed, budget, eval
        provenance.json    git SHA and dirty flag, versions, Python, platform, seeds, config hash
        evals.csv          step,return,return_std,success,episode_length,wall_time (a row per eval)
        diagnostics.jsonl  training diagnostics, one JSON object per logged step
        tb/                the same diagnostics as TensorBoard events (if tensorboard is installed)
        checkpoint.pt      the latest resume point (self-verifying: a header with its sha256)
        failed.json        why the last attempt failed (removed when a retry succeeds)
        done.json          written last: the run is finished and is never rerun

Nothing here knows about algorithms; the folder works on a shared filesystem (renames are atomic
within a directory on POSIX filesystems, NFS included).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

EVAL_COLUMNS = ("step", "return", "return_std", "success", "episode_length", "wall_time")
CHECKPOINT_FORMAT = "skillbench-checkpoint/1"


class CorruptCheckpoint(RuntimeError):
    """A checkpoint file whose content does not match the hash in its header."""


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def write_json(path: Path, value: Any) -> None:
    atomic_write_text(path, json.dumps(value, indent=2, sort_keys=True, default=str) + "\n")


def read_json(path: Path) -> Any:
    return json.loads(path.read_text())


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


class RunFolder:
    """Reads and writes one run's folder."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    config = property(lambda self: self.path / "config.yaml")
    provenance = property(lambda self: self.path / "provenance.json")
    evals = property(lambda self: self.path / "evals.csv")
    diagnostics = property(lambda self: self.path / "diagnostics.jsonl")
    tensorboard = property(lambda self: self.path / "tb")
    checkpoint = property(lambda self: self.path / "checkpoint.pt")
    failed = property(lambda self: self.path / "failed.json")
    done = property(lambda self: self.path / "done.json")

    def is_done(self) -> bool:
        return self.done.exists()

    def write_config(self, resolved: Mapping[str, Any]) -> None:
        atomic_write_text(self.config, yaml.safe_dump(dict(resolved), sort_keys=False))

    def read_config(self) -> dict[str, Any]:
        return dict(yaml.safe_load(self.config.read_text()))

    def write_evals(self, rows: Sequence[Mapping[str, float]]) -> None:
        atomic_write_text(self.evals, format_eval_rows(rows))

    def save_checkpoint(self, state: Mapping[str, Any], step: int) -> None:
        """One file, one rename: a JSON header line with the payload's sha256, then the payload.

        The payload goes to a temporary file first and is copied behind the header in blocks, so
        a checkpoint holding a large replay buffer never sits in memory twice."""
        import torch  # here, not at the top: listing and reporting need no torch

        self.path.mkdir(parents=True, exist_ok=True)
        fd, payload_tmp = tempfile.mkstemp(prefix=".payload.", dir=self.path)
        os.close(fd)
        try:
            torch.save(dict(state), payload_tmp)
            header = {
                "format": CHECKPOINT_FORMAT,
                "step": step,
                "sha256": file_sha256(Path(payload_tmp)),
                "bytes": os.path.getsize(payload_tmp),
            }
            fd, final_tmp = tempfile.mkstemp(prefix=f".{self.checkpoint.name}.", dir=self.path)
            try:
                with os.fdopen(fd, "wb") as out, open(payload_tmp, "rb") as payload:
                    out.write(json.dumps(header).encode() + b"\n")
                    shutil.copyfileobj(payload, out, 1 << 20)
                    out.flush()
                    os.fsync(out.fileno())
                os.replace(final_tmp, self.checkpoint)
            except BaseException:
                if os.path.exists(final_tmp):
                    os.unlink(final_tmp)
                raise
        finally:
            os.unlink(payload_tmp)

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

    def status(self) -> str:
        """'done', 'failed', 'interrupted' (has a checkpoint or evals), or 'pending'."""
        if self.done.exists():
            return "done"
        if self.failed.exists():
            return "failed"
        if self.checkpoint.exists() or self.evals.exists():
            return "interrupted"
        return "pending"
