"""The Ray launcher gives the same evaluation rows as the local one (and skips finished runs); a run
whose Ray worker is killed mid-run is retried and resumes from its checkpoint to the same rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmark.__main__ import main
from tests.helpers import checkpoint_step, episode_table, eval_table, only_run, small_suite

pytest.importorskip("ray", reason="the Ray launcher is an optional extra: pip install -e '.[ray]'")

REPO = Path(__file__).resolve().parent.parent


# Slow (a local Ray cluster's start and its workers' imports: 430 s of a 2,374 s run on a loaded
# 2-core machine, the largest test of the default run, which must stay under 10 minutes); `tox -e
# slow` runs it.
@pytest.mark.slow
def test_ray_launcher_matches_local(write_suite, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    path = write_suite(small_suite(seeds=[0, 1]))
    ray_results, local_results = tmp_path / "ray", tmp_path / "local"
    assert main(["run", str(path), "--results", str(ray_results), "--launcher", "ray"]) == 0
    assert main(["run", str(path), "--results", str(local_results), "--workers", "1"]) == 0
    folders = [p for p in ray_results.iterdir() if p.is_dir()]
    assert len(folders) == 2
    for folder in folders:
        assert (folder / "done.json").exists()
        assert eval_table(folder) == eval_table(local_results / folder.name)
    capsys.readouterr()
    assert main(["run", str(path), "--results", str(ray_results), "--launcher", "ray"]) == 0
    assert "2/2 cells done (2 were done already)" in capsys.readouterr().out


def _descendants(root: int) -> list[int]:
    """The processes below `root` (from /proc: Ray's raylet and its workers are children of the
    driver that started the local cluster), so that no other Ray on the machine is touched."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _title(pid: int) -> str:
    """A process's title: Ray names a worker `ray::<task>` while it runs a task (`ray::IDLE`
    between tasks), by rewriting its argv, which /proc/<pid>/cmdline shows."""
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().split(b"\0")[0].decode()
    except OSError:
        return ""


def _gone(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


# Slow (a Ray cluster's start and a killed worker's retry: ~2 minutes on 2 cores); the local
# launcher's SIGKILL test keeps the resume promise in the default run.
@pytest.mark.slow
def test_ray_worker_killed_mid_run_retries_and_resumes_to_identical_rows(write_suite, tmp_path):
    path = write_suite(small_suite(checkpoint={"interval": 200}))  # checkpoints at 200 and 400
    results = tmp_path / "ray"
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = str(REPO)
    command = [sys.executable, "-m", "benchmark", "run", str(path), "--launcher", "ray"]
    log = tmp_path / "stderr.txt"  # a file, not a pipe: nothing can block on a full pipe
    with log.open("w") as stderr_file:
        process = subprocess.Popen(
            [*command, "--results", str(results)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=stderr_file,
            start_new_session=True,  # its own process group: the cleanup below reaches the cluster
        )
    try:
        deadline = time.monotonic() + 300
        folder, worker = None, None
        while time.monotonic() < deadline and process.poll() is None:
            folders = [p for p in results.glob("*") if p.is_dir()] if results.exists() else []
            if folders and checkpoint_step(folders[0]) >= 200:
                folder = folders[0]
                workers = [p for p in _descendants(process.pid) if _title(p) == "ray::_remote_run"]
                assert len(workers) == 1, f"expected one worker running the cell, got {workers}"
                [worker] = workers
                os.kill(worker, signal.SIGKILL)
                break
            time.sleep(0.05)
        if worker is None:
            ended = process.poll() is not None
            pytest.fail(
                f"the run ended (exit {process.returncode}) before it could be killed:\n"
                + log.read_text()
                if ended
                else "no checkpoint appeared in time"
            )
        gone_by = time.monotonic() + 30
        while not _gone(worker) and time.monotonic() < gone_by:
            time.sleep(0.01)
        assert _gone(worker), "the killed worker is still running"
        killed_at = checkpoint_step(folder)  # the killed worker's last checkpoint, now fixed
        assert not (folder / "done.json").exists(), "the run finished before it could be killed"

        # the uninterrupted local run, here while Ray retries the task
        assert main(["run", str(path), "--results", str(tmp_path / "local"), "--workers", "1"]) == 0
        process.wait(timeout=600)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)  # twice: stop at once, shut the cluster down
            time.sleep(0.5)
            os.killpg(process.pid, signal.SIGINT)
            try:
                process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
    stderr = log.read_text()
    assert process.returncode == 0, stderr
    assert folder is not None
    assert f"resumed  {folder.name}" in stderr  # the retry continued from the checkpoint
    assert (folder / "done.json").exists()
    full = only_run(tmp_path / "local")
    assert eval_table(folder) == eval_table(full)
    assert episode_table(folder) == episode_table(full)
    assert (folder / "diagnostics.jsonl").read_text() == (full / "diagnostics.jsonl").read_text()
    sessions = json.loads((folder / "provenance.json").read_text())["sessions"]
    assert [s["resumed_at_step"] for s in sessions] == [0, killed_at]
    assert killed_at in (200, 400)
