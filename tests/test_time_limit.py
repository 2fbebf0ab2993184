"""The promises of `run --time-limit`: the command ends inside its limit (plus the checkpoints of
its running cells), exits 0 with a summary that says what was left, why, and how to resume; work
predicted not to fit is never started; the resumed suite gives the rows of an uninterrupted one;
`--algorithms` runs a subset and rejects names the suite does not have."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from algorithms.base import AlgorithmConfig, TrainContext
from algorithms.registry import ALGORITHMS, register_algorithm
from benchmark.__main__ import main
from benchmark.cost import PlannedCell
from benchmark.launchers import time_limit
from benchmark.launchers.time_limit import MIN_FILL_S, TimeLimit, next_cell, parse_duration
from benchmark.store import RunFolder
from tests.helpers import RandomActingAlgorithm, episode_table, eval_table, small_suite


class SlowLaterConfig(AlgorithmConfig):
    slow_after: int = 1500
    """Env step after which every step also busy-waits (past the cost probe's 1,000 steps)."""
    sleep_s: float = 0.004
    """Seconds of CPU each slow step spends (busy-waiting)."""


if "test_slow_later" not in ALGORITHMS:

    @register_algorithm("test_slow_later")
    class SlowLater(RandomActingAlgorithm):
        """Acts at random, fast for its cost probe and slow after `slow_after` steps: a cell
        whose prediction is far too short, as a loaded or slower machine makes one."""

        config_class = SlowLaterConfig

        def on_step(self, ctx: TrainContext) -> None:
            if ctx.steps > self.config.slow_after:
                # Busy, not asleep: the cost probes count CPU time, which a sleep does not use
                # (asleep, the cell's probe predicted ~12 s for ~400 s on an idle fast machine).
                end = time.perf_counter() + self.config.sleep_s
                while time.perf_counter() < end:
                    pass


@pytest.mark.parametrize(
    ("text", "seconds"),
    [("90m", 5400), ("2h30m", 9000), ("1h", 3600), ("45s", 45), ("5400", 5400), ("1.5h", 5400)],
)
def test_durations_parse(text, seconds):
    assert parse_duration(text) == seconds


@pytest.mark.parametrize("text", ["", "soon", "0", "-5m", "1h30"])
def test_bad_durations_are_refused_with_the_text(text):
    with pytest.raises(ValueError, match=r"duration|positive"):
        parse_duration(text)


def test_the_longest_cell_that_fits_starts_first():
    limit = TimeLimit(1000.0)
    queued = [PlannedCell("short", 10, 100.0), PlannedCell("long", 10, 700.0)]
    queued += [PlannedCell("too-long", 10, 5000.0), PlannedCell("unknown", 10, None)]
    assert next_cell(queued, limit).name == "long"
    assert next_cell(queued, limit, slowdown=2.0).name == "short"  # measured twice as slow
    assert next_cell(queued[2:], limit) is None
    assert next_cell(queued, None).name == "short"  # no limit: suite order


def test_fill_starts_the_shortest_cell_that_cannot_finish_if_time_is_left():
    queued = [PlannedCell("long", 10, 9000.0), PlannedCell("short", 10, 5000.0)]
    queued += [PlannedCell("unknown", 10, None)]
    assert next_cell(queued, TimeLimit(1000.0)) is None  # nothing fits
    assert next_cell(queued, TimeLimit(1000.0, fill=True)).name == "short"
    fits = [*queued, PlannedCell("fits", 10, 100.0)]
    assert next_cell(fits, TimeLimit(1000.0, fill=True)).name == "fits"  # fitting comes first
    assert next_cell(queued, TimeLimit(MIN_FILL_S, fill=True)) is None  # too little left
    assert next_cell(queued[2:], TimeLimit(1000.0, fill=True)).name == "unknown"


def test_limit_holds_and_the_summary_says_how_to_resume(write_suite, tmp_path, capsys):
    suite = small_suite(algorithms={"test_slow_later": {}}, budget=20_000)
    suite["eval"] = {"interval": 10_000, "episodes": 1}
    path = write_suite(suite)
    results = tmp_path / "r"
    args = ["run", str(path), "--results", str(results), "--artifacts", str(tmp_path / "a")]
    assert main([*args, "--dry-run"]) == 0  # its probe is cached: the limit is all running
    capsys.readouterr()
    started = time.monotonic()
    code = main([*args, "--workers", "1", "--time-limit", "12s"])
    elapsed = time.monotonic() - started
    out = capsys.readouterr().out
    assert code == 0
    # ~70 s of work unlimited; the limit, then one 200-step episode (~1 s) and the checkpoint
    assert elapsed < 12 + 5, out
    assert "time limit 12 s reached" in out
    assert "0/1 cells done (0 were done already), 0 failed, 1 stopped" in out
    assert f"resume with: python -m benchmark run {path}" in out and "--time-limit 12s" in out
    [folder] = [p for p in results.iterdir() if p.is_dir()]
    assert RunFolder(folder).checkpoint.exists() and not RunFolder(folder).is_done()


def _a_cell_that_cannot_fit(write_suite, tmp_path):
    """`run` arguments of a one-cell suite of ~400 s of busy-waiting, and its results folder."""
    slow = {"slow_after": 0, "sleep_s": 0.002}
    suite = small_suite(algorithms={"test_slow_later": slow}, budget=200_000)
    suite["eval"] = {"interval": 100_000, "episodes": 1}
    results = tmp_path / "r"
    args = ["run", str(write_suite(suite)), "--results", str(results), "--workers", "1"]
    return [*args, "--artifacts", str(tmp_path / "a")], results


def test_work_that_cannot_fit_is_not_started_and_named(write_suite, tmp_path, capsys):
    args, results = _a_cell_that_cannot_fit(write_suite, tmp_path)
    assert main([*args, "--dry-run"]) == 0  # its probe is cached: the limit is all running
    assert main([*args, "--time-limit", "20s"]) == 0
    out = capsys.readouterr().out
    assert "0/1 cells done" in out and "1 not started" in out
    assert "run it with --time-limit of at least" in out
    assert not [p for p in results.iterdir() if p.is_dir()]  # nothing was begun


def test_fill_starts_a_cell_that_cannot_finish_and_stops_it_at_the_limit(
    write_suite, tmp_path, capsys, monkeypatch
):
    args, results = _a_cell_that_cannot_fit(write_suite, tmp_path)
    assert main([*args, "--fill"]) == 2
    assert "--fill: needs --time-limit" in capsys.readouterr().err
    assert main([*args, "--dry-run"]) == 0  # its probe is cached: the limit is all running
    monkeypatch.setattr(time_limit, "MIN_FILL_S", 0.0)  # a test cannot wait 10 minutes
    assert main([*args, "--time-limit", "15s", "--fill"]) == 0
    out = capsys.readouterr().out
    assert "0/1 cells done (0 were done already), 0 failed, 1 stopped" in out, out
    assert "--time-limit 15s --fill" in out  # the resume command keeps it
    [folder] = [p for p in results.iterdir() if p.is_dir()]
    assert RunFolder(folder).checkpoint.exists() and not RunFolder(folder).is_done()


def test_a_suite_stopped_at_its_limit_resumes_to_the_uninterrupted_rows(
    write_suite, tmp_path, monkeypatch, capsys
):
    suite = small_suite(seeds=[0, 1], budget=1000)
    suite["eval"] = {"interval": 500, "episodes": 2}
    path = write_suite(suite)
    common = ["--artifacts", str(tmp_path / "a"), "--workers", "1", "--time-limit", "30m"]
    assert main(["run", str(path), "--results", str(tmp_path / "full"), *common]) == 0
    asked = 0

    def stop_due_at_the_fifth_question(self: TimeLimit) -> bool:
        nonlocal asked  # asked before each cell and at each episode start: 600-800 steps in
        asked += 1
        return asked >= 5

    with monkeypatch.context() as patch:
        patch.setattr(TimeLimit, "stop_due", stop_due_at_the_fifth_question)
        chunk = ["run", str(path), "--results", str(tmp_path / "chunks"), *common]
        assert main(chunk) == 0
    out = capsys.readouterr().out
    assert "0/2 cells done (0 were done already), 0 failed, 1 stopped, 1 not started" in out
    assert main(chunk) == 0
    assert "2/2 cells done (0 were done already)" in capsys.readouterr().out
    for full in (tmp_path / "full").iterdir():
        if full.is_dir():
            chunked = tmp_path / "chunks" / full.name
            assert eval_table(chunked) == eval_table(full)
            assert episode_table(chunked) == episode_table(full)


def test_algorithms_selects_cells_and_refuses_unknown_names(write_suite, tmp_path, capsys):
    fast = {"slow_after": 10**9}
    path = write_suite(small_suite(algorithms={"sac": {}, "test_slow_later": fast}))
    results = tmp_path / "r"
    assert main(["run", str(path), "--results", str(results), "--algorithms", "dsr"]) == 2
    err = capsys.readouterr().err
    assert "--algorithms: dsr not in this suite; its algorithms: sac, test_slow_later" in err
    assert not results.exists()
    only = ["--workers", "1", "--algorithms", "test_slow_later"]
    assert main(["run", str(path), "--results", str(results), *only]) == 0
    assert [p.name.split("-")[0] for p in results.iterdir() if p.is_dir()] == ["test_slow_later"]
    assert "1/1 cells done" in capsys.readouterr().out


def test_a_skill_build_stopped_at_the_limit_goes_on_elsewhere_to_the_same_model(
    tmp_path, monkeypatch
):
    import io
    import shutil
    import subprocess

    from rich.console import Console

    from benchmark.artifacts.plan import plan_artifacts
    from benchmark.artifacts.skills import build_progress
    from benchmark.artifacts.store import ArtifactStore, read_manifest
    from benchmark.launchers.builds import build_artifacts
    from benchmark.launchers.display import Display
    from benchmark.plan import expand
    from benchmark.spec import validate_suite
    from tests.helpers import TINY_HIERARCHICAL, TINY_RESKILL_SKILLS

    three_epochs = {**TINY_RESKILL_SKILLS, "epochs": 3}
    dsr = {**TINY_HIERARCHICAL, "skills": {"preset": "reskill", "overrides": three_epochs}}
    suite = small_suite(tasks=["reskill/place_multigoal"], algorithms={"dsr": dsr}, budget=100)
    suite["eval"] = {"interval": 100, "episodes": 1}
    cells = expand(validate_suite(suite, "s.yaml"))
    display = Display(1, Console(file=io.StringIO()))
    straight = ArtifactStore(tmp_path / "straight")
    build_artifacts(cells, straight, display)
    [model] = plan_artifacts(cells, straight).skill_models.values()

    results = tmp_path / "results"
    first = ArtifactStore(tmp_path / "first-machine")
    # its dataset collected (a collection, too, would stop at a past deadline)
    shutil.copytree(straight.root / "datasets", first.root / "datasets")
    build_artifacts(cells, first, display, results=results, deadline=time.time())  # past: stop
    progress = build_progress(results, model.hash) / "checkpoint.pt"
    assert progress.exists() and not (first.root / "skills" / model.hash).exists()
    repo = Path(__file__).resolve().parents[1]
    kept = "reports/manipulation-short/results/skill-progress/h/checkpoint.pt"
    ignored = subprocess.run(["git", "check-ignore", "--no-index", "-q", kept], cwd=repo)
    assert ignored.returncode == 1  # committed with the results folder

    elsewhere = tmp_path / "clone"  # another machine: the results folder, a new store
    shutil.copytree(results, elsewhere)
    second = ArtifactStore(tmp_path / "second-machine")
    from algorithms.skills import training

    epochs: list[int] = []
    original_epoch = training.train_epoch

    def counted_epoch(state: Any, *args: Any) -> Any:
        epochs.append(state.epoch)
        return original_epoch(state, *args)

    monkeypatch.setattr(training, "train_epoch", counted_epoch)
    build_artifacts(cells, second, display, results=elsewhere)
    assert epochs == [1, 2]  # it went on from the first machine's epoch
    built = second.root / "skills" / model.hash
    assert read_manifest(built) == read_manifest(straight.root / "skills" / model.hash)
    assert not build_progress(elsewhere, model.hash).exists()  # done: the state is gone
    assert read_manifest(elsewhere / "skills" / model.hash) == read_manifest(built)  # carried


def test_a_stopped_cell_without_its_checkpoint_starts_again_to_the_same_files(
    write_suite, tmp_path, stop_after_resets
):
    from benchmark.plan import expand
    from benchmark.runner import run_cell
    from benchmark.spec import load_suite

    suite = small_suite(budget=1000)
    suite["eval"] = {"interval": 500, "episodes": 2}
    [cell] = expand(load_suite(write_suite(suite)))
    full = run_cell(cell, tmp_path / "full" / cell.folder_name)
    folder = tmp_path / "moved" / cell.folder_name  # stopped here, then carried without scratch
    assert run_cell(cell, folder, should_stop=stop_after_resets(3)).status == "interrupted"
    RunFolder(folder).checkpoint.unlink()
    assert run_cell(cell, folder).status == "done"
    for name in ("evals.csv", "episodes.csv", "diagnostics.jsonl"):
        if name == "evals.csv":
            assert eval_table(folder) == eval_table(full.folder)
        else:
            assert (folder / name).read_text() == (full.folder / name).read_text(), name
