"""The suite cost model: the dry-run's estimate (builds, cells, wall time) and the live ETA."""

from __future__ import annotations

import io
import re
import time
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

from benchmark.__main__ import main
from benchmark.artifacts.store import ArtifactStore
from benchmark.cost import (
    Build,
    BuildEstimate,
    CellEstimate,
    PlannedCell,
    SuiteEstimate,
    TrainingRates,
    cell_seconds,
    describe,
    estimate_suite,
    required_builds,
    schedule_makespan,
)
from benchmark.launchers import display as display_module
from benchmark.launchers.display import Display
from benchmark.launchers.local import launch
from benchmark.plan import expand
from benchmark.resolved import ResolvedRun, RunEval
from benchmark.spec import load_suite
from tests.helpers import small_suite

TINY_SKILL_SUITE: dict[str, Any] = {
    "name": "skills",
    "tasks": ["reskill/table_cleanup"],
    "algorithms": {
        "dsr": {
            "skills": {
                "preset": "reskill",
                "overrides": {
                    "dataset_episodes": 30,
                    "epochs": 2,
                    "batch_size": 16,
                    "validation_segments": 50,
                    "encoder_hidden": 32,
                    "decoder_hidden": [32, 32],
                    "flow_hidden": 32,
                },
            },
            "hidden_sizes": [16, 16],
            "train_pi_iters": 5,
            "train_v_iters": 5,
        }
    },
    "seeds": [0, 1],
    "budget": 3000,
    "eval": {"interval": 1000, "episodes": 1},
}


def test_dry_run_on_a_suite_with_missing_artifacts_names_each_build_with_its_estimate(
    write_suite, tmp_path, capsys
):
    suite_file = write_suite(TINY_SKILL_SUITE)
    results, artifacts = tmp_path / "results", tmp_path / "artifacts"
    args = ["run", str(suite_file), "--results", str(results), "--artifacts", str(artifacts)]
    assert main([*args, "--dry-run", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    builds = required_builds(expand(load_suite(suite_file)), ArtifactStore(artifacts))
    assert [b.kind for b in builds] == ["datasets", "skills"]
    for build in builds:
        [line] = [line for line in out.splitlines() if build.hash in line]
        assert line.strip().startswith(f"build {build.kind}/{build.hash}"), line
        assert re.search(r"~\d+ (s|min|h|days)$", line), line
    assert "2 to build, 0 to reuse" in out
    assert re.search(
        r"estimated wall time with --workers 1:\n  at the present load \(.*\): ~\d+ (s|min)", out
    ), out
    assert not results.exists(), "a dry-run writes nothing to the results folder"
    # the probes went into the artifact store's cache only; a second estimate runs none
    assert (artifacts / "cost").is_dir() and not (artifacts / "datasets").exists()
    assert main([*args, "--dry-run", "--workers", "1"]) == 0
    assert "probes: none needed" in capsys.readouterr().out


def test_dry_run_of_a_bad_suite_exits_2_and_writes_nothing(write_suite, tmp_path, capsys):
    suite_file = write_suite(small_suite(budget="many"))
    results, artifacts = tmp_path / "results", tmp_path / "artifacts"
    code = main(
        ["run", str(suite_file), "--dry-run", "--results", str(results), "--artifacts",
         str(artifacts)]
    )  # fmt: skip
    assert code == 2
    assert "budget" in capsys.readouterr().err
    assert not results.exists() and not artifacts.exists()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A tiny suite (SAC on Pendulum, 2 seeds of 600 steps): its estimate, then its measured
    launch, on one worker."""
    root = tmp_path_factory.mktemp("tiny")
    suite_file = root / "suite.yaml"
    import yaml

    suite_file.write_text(yaml.safe_dump(small_suite(seeds=[0, 1])))
    cells = expand(load_suite(suite_file))
    results, store = root / "results", ArtifactStore(root / "artifacts")
    estimate = estimate_suite(cells, results, store, workers=1)
    start = time.perf_counter()
    summary = launch(cells, results, workers=1)
    measured = time.perf_counter() - start
    assert summary.count("done") == 2
    return {
        "suite": suite_file,
        "results": results,
        "artifacts": store.root,
        "estimate": estimate,
        "measured": measured,
    }


def test_estimate_of_a_tiny_run_is_within_a_generous_bound_of_its_wall_time(tiny_run):
    predicted = tiny_run["estimate"].wall_seconds()
    measured = tiny_run["measured"]
    assert all(c.source == "probe" for c in tiny_run["estimate"].cells)
    print(f"tiny run: predicted {predicted:.1f} s, measured {measured:.1f} s")
    assert predicted / 3 <= measured <= predicted * 3, (predicted, measured)


def test_dry_run_on_a_finished_suite_says_nothing_is_left_to_do(tiny_run, capsys):
    code = main(
        ["run", str(tiny_run["suite"]), "--dry-run", "--results", str(tiny_run["results"]),
         "--artifacts", str(tiny_run["artifacts"])]
    )  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert "nothing is left to do: all 2 cells are done" in out


def test_finished_runs_of_this_machine_give_the_estimate_of_their_sibling_seeds(tiny_run):
    """A third seed of the finished suite is estimated from the two finished runs."""
    suite = load_suite(tiny_run["suite"], ["seeds=[0, 1, 2]"])
    estimate = estimate_suite(
        expand(suite), tiny_run["results"], ArtifactStore(tiny_run["artifacts"]), workers=1
    )
    [todo] = estimate.todo
    assert todo.cell.seed == 2 and todo.source == "2 finished runs"
    assert todo.seconds is not None and todo.seconds > 0


def test_eta_line_shows_env_steps_done_of_total_a_rate_and_the_time_left(monkeypatch):
    monkeypatch.setattr(display_module, "PLAIN_SUMMARY_PERIOD_S", -1.0)
    out = io.StringIO()
    display = Display(2, Console(file=out, force_terminal=False, width=200))
    display.expect([PlannedCell("a", 1000, 20.0), PlannedCell("b", 1000, 20.0)], workers=1)
    with display:
        display.started("a")
        display.update("a", {"event": "progress", "steps": 500, "budget": 1000,
                             "steps_per_s": 100.0})  # fmt: skip
    line = [line for line in out.getvalue().splitlines() if line.startswith("cells")][-1]
    # a: 500 steps left at 100/s; b: its 20 s predicted, corrected by a's measured speed
    match = re.search(r"env steps 500/2,000, 100 steps/s, ~(\d+) s left", line)
    assert match, line
    assert 5 <= int(match.group(1)) <= 30, line


def test_log_lines_are_not_wrapped_at_the_consoles_width(monkeypatch):
    """Out of a terminal (a log, a pipe) each event is one line, however narrow the console."""
    monkeypatch.setattr(display_module, "PLAIN_SUMMARY_PERIOD_S", -1.0)
    out = io.StringIO()
    display = Display(1, Console(file=out, force_terminal=False, width=40))
    name = "dsr-reskill_table_cleanup-s0-0123456789abcdef"
    display.expect([PlannedCell(name, 1000, 20.0)], workers=1)
    with display:
        display.build_started("datasets/0123456789abcdef", "blocks dataset of 40,000 (for 1 cell)")
        display.started(name)
        display.update(name, {"steps": 500, "budget": 1000, "steps_per_s": 100.0})
        display.stopping("the time limit is near")
        display.finished(name, "interrupted", "stopped at its next episode start, step 500")
    lines = out.getvalue().splitlines()
    assert [line.split()[0] for line in lines] == [
        "building", "started", "cells", "stopping", "interrupted",
    ], lines  # fmt: skip
    assert lines[0].endswith("(for 1 cell)") and lines[-1].endswith("step 500")


def test_eta_without_predictions_counts_queued_cells_at_the_running_rate():
    display = Display(2, Console(file=io.StringIO(), force_terminal=False))
    display.expect([PlannedCell("a", 1000), PlannedCell("b", 1000)], workers=1)
    display.started("a")
    assert display.seconds_left() is None  # nothing measured yet
    display.update("a", {"steps": 500, "budget": 1000, "steps_per_s": 100.0})
    assert display.seconds_left() == pytest.approx(5.0 + 10.0)


def test_wall_time_schedules_jobs_greedily_over_the_workers():
    assert schedule_makespan([4.0, 1.0, 1.0, 1.0], workers=2) == 4.0
    assert schedule_makespan([1.0, 1.0, 1.0, 1.0], workers=2) == 2.0
    assert schedule_makespan([2.0], workers=2, busy_until=[3.0]) == 3.0
    assert schedule_makespan([], workers=3) == 0.0


def test_cell_time_counts_warm_up_steady_steps_evaluations_and_setup():
    rates = TrainingRates(1000.0, 100.0, 500.0, 2000.0, 2.0)
    resolved = ResolvedRun(
        algorithm="sac",
        algorithm_config={},
        task="gym/Pendulum-v1",
        task_version="1",
        seed=0,
        budget=3000,
        eval=RunEval(interval=1000, episodes=2),
        checkpoint_interval=1000,
        device="cpu",
        variant="base",
        variant_overrides={},
    )
    # 1000 warm-up steps at 1000/s, 2000 at 100/s, 4 evaluations of 2 x 50 steps at 500/s
    assert cell_seconds(resolved, rates, 1000, horizon=50) == pytest.approx(
        2.0 + 1.0 + 20.0 + 4 * 100 / 500
    )
    # resumed at step 2000: 1000 steady steps, the evaluations at 3000 only
    assert cell_seconds(resolved, rates, 1000, 50, from_step=2000) == pytest.approx(
        2.0 + 10.0 + 100 / 500
    )


def _sac_cell(seed: int) -> ResolvedRun:
    return ResolvedRun(
        algorithm="sac",
        algorithm_config={},
        task="gym/Pendulum-v1",
        task_version="1",
        seed=seed,
        budget=3000,
        eval=RunEval(interval=1000, episodes=2),
        checkpoint_interval=1000,
        device="cpu",
        variant="base",
        variant_overrides={},
    )


def test_dry_run_wall_time_lines_each_keep_to_one_load_condition(tmp_path):
    """Each wall-time line gives its total, builds and cells under one condition: at half a
    core per worker (the present load) each figure is twice the idle one (the one dataset is
    collected by both workers: 30 min of CPU in 15 min idle)."""
    build = Build(
        kind="datasets",
        path=tmp_path / "datasets" / "abc123",
        what="blocks dataset",
        exists=False,
        family="blocks",
        skill_config=None,
        dataset=tmp_path / "datasets" / "abc123",
        obs_dim=3,
        act_dim=1,
        cells=1,
    )
    estimate = SuiteEstimate(
        cells=[CellEstimate(_sac_cell(seed), 3600.0, "probe") for seed in (0, 1)],
        builds=[BuildEstimate(build, 1800.0)],
        workers=2,
        cores=2,
        present_share=0.5,
    )
    lines = describe(estimate).splitlines()
    [present] = [line for line in lines if "at the present load" in line]
    [idle] = [line for line in lines if "on an idle machine" in line]
    assert present.strip() == (
        "at the present load (each worker gets 50% of a core of 2): ~2.5 h: builds 30 min, "
        "then 2 cells 2.0 h"
    )
    assert idle.strip() == (
        "on an idle machine (each worker gets 100% of a core of 2): ~75 min: builds 15 min, "
        "then 2 cells 60 min"
    )
    assert "2.0 h of CPU on one core in all" in describe(estimate)
    assert "(for 1 cell)" in describe(estimate), "one cell is singular"


def test_dry_run_without_an_estimate_for_some_cells_gives_a_floor_and_says_what_it_leaves_out(
    tmp_path,
):
    """An unknown cost counts 0 in the sums (`--no-probe` on uncached rates): the wall time is
    then a floor that names what it leaves out, and the probes line does not say none were
    needed."""
    estimate = SuiteEstimate(
        cells=[
            CellEstimate(_sac_cell(0), 3600.0, "probe"),
            CellEstimate(_sac_cell(1), None, "no cached rates (not probed)"),
        ],
        builds=[],
        workers=1,
        cores=2,
    )
    text = describe(estimate)
    [idle] = [line for line in text.splitlines() if "on an idle machine" in line]
    assert "at least ~60 min (without 1 cell): builds 0 s, then 2 cells 60 min" in idle, idle
    assert "probes: none run; 1 cell without an estimate" in text
    assert "probes: none needed" not in text


def test_probe_cache_is_keyed_by_host(monkeypatch, tmp_path):
    from benchmark.cost import probe_cache

    cells = expand(load_suite_dict(small_suite(), tmp_path))
    shape = probe_cache.env_shape(cells[0].task)
    key = probe_cache.algorithm_key(cells[0], shape)
    monkeypatch.setattr(probe_cache, "host_name", lambda: "elsewhere")
    assert probe_cache.algorithm_key(cells[0], shape) != key


def test_probe_cache_is_keyed_by_the_code_it_timed(monkeypatch, tmp_path):
    from benchmark.cost import code_version, probe_cache

    cells = expand(load_suite_dict(small_suite(), tmp_path))
    shape = probe_cache.env_shape(cells[0].task)
    key = probe_cache.algorithm_key(cells[0], shape)
    env_key = probe_cache.env_rate_key(cells[0].task)
    assert set(key["code"]["sources"]) == {"algorithms", "benchmark.tasks"}

    def edited(package: str) -> str:
        return "edited" if package == "algorithms" else "same"

    monkeypatch.setattr(code_version, "package_sources_hash", edited)
    assert probe_cache.algorithm_key(cells[0], shape) != key, "an algorithm edit re-probes it"
    assert probe_cache.env_rate_key(cells[0].task) != env_key  # ("same" is another hash too)
    monkeypatch.setattr(code_version, "library_versions", lambda: {"torch": "0.0"})
    assert probe_cache.algorithm_key(cells[0], shape)["code"]["libraries"] == {"torch": "0.0"}


def test_a_packages_sources_hash_changes_with_any_file_of_it(tmp_path, monkeypatch):
    from benchmark.cost.code_version import package_sources_hash

    package = tmp_path / "probed_pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "step.py").write_text("RATE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = package_sources_hash("probed_pkg")
    package_sources_hash.cache_clear()
    assert package_sources_hash("probed_pkg") == before, "the same files give the same hash"
    (package / "sub" / "step.py").write_text("RATE = 2\n")
    package_sources_hash.cache_clear()
    assert package_sources_hash("probed_pkg") != before
    assert package_sources_hash("no_such_package_here") == "unknown"
    package_sources_hash.cache_clear()


def load_suite_dict(content: dict[str, Any], folder: Path) -> Any:
    import yaml

    path = folder / "suite.yaml"
    path.write_text(yaml.safe_dump(content))
    return load_suite(path)


def test_variants_past_the_probe_budget_borrow_their_first_configs_rates(tmp_path):
    content = small_suite(
        variants=[{"name": "small_batch", "algorithms": ["sac"], "overrides": {"batch_size": 16}}]
    )
    cells = expand(load_suite_dict(content, tmp_path))
    store = ArtifactStore(tmp_path / "artifacts")
    estimate = estimate_suite(cells, tmp_path / "results", store, workers=1, probe_budget_s=0.0)
    sources = {c.cell.variant: c.source for c in estimate.cells}
    assert sources == {
        "base": "probe",
        "small_batch": "rates of the first config (probe budget spent)",
    }
    assert all(c.seconds for c in estimate.cells)


class _SlowFirstStepEnv:
    """An env whose first step burns 0.3 s of CPU (as robosuite's numba compile) and whose
    other steps cost nothing."""

    def __init__(self) -> None:
        import gymnasium as gym
        import numpy as np

        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.stepped = False

    def reset(self, seed: int | None = None) -> tuple[Any, dict[str, Any]]:
        return 0, {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if not self.stepped:
            self.stepped = True
            deadline = time.process_time() + 0.3
            while time.process_time() < deadline:
                pass
        return 0, 0.0, False, False, {}


def test_env_rate_leaves_out_a_simulators_first_step_compilation():
    from benchmark.cost import env_alone_rate

    # Timed with the first step, 300 steps would take >= 0.3 s: <= 1,000 steps/s.
    assert env_alone_rate(_SlowFirstStepEnv(), 300, seed=0) > 10_000


def test_the_skill_probe_times_a_few_batches_whatever_the_builds_floor_of_steps(monkeypatch):
    from algorithms.skills.config import resolve_skill_config
    from benchmark.artifacts import skill_training
    from benchmark.cost import probes

    trained = []

    def record(data_dir, config, out, **kwargs):
        trained.append(config)

    monkeypatch.setattr(skill_training, "train_skill_model", record)
    config = resolve_skill_config("reskill", {"min_iterations": 56_000})
    probes.probe_skill_training(config, obs_dim=4, act_dim=2)
    [probe] = trained
    assert probe.min_iterations is None and probe.epochs == 2  # not 56,000 steps of probe
