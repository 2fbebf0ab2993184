"""A results folder is self-contained: it carries the skill models its runs used
(`<results>/skills/<hash>/`), git commits exactly its record (a run's `scratch/` is left out), and
a clone of it resumes the suite with a fresh artifact store, collecting and training nothing."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from algorithms.skills.model import WEIGHTS_FILE, SkillModel
from benchmark.__main__ import main
from benchmark.artifacts.carried import carried_copy
from benchmark.artifacts.plan import plan_artifacts
from benchmark.artifacts.store import MANIFEST, ArtifactStore, read_manifest, verify
from benchmark.cost import required_builds
from benchmark.files import file_sha256, write_json
from benchmark.plan import expand
from benchmark.resolved import ResolvedRun
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import validate_suite
from benchmark.store import LEGACY_CHECKPOINT, RunFolder
from tests.helpers import SMALL_SAC, TINY_HIERARCHICAL, run_folders

REPO = Path(__file__).resolve().parents[1]
COMMITTED = Path("reports") / "manipulation-short" / "results"
"""Where a results folder is committed (a report folder `.gitignore` keeps)."""
RECORD = ("config.yaml", "provenance.json", "evals.csv", "episodes.csv", "diagnostics.jsonl")
git_needed = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def portable_suite(seeds: list[int]) -> dict[str, Any]:
    """DSR (skill-based) and SAC on a ReSkill task, 120 steps; checkpoints kept at the end."""
    return {
        "name": "portable",
        "tasks": ["reskill/place_multigoal"],
        "algorithms": {"dsr": TINY_HIERARCHICAL, "sac": {**SMALL_SAC, "learning_starts": 60}},
        "seeds": seeds,
        "budget": 120,
        "eval": {"interval": 120, "episodes": 1},
        "checkpoint": {"interval": 50, "keep": True},
    }


def cells(seeds: list[int]) -> list[ResolvedRun]:
    return expand(validate_suite(portable_suite(seeds), "portable.yaml"))


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory, artifacts: Path) -> dict[str, Path]:
    """The suite (seed 0) run to its end: its results folder, artifact store (the session's:
    other tests build the same tiny model) and the skill model."""
    root = tmp_path_factory.mktemp("portable")
    suite = root / "suite.yaml"
    suite.write_text(json.dumps(portable_suite([0])))  # JSON is YAML
    results = root / "results"
    args = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "1"]
    assert main(["run", str(suite), *args]) == 0
    [model] = plan_artifacts(cells([0]), ArtifactStore(artifacts)).skill_models.values()
    return {"results": results, "artifacts": artifacts, "model": model.path}


def copy_of(results: Path, where: Path) -> Path:
    """A copy of a results folder (to edit without touching the module's one)."""
    shutil.copytree(results, where)
    return where


def git_ignored(results: Path, repo: Path, at: Path = COMMITTED) -> tuple[list[str], set[str]]:
    """A results folder placed at `at` in a new git repository with the project's .gitignore:
    its files and those git ignores (as `git check-ignore` says), relative to it."""
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    shutil.copyfile(REPO / ".gitignore", repo / ".gitignore")
    placed = repo / at
    shutil.copytree(results, placed)
    files = sorted(str(p.relative_to(placed)) for p in placed.rglob("*") if p.is_file())
    checked = subprocess.run(
        ["git", "check-ignore", "--no-index", "--stdin"],
        input="".join(f"{at / name}\n" for name in files),
        cwd=repo,
        capture_output=True,
        text=True,
    )
    assert checked.returncode in (0, 1), checked.stderr  # 1: nothing is ignored
    prefix = f"{at}/"
    return files, {line.removeprefix(prefix) for line in checked.stdout.splitlines()}


def test_a_finished_results_folder_carries_its_skill_model(finished):
    model, results = finished["model"], finished["results"]
    copy = carried_copy(results, model.name)
    assert copy == results / "skills" / model.name
    verify(copy)
    assert read_manifest(copy) == read_manifest(model)  # the whole artifact, nothing else
    assert {p.name for p in copy.iterdir()} == {*read_manifest(model), MANIFEST}
    assert not (results / "datasets").exists()
    assert [p.name for p in (results / "skills").iterdir()] == [model.name]  # no temp left


def test_provenance_records_the_skill_model_and_its_weight_digest(finished):
    model = finished["model"]
    sessions = {
        folder.name.split("-")[0]: json.loads(RunFolder(folder).provenance.read_text())["sessions"]
        for folder in run_folders(finished["results"])
    }
    [session] = sessions["dsr"]
    assert session["skill_model"] == {
        "hash": model.name,
        "weights": {WEIGHTS_FILE: file_sha256(model / WEIGHTS_FILE)},
    }
    assert "skill_model" not in sessions["sac"][0]


@git_needed
def test_git_commits_the_record_and_leaves_out_the_scratch(finished, tmp_path):
    files, ignored = git_ignored(finished["results"], tmp_path / "repo")
    runs = [f.name for f in run_folders(finished["results"])]
    assert len(runs) == 2
    for run in runs:  # the checkpoint and TensorBoard events are there, and ignored
        assert f"{run}/scratch/checkpoint.pt" in ignored
        assert any(name.startswith(f"{run}/scratch/tb/") for name in ignored)
        for name in (*RECORD, "done.json"):
            assert f"{run}/{name}" in files and f"{run}/{name}" not in ignored
    assert ignored == {name for name in files if "/scratch/" in name}
    model = finished["model"].name
    assert f"skills/{model}/{WEIGHTS_FILE}" in files and "suite.json" in files
    # the same outside the reports: a results folder is committable wherever git keeps it
    assert git_ignored(finished["results"], tmp_path / "other", Path("runs/portable")) == (
        files,
        ignored,
    )
    # the same folder anywhere else stays out of git: results/, or a report not kept
    outside = subprocess.run(
        ["git", "check-ignore", "--no-index", "results/portable/suite.json"],
        cwd=tmp_path / "repo",
        capture_output=True,
    )
    elsewhere = subprocess.run(
        ["git", "check-ignore", "--no-index", "reports/other/results/suite.json"],
        cwd=tmp_path / "repo",
        capture_output=True,
    )
    assert outside.returncode == 0 and elsewhere.returncode == 0


@git_needed
def test_a_clone_of_the_results_folder_resumes_with_a_fresh_store(
    finished, tmp_path, write_suite, monkeypatch, capsys
):
    files, ignored = git_ignored(finished["results"], tmp_path / "repo")
    clone = tmp_path / "clone" / "results"  # what a git clone holds: the files git keeps
    for name in files:
        if name not in ignored:
            (clone / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp_path / "repo" / COMMITTED / name, clone / name)
    fresh = tmp_path / "fresh-artifacts"
    model = finished["model"].name
    plan = plan_artifacts(cells([0, 1]), ArtifactStore(fresh))
    assert [a.kind for a in plan.missing()] == ["datasets", "skills"]  # without the folder
    assert plan.missing(clone) == [] and [m.hash for m in plan.importable(clone)] == [model]
    assert all(b.exists for b in required_builds(cells([0, 1]), ArtifactStore(fresh), clone))
    suite = write_suite(portable_suite([0, 1]))
    args = ["--results", str(clone), "--artifacts", str(fresh), "--workers", "1"]
    assert main(["run", str(suite), *args, "--dry-run", "--no-probe"]) == 0
    out = capsys.readouterr().out  # priced as free: the model imported, its dataset not needed
    assert "artifacts: 0 to build, 0 to reuse, 1 to import, 1 not needed" in out

    original_get = ArtifactStore.get_or_build

    def no_build(self: ArtifactStore, kind: str, key: Any, build: Any) -> Path:
        if kind in ("datasets", "skills"):
            raise AssertionError(f"built {kind}: the results folder carries what the cells need")
        return original_get(self, kind, key, build)  # the cost model's probe cache

    loaded: list[Path] = []
    original_load = SkillModel.load

    def logged_load(folder: Path | str, device: Any = "cpu") -> SkillModel:
        loaded.append(Path(folder))
        return original_load(folder, device)

    monkeypatch.setattr(ArtifactStore, "get_or_build", no_build)
    monkeypatch.setattr(SkillModel, "load", staticmethod(logged_load))
    assert main(["run", str(suite), *args]) == 0
    captured = capsys.readouterr()
    assert f"imported skills/{model}" in captured.out + captured.err, captured
    assert not (fresh / "datasets").exists()
    imported = fresh / "skills" / model
    assert read_manifest(imported) == read_manifest(finished["model"])
    assert loaded == [imported]  # seed 1's DSR cell; seed 0's cells were done
    for run in run_folders(clone):
        assert RunFolder(run).is_done() and not RunFolder(run).modified_files()
    # and `verify` reruns the cells with another fresh store: the model comes from the folder
    other = tmp_path / "verify-artifacts"
    verify = ["verify", str(clone), "--sample", "4", "--steps", "1", "--artifacts", str(other)]
    assert main(verify) == 0
    assert loaded[1:] == [other / "skills" / model] * 2 and not (other / "datasets").exists()


def test_a_corrupt_carried_copy_is_refused_not_used(finished, tmp_path, write_suite):
    results = copy_of(finished["results"], tmp_path / "results")
    copy = carried_copy(results, finished["model"].name)
    weights = copy / WEIGHTS_FILE
    data = bytearray(weights.read_bytes())
    data[-10] ^= 0xFF
    weights.write_bytes(bytes(data))
    fresh = tmp_path / "fresh-artifacts"
    suite = write_suite(portable_suite([0, 1]))
    args = ["--results", str(results), "--artifacts", str(fresh), "--workers", "1"]
    assert main(["run", str(suite), *args]) == 1  # the cell needing it failed
    [dsr] = [c for c in cells([1]) if c.algorithm == "dsr"]
    reason = json.loads(RunFolder(dsr.folder(results)).failed.read_text())["reason"]
    assert reason.startswith("CorruptArtifact") and str(copy) in reason and WEIGHTS_FILE in reason
    assert not (fresh / "skills" / copy.name / MANIFEST).exists()  # not imported, not built
    assert not (fresh / "datasets").exists()
    # with the model in the store, a corrupt copy beside it is refused as well
    other = tmp_path / "other" / dsr.folder_name
    result = run_cell(dsr, other, options=RunOptions(finished["artifacts"]))
    assert result.status == "done"  # another results folder: the copy there is a good one
    result = run_cell(dsr, dsr.folder(results), options=RunOptions(finished["artifacts"]))
    assert result.status == "failed" and str(copy) in result.reason


def test_a_cell_refuses_a_carried_copy_with_other_weights(finished, tmp_path):
    results = copy_of(finished["results"], tmp_path / "results")
    copy = carried_copy(results, finished["model"].name)
    (copy / WEIGHTS_FILE).write_bytes(b"other weights")  # verified, but another model
    manifest = read_manifest(copy)
    theirs = manifest[WEIGHTS_FILE] = file_sha256(copy / WEIGHTS_FILE)
    write_json(copy / MANIFEST, manifest)
    verify(copy)
    [dsr] = [c for c in cells([1]) if c.algorithm == "dsr"]
    result = run_cell(dsr, dsr.folder(results), options=RunOptions(finished["artifacts"]))
    ours = file_sha256(finished["model"] / WEIGHTS_FILE)
    assert result.status == "failed" and result.reason.startswith("DifferentSkillModel")
    assert ours in result.reason and theirs in result.reason and str(copy) in result.reason
    assert (copy / WEIGHTS_FILE).read_bytes() == b"other weights"  # left as it was
    assert not RunFolder(dsr.folder(results)).evals.exists()  # refused before it started


def test_a_store_with_the_skill_model_but_not_its_dataset_builds_nothing(finished, tmp_path):
    store = ArtifactStore(tmp_path / "artifacts")
    store.import_artifact("skills", finished["model"])
    assert plan_artifacts(cells([0]), store).missing() == []


def test_a_run_folder_of_the_older_layout_resumes_from_its_top_level_checkpoint(tmp_path):
    run = RunFolder(tmp_path / "run")
    run.save_checkpoint({"x": 1}, step=5)
    assert run.checkpoint == tmp_path / "run" / "scratch" / "checkpoint.pt"
    run.checkpoint.rename(run.path / LEGACY_CHECKPOINT)  # where older runs kept it
    assert run.checkpoint == run.path / LEGACY_CHECKPOINT and run.status() == "interrupted"
    assert run.load_checkpoint() == {"x": 1}
    run.save_checkpoint({"x": 2}, step=6)  # the next one goes to scratch/, the old one goes
    assert not (run.path / LEGACY_CHECKPOINT).exists() and run.load_checkpoint() == {"x": 2}


@git_needed
def test_a_chunk_stopped_at_its_limit_finishes_in_a_clone_building_nothing(
    finished, tmp_path, write_suite, monkeypatch
):
    import os
    import sys

    from benchmark.launchers.time_limit import TimeLimit
    from tests.helpers import episode_table, eval_table

    suite = write_suite(portable_suite([0]))
    chunk, first_store = tmp_path / "chunk", tmp_path / "first-store"
    asked = 0

    def stop_due_at_the_fourth_question(self: TimeLimit) -> bool:
        nonlocal asked  # asked before each cell and at each episode start
        asked += 1
        return asked >= 4

    with monkeypatch.context() as patch:
        patch.setattr(TimeLimit, "stop_due", stop_due_at_the_fourth_question)
        args = ["--results", str(chunk), "--artifacts", str(first_store), "--workers", "1"]
        assert main(["run", str(suite), *args, "--time-limit", "30m"]) == 0
    assert not all(RunFolder(run).is_done() for run in run_folders(chunk))  # stopped part way
    files, ignored = git_ignored(chunk, tmp_path / "repo")
    clone = tmp_path / "clone"  # what a commit of the folder carries: no scratch/, no store
    for name in files:
        if name not in ignored:
            (clone / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp_path / "repo" / COMMITTED / name, clone / name)
    shutil.rmtree(first_store)
    fresh = tmp_path / "fresh-store"
    command = [sys.executable, "-m", "benchmark", "run", str(suite), "--results", str(clone)]
    command += ["--artifacts", str(fresh), "--workers", "1"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "building" not in done.stderr and not (fresh / "datasets").exists()
    uninterrupted = {run.name: run for run in run_folders(finished["results"])}
    assert sorted(run.name for run in run_folders(clone)) == sorted(uninterrupted)
    for run in run_folders(clone):
        assert eval_table(run) == eval_table(uninterrupted[run.name])
        assert episode_table(run) == episode_table(uninterrupted[run.name])
