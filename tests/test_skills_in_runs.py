"""A run of an algorithm that needs skills gets the trained skill model of its task's data family:
a launch builds it into the artifact store (dataset, then skills) before its cells, once, and the
cells (and later runs) load it; `run_cell` on its own builds it if it is missing."""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import torch
from pydantic import Field
from rich.console import Console

from algorithms.base import AlgorithmConfig, TrainContext
from algorithms.registry import ALGORITHMS, register_algorithm
from algorithms.skills.config import SkillSelection
from algorithms.skills.model import SkillModel
from benchmark.__main__ import main
from benchmark.artifacts.plan import plan_artifacts
from benchmark.artifacts.store import ArtifactStore
from benchmark.launchers import builds as builds_module
from benchmark.launchers.builds import artifact_chains, build_artifacts
from benchmark.launchers.display import Display
from benchmark.launchers.local import launch
from benchmark.plan import expand
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import SuiteError, validate_suite
from tests.helpers import TINY_HIERARCHICAL, TINY_RESKILL_SKILLS, RandomActingAlgorithm

TINY_SKILLS = {
    "dataset_episodes": 12,
    "epochs": 1,
    "batch_size": 16,
    "flow_hidden": 32,
    "validation_segments": 50,
}


class SkillUserConfig(AlgorithmConfig):
    skills: SkillSelection = Field(
        default_factory=lambda: SkillSelection(preset="reskill", overrides=TINY_SKILLS)
    )
    """The skill model to use (a tiny one: this is a wiring test)."""


if "test_skill_user" not in ALGORITHMS:

    @register_algorithm("test_skill_user")
    class SkillUser(RandomActingAlgorithm):
        """Acts at random once it has checked that the harness handed over a SkillModel."""

        config_class = SkillUserConfig
        needs_skills = True

        def train(self, ctx: TrainContext) -> None:
            assert isinstance(self.skills, SkillModel), "the harness must pass the skill model"
            super().train(ctx)


def suite(task: str = "reskill/place_multigoal") -> dict[str, Any]:
    return {
        "name": "skills-wiring",
        "tasks": [task],
        "algorithms": {"test_skill_user": {}},
        "seeds": [0],
        "budget": 100,
        "eval": {"interval": 100, "episodes": 1},
    }


def test_run_builds_and_reuses_the_skill_model(write_suite, tmp_path):
    artifacts = tmp_path / "artifacts"
    args = ["--artifacts", str(artifacts), "--workers", "1"]
    path = write_suite(suite())
    assert main(["run", str(path), "--results", str(tmp_path / "a"), *args]) == 0
    [skills] = [
        p for p in (artifacts / "skills").iterdir() if p.is_dir() and not p.name.startswith(".")
    ]
    assert (skills / "manifest.json").exists()
    before = skills.stat().st_mtime_ns
    other = write_suite({**suite(), "seeds": [1]}, "other.yaml")
    assert main(["run", str(other), "--results", str(tmp_path / "b"), *args]) == 0
    assert skills.stat().st_mtime_ns == before  # a cache hit, not a rebuild


def test_builds_only_trains_and_carries_the_model_and_starts_no_cell(write_suite, tmp_path, capsys):
    artifacts, results = tmp_path / "artifacts", tmp_path / "results"
    path = write_suite({**suite(), "seeds": [0, 1]})
    args = ["run", str(path), "--results", str(results), "--artifacts", str(artifacts)]
    assert main([*args, "--workers", "1", "--builds-only"]) == 0
    out = capsys.readouterr().out
    assert "0/2 cells done (0 were done already), 0 failed, 0 interrupted, 2 not started" in out
    assert "--builds-only: no cell started" in out
    [model] = [p for p in (artifacts / "skills").iterdir() if p.is_dir() and p.name[0] != "."]
    assert (model / "manifest.json").exists()
    assert (results / "skills" / model.name / "manifest.json").exists()  # carried
    assert not [p for p in results.iterdir() if p.name.startswith("test_skill_user")]  # no run
    built = model.stat().st_mtime_ns
    assert main([*args, "--workers", "1"]) == 0  # the cells, on the model already built
    assert "2/2 cells done (0 were done already)" in capsys.readouterr().out
    assert model.stat().st_mtime_ns == built


def test_skills_from_reuses_another_results_folders_model_and_builds_nothing(
    write_suite, tmp_path, capsys
):
    first = ["--artifacts", str(tmp_path / "first-store"), "--workers", "1"]
    path = write_suite(suite())
    assert main(["run", str(path), "--results", str(tmp_path / "first"), *first]) == 0
    [carried] = (tmp_path / "first" / "skills").iterdir()
    other = write_suite({**suite(), "name": "other", "seeds": [1]}, "other.yaml")
    store, results = tmp_path / "second-store", tmp_path / "second"
    second = ["--artifacts", str(store), "--workers", "1", "--results", str(results)]
    assert main(["run", str(other), *second, "--skills-from", str(tmp_path / "first")]) == 0
    assert "imported" in capsys.readouterr().err
    assert not (store / "datasets").exists()  # nothing collected, nothing trained
    model = store / "skills" / carried.name
    assert (model / "skill_model.pt").read_bytes() == (carried / "skill_model.pt").read_bytes()
    assert (results / "skills" / carried.name / "manifest.json").exists()  # carried on


def test_skills_from_a_missing_folder_is_refused_writing_nothing(write_suite, tmp_path, capsys):
    args = ["run", str(write_suite(suite())), "--results", str(tmp_path / "r")]
    args += ["--artifacts", str(tmp_path / "a"), "--skills-from", str(tmp_path / "nowhere")]
    assert main(args) == 2
    assert f"--skills-from: {tmp_path / 'nowhere'} is not a folder" in capsys.readouterr().err
    assert not (tmp_path / "r").exists() and not (tmp_path / "a").exists()


def test_builds_only_is_refused_with_the_ray_launcher(write_suite, tmp_path, capsys):
    args = ["run", str(write_suite(suite())), "--results", str(tmp_path / "r")]
    assert main([*args, "--builds-only", "--launcher", "ray"]) == 2
    assert "--builds-only: only the local launcher" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_skill_algorithm_on_a_task_without_data_family_is_refused():
    try:
        validate_suite(suite("gym/Pendulum-v1"), "s.yaml")
    except SuiteError as error:
        [(path, message)] = error.problems
        assert path == "tasks[0]" and "no demonstration-data family" in message
    else:
        raise AssertionError("a skill-based algorithm on gym/Pendulum-v1 validated")


class _LoggedDisplay(Display):
    """A display that logs its plain lines (and each built skill model's folder mtime)."""

    def __init__(self, total: int, log: list[str], store: Path) -> None:
        super().__init__(total, Console(file=io.StringIO()))
        self.log, self.store, self.built_mtimes = log, store, {}

    def _plain(self, line: str) -> None:
        self.log.append(line)

    def build_finished(self, name: str, status: str, detail: str) -> None:
        self.built_mtimes[name] = (self.store / name).stat().st_mtime_ns
        super().build_finished(name, status, detail)


def test_a_launch_builds_a_shared_skill_model_once_before_any_cell(tmp_path, monkeypatch):
    artifacts = tmp_path / "artifacts"
    log: list[str] = []
    original = ArtifactStore.get_or_build

    def logged(self: ArtifactStore, kind: str, key: Any, build: Any) -> Path:
        def logged_build(tmp: Path) -> None:
            log.append(f"BUILD {kind} on {torch.get_num_threads()} thread(s)")
            build(tmp)

        return original(self, kind, key, logged_build)

    monkeypatch.setattr(ArtifactStore, "get_or_build", logged)
    cells = expand(validate_suite({**suite(), "seeds": [0, 1]}, "s.yaml"))
    display = _LoggedDisplay(len(cells), log, artifacts)
    summary = launch(cells, tmp_path / "r", 1, RunOptions(artifacts=artifacts), display)
    assert summary.count("done") == 2
    plan = plan_artifacts(cells, ArtifactStore(artifacts))
    dataset, model = plan.artifacts  # one dataset, one skill model, both for the two cells
    assert [len(plan.users[a.path]) for a in plan.artifacts] == [2, 2]
    steps = [line if line.startswith("BUILD") else " ".join(line.split()[:2]) for line in log]
    names = [c.folder_name for c in cells]
    assert steps == [
        f"building {dataset.kind}/{dataset.hash}",
        "BUILD datasets on 1 thread(s)",
        f"built {dataset.kind}/{dataset.hash}",
        f"building {model.kind}/{model.hash}",
        "BUILD skills on 1 thread(s)",
        f"built {model.kind}/{model.hash}",
        f"started {names[0]}",
        f"done {names[0]}",
        f"started {names[1]}",
        f"done {names[1]}",
    ]
    name = f"{model.kind}/{model.hash}"
    assert (artifacts / name).stat().st_mtime_ns == display.built_mtimes[name]  # only loaded


def test_a_launched_cell_only_loads_its_skill_model_and_run_cell_alone_builds_it(tmp_path):
    artifacts = tmp_path / "artifacts"
    [cell] = expand(validate_suite(suite(), "s.yaml"))
    launched = RunOptions(artifacts=artifacts, build_artifacts=False)
    result = run_cell(cell, tmp_path / "a" / cell.folder_name, options=launched)
    assert result.status == "failed" and "is missing: a launch builds it" in result.reason
    assert not (artifacts / "skills").exists()
    result = run_cell(
        cell, tmp_path / "b" / cell.folder_name, options=RunOptions(artifacts=artifacts)
    )
    assert result.status == "done"
    assert plan_artifacts([cell], ArtifactStore(artifacts)).missing() == []  # built there


def test_two_workers_build_each_chain_once_into_the_same_bytes_as_one_worker(tmp_path):
    # two data families: two chains (a dataset, then the skill model on it), one per worker
    two_families = {
        **suite(),
        "tasks": ["reskill/place_multigoal", "reskill/hook"],
        "algorithms": {"dsr": TINY_HIERARCHICAL},
    }
    cells = expand(validate_suite(two_families, "s.yaml"))
    chains = artifact_chains(plan_artifacts(cells, ArtifactStore(tmp_path / "plan")).missing())
    assert [[a.kind for a in chain] for chain in chains] == [["datasets", "skills"]] * 2
    manifests, logs = {}, {}
    for workers in (1, 2):
        root = tmp_path / f"workers-{workers}"
        log: list[str] = []
        build_artifacts(cells, ArtifactStore(root), _LoggedDisplay(2, log, root), workers)
        manifests[workers] = {
            str(p.relative_to(root)): p.read_text() for p in sorted(root.rglob("manifest.json"))
        }
        logs[workers] = [" ".join(line.split()[:2]) for line in log]
    assert len(manifests[1]) == 4 and manifests[2] == manifests[1]
    for chain in chains:
        dataset, model = (f"{a.kind}/{a.hash}" for a in chain)
        for log in logs.values():
            assert log.count(f"built {dataset}") == log.count(f"built {model}") == 1
            assert log.index(f"built {dataset}") < log.index(f"building {model}")


def test_a_lone_chains_dataset_collected_by_two_workers_has_the_same_bytes(tmp_path):
    cells = expand(validate_suite({**suite(), "algorithms": {"dsr": TINY_HIERARCHICAL}}, "s.yaml"))
    manifests = []
    for workers in (1, 2):
        root = tmp_path / f"workers-{workers}"
        build_artifacts(cells, ArtifactStore(root), _LoggedDisplay(1, [], root), workers)
        manifests.append(
            {str(p.relative_to(root)): p.read_text() for p in sorted(root.rglob("manifest.json"))}
        )
    assert len(manifests[0]) == 2 and manifests[1] == manifests[0]


def test_a_launchs_builds_report_how_far_they_are_in_their_own_units(tmp_path, monkeypatch):
    """A dataset's collection reports episodes after each chunk, a skill model's training epochs
    after each epoch ('N of M', and the time left once there is a rate), the last one left to
    'built' (here every event: the period set to 0)."""
    monkeypatch.setattr(builds_module, "BUILD_PROGRESS_PERIOD_S", 0.0)
    three_epochs = {**TINY_RESKILL_SKILLS, "epochs": 3}
    dsr = {**TINY_HIERARCHICAL, "skills": {"preset": "reskill", "overrides": three_epochs}}
    cells = expand(validate_suite({**suite(), "algorithms": {"dsr": dsr}}, "s.yaml"))
    store = ArtifactStore(tmp_path)
    [[dataset, model]] = artifact_chains(plan_artifacts(cells, store).missing())
    log: list[str] = []
    build_artifacts(cells, store, _LoggedDisplay(1, log, tmp_path), workers=1)

    def details(name: str) -> list[str]:
        return [line.split(": ", 1)[1] for line in log if line.startswith(f"building {name}:")]

    n = dataset.episodes
    assert details(f"datasets/{dataset.hash}")[0] == f"{n // 4} of {n} episodes"  # 4 chunks
    assert len(details(f"datasets/{dataset.hash}")) == 3
    assert re.fullmatch(
        rf"{3 * n // 4} of {n} episodes, ~.+ left", details(f"datasets/{dataset.hash}")[-1]
    )
    assert details(f"skills/{model.hash}")[0] == "1 of 3 epochs"
    assert re.fullmatch(r"2 of 3 epochs, ~.+ left", details(f"skills/{model.hash}")[1])
    assert len(details(f"skills/{model.hash}")) == 2
