"""The fresh process a killed run resumes in: a Python process that never saw the run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from benchmark.check.runs import time_limit
from benchmark.check.subject import Subject


class FreshProcess:
    """A Python process started for the check, that resumes run folders it is sent (one JSON
    line each) with `run_cell`: it never saw the runs, so a checkpoint it resumes from makes a
    round trip through the disk and a fresh interpreter. One serves a whole session of checks
    (a process start costs seconds of imports)."""

    def __init__(self) -> None:
        self._process: subprocess.Popen[str] | None = None

    def __enter__(self) -> FreshProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self) -> subprocess.Popen[str]:
        if self._process is None or self._process.poll() is not None:
            paths = [p for p in sys.path if p and Path(p).is_dir()]
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
            self._process = subprocess.Popen(
                [sys.executable, "-m", "benchmark.check", "--serve"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                env=env,
            )
        return self._process

    def resume(self, folder: Path, subject: Subject) -> tuple[str, str]:
        """Resume a run folder there; returns (status, reason) of its `run_cell`."""
        process = self._start()
        assert process.stdin is not None and process.stdout is not None
        request = {
            "folder": str(folder),
            "artifacts": str(subject.artifacts),
            "module": subject.entry.cls.__module__,
            "timeout_s": subject.timeout_s,
        }
        process.stdin.write(json.dumps(request) + "\n")
        process.stdin.flush()
        line = process.stdout.readline()
        if not line:
            self.close()
            return "failed", "the fresh process died"
        reply = json.loads(line)
        return str(reply["status"]), str(reply["reason"])

    def close(self) -> None:
        if self._process is not None:
            if self._process.stdin is not None:
                self._process.stdin.close()
            try:
                self._process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None


def serve() -> int:
    """The fresh process's loop: resume each run folder named on stdin, reply on stdout."""
    import importlib

    import torch

    from benchmark.launchers.local import TORCH_THREADS
    from benchmark.runner import RunOptions, run_cell
    from benchmark.store import RunFolder

    torch.set_num_threads(TORCH_THREADS)
    out = sys.stdout
    sys.stdout = sys.stderr  # only replies on the real stdout
    for line in sys.stdin:
        request = json.loads(line)
        try:
            if request["module"] != "__main__":
                importlib.import_module(request["module"])  # registers a plugin's algorithm
            folder = Path(request["folder"])
            with time_limit(float(request["timeout_s"])):
                result = run_cell(
                    RunFolder(folder).read_run(),
                    folder,
                    options=RunOptions(artifacts=Path(request["artifacts"])),
                )
            reply = {"status": result.status, "reason": result.reason}
        except Exception as error:
            reply = {"status": "failed", "reason": f"{type(error).__name__}: {error}"}
        out.write(json.dumps(reply) + "\n")
        out.flush()
    return 0
