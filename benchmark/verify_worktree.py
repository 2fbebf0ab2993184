"""Verify the cells of another commit with that commit's own code (`verify --each-commit`).

A results folder whose algorithms ran at different commits (one rerun after a fix, or each
algorithm at the commit that settled it) cannot be vouched for by one checkout: a rerun at this
checkout tests this checkout's code. For another commit this makes a detached `git worktree` of it
in a temporary folder, a *view* of the results folder that lists only that commit's cells (a
suite.json of those cells beside links to their folders and to the carried skill models), and runs
the worktree's own `python -m benchmark verify` on the view, with this interpreter and the same
draw settings. Both are removed afterwards; the results folder itself is only read.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from benchmark.files import read_json, write_json
from benchmark.provenance import REPO_ROOT
from benchmark.status import StatusError
from benchmark.store import SUITE_RECORD

CARRIED_FOLDERS = ("skills",)
"""Folders of a results folder that a rerun may read besides the cells (the carried models)."""


def verify_at_commit(
    results: Path,
    commit: str,
    names: Sequence[str],
    *,
    options: Sequence[str],
    report: Callable[[str], Any] = print,
) -> dict[str, Any]:
    """Verify some of `names` (cells of `results` run at `commit`) from a worktree of `commit`.

    Args:
        results: the results folder.
        commit: the full sha the cells ran at; it must be in this repository.
        names: the folder names of that commit's finished cells.
        options: the verify options to pass on (`--sample`, `--steps`, `--seed`, `--artifacts`).
        report: where the worktree's verify output goes, line by line.

    Returns:
        The audit that commit's verify wrote (its `results` set to this folder).

    Raises:
        StatusError: the commit is not in this repository, or its verify wrote no audit.
    """
    with tempfile.TemporaryDirectory(prefix="verify-at-") as temporary:
        code, view = Path(temporary) / "code", Path(temporary) / "view"
        _git("worktree", "add", "--detach", str(code), commit, what=f"a worktree of {commit}")
        try:
            write_view(Path(results), names, view)
            process = subprocess.run(
                [sys.executable, "-m", "benchmark", "verify", str(view), *options],
                cwd=code,
                env=dict(os.environ, PYTHONPATH=str(code)),
                capture_output=True,
                text=True,
            )
            for line in process.stdout.splitlines():
                report(f"  [{commit[:12]}] {line}")
            audit = _audit_of(view, commit)
            if audit is None:
                raise StatusError(
                    f"the verify of commit {commit[:12]} wrote no audit "
                    f"(exit {process.returncode}): {process.stderr.strip()[-2000:]}"
                )
        finally:
            _remove_worktree(code)
    audit["results"] = str(Path(results).resolve())
    audit["drawn_from"] = len(names)
    return audit


def write_view(results: Path, names: Sequence[str], view: Path) -> None:
    """A folder that reads as `results` with only the cells `names`: suite.json listing those,
    links to their folders and to the carried folders."""
    view.mkdir(parents=True)
    record = read_json(results / SUITE_RECORD)
    keep = set(names)
    record["cells"] = [c for c in record["cells"] if Path(str(c.get("folder", ""))).name in keep]
    write_json(view / SUITE_RECORD, record)
    for name in [*names, *CARRIED_FOLDERS]:
        if (results / name).exists():
            (view / name).symlink_to((results / name).resolve(), target_is_directory=True)


def _audit_of(view: Path, commit: str) -> dict[str, Any] | None:
    """The audit in the view's verify.json (either form: one audit, or audits by commit)."""
    try:
        record = read_json(view / "verify.json")
    except (OSError, ValueError):
        return None
    if isinstance(record, dict) and "audits" in record:
        record = record["audits"].get(commit)
    return record if isinstance(record, dict) and isinstance(record.get("cells"), list) else None


def _remove_worktree(code: Path) -> None:
    """Best effort: the temporary folder goes anyway, and `prune` forgets a worktree whose
    folder is gone."""
    for args in (("worktree", "remove", "--force", str(code)), ("worktree", "prune")):
        subprocess.run(["git", "-C", str(REPO_ROOT), *args], capture_output=True, check=False)


def _git(*args: str, what: str) -> None:
    try:
        subprocess.run(["git", "-C", str(REPO_ROOT), *args], capture_output=True, check=True)
    except (OSError, subprocess.CalledProcessError) as error:
        stderr = getattr(error, "stderr", b"") or b""
        raise StatusError(f"{what} failed: {stderr.decode(errors='replace').strip()}") from None
