"""The README's first command works and shows learning: `suites/quickstart.yaml`, run with
`--skills-from` the comparison's results folder, takes the committed reference-scale skill model
(collecting and training nothing), runs NoRefinement, ReSkill, DSR and a small SAC on TableCleanup,
and its report builds. The default run checks two reduced copies (the suite file itself, changed
with `--set` and `--algorithms`): the pipeline at a tiny budget, and NoRefinement's training
return rising above its start within 20,000 env steps. The whole suite as written is the slow
test."""

from __future__ import annotations

import csv
import statistics
from pathlib import Path

import pytest

from benchmark.__main__ import main
from tests.helpers import run_folders

REPO = Path(__file__).resolve().parent.parent
SUITE = REPO / "suites" / "quickstart.yaml"
COMPARISON = REPO / "reports" / "manipulation-short" / "results"
ALGORITHMS = ("no_refinement", "reskill", "dsr", "sac")

SHRINK = ["budget=400", "eval.interval=200", "eval.episodes=1"]
SHRINK += ["algorithms.sac.learning_starts=100"]
SHRINK += [f"algorithms.{name}.hl_steps_per_epoch=10" for name in ALGORITHMS[:3]]


def _run(tmp_path: Path, *extra: str) -> Path:
    results, artifacts = tmp_path / "results", tmp_path / "artifacts"
    command = ["run", str(SUITE), "--results", str(results), "--artifacts", str(artifacts)]
    assert main([*command, "--skills-from", str(COMPARISON), "--workers", "1", *extra]) == 0
    return results


def _sets(values: list[str]) -> list[str]:
    return [item for value in values for item in ("--set", value)]


def _check(results: Path, report: Path, budget: int, interval: int) -> None:
    folders = {p.name.split("-")[0]: p for p in run_folders(results)}
    assert sorted(folders) == sorted(ALGORITHMS)
    for name, folder in folders.items():
        with (folder / "evals.csv").open() as handle:
            steps = [int(row["step"]) for row in csv.DictReader(handle)]
        assert steps == list(range(0, budget + 1, interval)), name
        assert (folder / "episodes.csv").exists(), name
    page = (report / "index.html").read_text()
    assert all(name in page for name in ALGORITHMS)
    assert (report / "tables").is_dir() and any((report / "figures").iterdir())


def _training_returns(folder: Path) -> list[tuple[int, float]]:
    with (folder / "episodes.csv").open() as handle:
        return [(int(row["step"]), float(row["return"])) for row in csv.DictReader(handle)]


def test_quickstart_reuses_the_comparisons_model_and_reports(tmp_path: Path) -> None:
    results = _run(tmp_path, *_sets(SHRINK))
    assert not (tmp_path / "artifacts" / "datasets").exists()  # nothing collected
    [model] = [p for p in (tmp_path / "artifacts" / "skills").iterdir() if p.is_dir()]
    assert (COMPARISON / "skills" / model.name / "manifest.json").exists()  # the committed one
    report = tmp_path / "report"
    assert main(["report", str(results), "--out", str(report)]) == 0
    _check(results, report, budget=400, interval=200)


def test_quickstart_no_refinement_learns_within_20k_env_steps(tmp_path: Path) -> None:
    sets = _sets(["budget=20000", "eval.interval=20000", "eval.episodes=1"])
    [folder] = run_folders(_run(tmp_path, "--algorithms", "no_refinement", *sets))
    episodes = _training_returns(folder)
    start = statistics.mean(r for step, r in episodes if step <= 5000)
    end = statistics.mean(r for step, r in episodes if step > 15000)
    assert end > start + 1.0, (start, end)  # seed 0 on AVX2-AuthenticAMD: 1.65 -> 3.87


@pytest.mark.slow
def test_quickstart_as_written(tmp_path: Path) -> None:
    results = _run(tmp_path)
    report = tmp_path / "report"
    assert main(["report", str(results), "--out", str(report)]) == 0
    _check(results, report, budget=30000, interval=5000)
