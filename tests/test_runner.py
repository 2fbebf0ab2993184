"""The reproducibility promises of the runner: same seed → same evaluation rows; a run killed with
SIGKILL resumes to the same rows; a finished suite does no work; failures are recorded and the rest
of the suite goes on; corrupt checkpoints are detected."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from algorithms.base import AlgorithmConfig, Policy, TrainContext
from algorithms.registry import ALGORITHMS, register_algorithm
from benchmark.__main__ import main
from benchmark.plan import expand
from benchmark.runner import run_cell
from benchmark.spec import load_suite
from benchmark.store import EpisodeLog, RunFolder, read_episode_rows
from tests.helpers import (
    RandomActingAlgorithm,
    checkpoint_step,
    episode_table,
    eval_table,
    only_run,
    small_suite,
)

REPO = Path(__file__).resolve().parent.parent


class NaNConfig(AlgorithmConfig):
    fail_at: int = 300
    """Env step at which the loss turns NaN."""


if "test_nan" not in ALGORITHMS:

    @register_algorithm("test_nan")
    class NaNAlgorithm(RandomActingAlgorithm):
        """Acts at random and logs a NaN loss at `fail_at` (tests failure recording)."""

        config_class = NaNConfig

        def on_step(self, ctx: TrainContext) -> None:
            loss = float("nan") if ctx.steps >= self.config.fail_at else 1.0
            ctx.log({"loss": loss})


def test_same_seed_same_evaluation_rows(write_suite, tmp_path):
    path = write_suite(small_suite())
    for name in ("a", "b"):
        assert main(["run", str(path), "--results", str(tmp_path / name), "--workers", "1"]) == 0
    first, second = only_run(tmp_path / "a"), only_run(tmp_path / "b")
    assert eval_table(first) == eval_table(second)
    assert len(eval_table(first)) == 1 + 4  # header + steps 0, 200, 400, 600
    assert episode_table(first) == episode_table(second)
    assert len(episode_table(first).splitlines()) == 1 + 3  # three 200-step Pendulum episodes
    # and a different seed gives different rows (the check above can fail)
    other = write_suite(small_suite(seeds=[1]), "other.yaml")
    assert main(["run", str(other), "--results", str(tmp_path / "c"), "--workers", "1"]) == 0
    assert eval_table(only_run(tmp_path / "c")) != eval_table(first)


def test_run_folder_contents(write_suite, tmp_path):
    path = write_suite(small_suite())
    assert main(["run", str(path), "--results", str(tmp_path / "r"), "--workers", "1"]) == 0
    folder = only_run(tmp_path / "r")
    run = RunFolder(folder)
    assert run.read_run().algorithm_config["batch_size"] == 32
    provenance = json.loads(run.provenance.read_text())
    session = provenance["sessions"][0]
    assert {"git", "packages", "python", "platform", "seed", "config_hash"} <= set(session)
    assert session["packages"]["torch"].startswith("2.")
    assert session["config_hash"] == folder.name.rsplit("-", 1)[1]
    header = run.evals.read_text().splitlines()[0].split(",")
    assert header[:4] == ["step", "return", "return_std", "success"] and "wall_time" in header
    episodes = read_episode_rows(run.episodes)
    assert [(r["step"], r["episode"], r["length"]) for r in episodes] == [
        (200, 0, 200),
        (400, 1, 200),
        (600, 2, 200),
    ]
    assert all(r["success"] is None for r in episodes)  # Pendulum reports no success
    assert all(isinstance(r["return"], float) and r["return"] < 0 for r in episodes)
    assert run.diagnostics.exists() and run.diagnostics.read_text().strip()
    assert run.tensorboard == folder / "scratch" / "tb" and any(run.tensorboard.iterdir())
    done = json.loads(run.done.read_text())
    assert done["steps"] == 600 and done["evaluations"] == 4
    assert not run.checkpoint.exists()  # not kept by default


def test_second_run_of_finished_suite_does_no_work(write_suite, tmp_path, capsys):
    path = write_suite(small_suite())
    results = tmp_path / "r"
    assert main(["run", str(path), "--results", str(results), "--workers", "1"]) == 0
    folder = only_run(results)
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*")}
    capsys.readouterr()
    assert main(["run", str(path), "--results", str(results), "--workers", "1"]) == 0
    assert "1/1 cells done (1 were done already)" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*")} == before


def test_sigkill_mid_run_resumes_to_identical_rows(write_suite, tmp_path):
    path = write_suite(
        small_suite(
            budget=2000, eval={"interval": 400, "episodes": 2}, checkpoint={"interval": 200}
        )
    )
    command = [sys.executable, "-m", "benchmark", "run", str(path), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    subprocess.run(
        [*command, "--results", str(tmp_path / "full")],
        check=True,
        env=env,
        capture_output=True,
        timeout=600,
    )

    results = tmp_path / "killed"
    process = subprocess.Popen(
        [*command, "--results", str(results)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 300
    folder = None
    while time.monotonic() < deadline:
        folders = [p for p in results.glob("*") if p.is_dir()] if results.exists() else []
        if folders and checkpoint_step(folders[0]) >= 800:
            folder = folders[0]
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert folder is not None, "no checkpoint appeared in time"
    assert not (folder / "done.json").exists(), "the run finished before it could be killed"

    again = subprocess.run(
        [*command, "--results", str(results)],
        check=True,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert f"resumed  {folder.name}" in again.stderr  # shown as resumed, not as started
    assert (folder / "done.json").exists()
    full = only_run(tmp_path / "full")
    assert eval_table(folder) == eval_table(full)
    assert (folder / "diagnostics.jsonl").read_text() == (full / "diagnostics.jsonl").read_text()
    assert episode_table(folder) == episode_table(full)
    assert len(episode_table(full).splitlines()) == 1 + 10
    sessions = json.loads((folder / "provenance.json").read_text())["sessions"]
    assert len(sessions) == 2 and sessions[1]["resumed_at_step"] >= 800


def test_failed_run_is_recorded_and_the_suite_goes_on(write_suite, tmp_path, capsys):
    suite = small_suite(algorithms={"sac": small_suite()["algorithms"]["sac"], "test_nan": {}})
    results = tmp_path / "r"
    assert main(["run", str(write_suite(suite)), "--results", str(results), "--workers", "1"]) == 1
    folders = {p.name.split("-")[0]: p for p in results.iterdir() if p.is_dir()}
    assert (folders["sac"] / "done.json").exists()
    failed = json.loads((folders["test_nan"] / "failed.json").read_text())
    assert "NonFiniteMetric" in failed["reason"] and "'loss'" in failed["reason"]
    assert failed["step"] == 300
    assert "failed" in capsys.readouterr().err


def test_corrupt_checkpoint_is_detected_not_used(write_suite, tmp_path):
    suite = load_suite(write_suite(small_suite(budget=1000)))
    [cell] = expand(suite)
    folder = tmp_path / cell.folder_name
    calls = {"n": 0}

    def stop_soon() -> bool:
        calls["n"] += 1
        return calls["n"] > 2

    assert run_cell(cell, folder, should_stop=stop_soon).status == "interrupted"
    checkpoint = folder / "scratch" / "checkpoint.pt"
    data = bytearray(checkpoint.read_bytes())
    data[-100] ^= 0xFF  # flip one byte of the payload
    checkpoint.write_bytes(bytes(data))
    result = run_cell(cell, folder)
    assert result.status == "failed" and "CorruptCheckpoint" in result.reason
    assert not (folder / "done.json").exists()


@pytest.mark.parametrize("workers", [2])
def test_pool_gives_the_same_rows_as_in_process(write_suite, tmp_path, workers):
    path = write_suite(small_suite(seeds=[0, 1]))
    assert (
        main(["run", str(path), "--results", str(tmp_path / "pool"), "--workers", str(workers)])
        == 0
    )
    assert main(["run", str(path), "--results", str(tmp_path / "here"), "--workers", "1"]) == 0
    for folder in (tmp_path / "pool").iterdir():
        if folder.is_dir():
            assert eval_table(folder) == eval_table(tmp_path / "here" / folder.name)


class AnnotatingConfig(AlgorithmConfig):
    pass


if "test_annotating" not in ALGORITHMS:

    @register_algorithm("test_annotating")
    class AnnotatingAlgorithm(RandomActingAlgorithm):
        """Acts with a fixed action and annotates each episode with its last step and that
        step's parity (from episode 1 on: the log gains the columns mid-run)."""

        config_class = AnnotatingConfig

        def train_action(self, ctx: TrainContext) -> np.ndarray:  # rows comparable across runs
            return np.full(1, 0.5, np.float32)

        def on_step(self, ctx: TrainContext) -> None:
            if ctx.steps > 200:
                ctx.annotate_episode({"last_step": ctx.steps, "parity": ctx.steps % 2})


def test_episode_extras_are_columns_and_survive_a_stop(write_suite, tmp_path, stop_after_resets):
    suite = load_suite(write_suite(small_suite(algorithms={"test_annotating": {}}, budget=1000)))
    [cell] = expand(suite)
    full = run_cell(cell, tmp_path / "full" / cell.folder_name)
    assert full.status == "done"
    rows = read_episode_rows(full.folder / "episodes.csv")
    assert (
        episode_table(full.folder).splitlines()[0]
        == "step,episode,return,length,success,last_step,parity"
    )
    assert rows[0]["last_step"] is None  # episode 0 was not annotated
    assert [r["last_step"] for r in rows[1:]] == [400.0, 600.0, 800.0, 1000.0]

    folder = tmp_path / "resumed" / cell.folder_name
    assert run_cell(cell, folder, should_stop=stop_after_resets(3)).status == "interrupted"
    assert len(read_episode_rows(folder / "episodes.csv")) == 3
    assert run_cell(cell, folder).status == "done"
    assert episode_table(folder) == episode_table(full.folder)


def test_annotation_may_not_take_a_log_column(write_suite, tmp_path):
    if "test_bad_annotation" not in ALGORITHMS:

        @register_algorithm("test_bad_annotation")
        class BadAnnotation(RandomActingAlgorithm):
            config_class = AnnotatingConfig

            def on_step(self, ctx: TrainContext) -> None:
                ctx.annotate_episode({"return": 1.0})

    suite = load_suite(write_suite(small_suite(algorithms={"test_bad_annotation": {}})))
    [cell] = expand(suite)
    result = run_cell(cell, tmp_path / cell.folder_name)
    assert result.status == "failed" and "own columns" in result.reason


def test_episode_log_resume_drops_rows_after_the_checkpoint_and_a_torn_line(tmp_path):
    path = tmp_path / "episodes.csv"
    log = EpisodeLog(path)
    log.open()
    for i in range(4):
        log.append({"step": 10 * (i + 1), "episode": i, "return": 0.5 * i, "length": 10})
    log.close()
    with path.open("a") as handle:
        handle.write("50,4,0.")  # a SIGKILL in the middle of a row
    resumed = EpisodeLog(path)
    resumed.open(keep_episodes=2)
    resumed.append({"step": 30, "episode": 2, "return": 9.0, "length": 10, "success": True})
    resumed.close()
    assert path.read_text().splitlines() == [
        "step,episode,return,length,success",
        "10,0,0.0,10,",
        "20,1,0.5,10,",
        "30,2,9.0,10,1",
    ]


def test_progress_rate_counts_from_the_first_step_not_from_the_setup(write_suite, tmp_path):
    suite = load_suite(write_suite(small_suite(budget=300)))
    [cell] = expand(suite)
    messages: list[dict] = []
    assert run_cell(cell, tmp_path / cell.folder_name, progress=messages.append).status == "done"
    progress = [m for m in messages if m.get("event") == "progress"]
    # The first step's message has no rate yet (the setup before it is not stepping), so the
    # display predicts that cell instead of dividing its budget by a near-zero rate.
    assert progress[0]["steps"] == 1 and progress[0]["steps_per_s"] == 0.0
    assert progress[-1]["steps"] == 300 and progress[-1]["steps_per_s"] > 0.0


class DenormalProbeConfig(AlgorithmConfig):
    pass


SMALLEST_NORMAL_FLOAT32 = float(np.finfo(np.float32).tiny)


if "test_denormal_probe" not in ALGORITHMS:

    @register_algorithm("test_denormal_probe")
    class DenormalProbe(RandomActingAlgorithm):
        """Logs what a denormal float32 becomes in its training arithmetic (0: flushed)."""

        config_class = DenormalProbeConfig

        def on_step(self, ctx: TrainContext) -> None:
            import torch

            denormal = torch.tensor([SMALLEST_NORMAL_FLOAT32 / 4], dtype=torch.float32)
            ctx.log({"denormal_times_one": float((denormal * 1.0).item())})


def test_training_flushes_denormals_and_provenance_says_so(write_suite, tmp_path):
    import torch

    suite = load_suite(write_suite(small_suite(algorithms={"test_denormal_probe": {}}, budget=200)))
    [cell] = expand(suite)
    assert run_cell(cell, tmp_path / cell.folder_name).status == "done"
    run = RunFolder(tmp_path / cell.folder_name)
    logged = [json.loads(line)["denormal_times_one"] for line in run.diagnostics.open()]
    assert logged and set(logged) == {0.0}
    assert json.loads(run.provenance.read_text())["sessions"][0]["flush_denormals"] is True
    # outside training (skill builds, this test) arithmetic is IEEE again: the check can fail
    after = torch.tensor([SMALLEST_NORMAL_FLOAT32 / 4], dtype=torch.float32) * 1.0
    assert float(after.item()) > 0.0


class EpochConfig(AlgorithmConfig):
    epoch_steps: int = 100
    """Env steps per epoch: the algorithm "updates" after each epoch's last step."""


if "test_epochs" not in ALGORITHMS:

    @register_algorithm("test_epochs")
    class EpochAlgorithm(RandomActingAlgorithm):
        """Counts an update after every `epoch_steps`-th env step (as an on-policy method updates
        after its rollout's last step) and records the count each evaluation policy was taken at."""

        config_class = EpochConfig
        taken_at: ClassVar[list[int]] = []  # the update count at each eval_policy() call, in order
        updates = 0

        def on_step(self, ctx: TrainContext) -> None:
            if ctx.steps % self.config.epoch_steps == 0:
                self.updates += 1

        def eval_policy(self) -> Policy:
            type(self).taken_at.append(self.updates)
            return super().eval_policy()


def test_an_evaluation_at_an_update_step_scores_the_updated_policy(write_suite, tmp_path):
    # Epochs of 100 steps in 200-step Pendulum episodes: the update after step 100 comes
    # mid-episode (the evaluation runs at the next step), the one after step 200 before a reset,
    # the one after step 600 at the budget (the evaluation runs once train returns).
    suite = small_suite(algorithms={"test_epochs": {}}, eval={"interval": 100, "episodes": 1})
    [cell] = expand(load_suite(write_suite(suite)))
    EpochAlgorithm.taken_at.clear()
    assert run_cell(cell, tmp_path / cell.folder_name).status == "done"
    assert EpochAlgorithm.taken_at == [0, 1, 2, 3, 4, 5, 6]
    steps = [row.split(",")[0] for row in eval_table(tmp_path / cell.folder_name)[1:]]
    assert steps == ["0", "100", "200", "300", "400", "500", "600"]
