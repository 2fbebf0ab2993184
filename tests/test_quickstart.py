"""The README's first command works: `suites/quickstart.yaml` runs the skill pipeline end to end
(a block dataset, two skill models, DSR, ReSkill, SPiRL and SAC on TableCleanup) and its report
builds. The default run checks a reduced copy (the suite file itself, shrunk with `--set`); the
whole suite as written is the slow test."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from benchmark.__main__ import main
from tests.helpers import run_folders

SUITE = Path(__file__).resolve().parent.parent / "suites" / "quickstart.yaml"
ALGORITHMS = ("dsr", "reskill", "spirl", "sac")

SHRINK = [
    "budget=400",
    "eval.interval=200",
    "eval.episodes=1",
    "algorithms.spirl.warmup_hl_steps=5",
    "algorithms.spirl.skills.overrides.dataset_episodes=12",
    "algorithms.spirl.skills.overrides.epochs=1",
    "algorithms.sac.learning_starts=100",
    *(
        f"algorithms.{name}.{key}"
        for name in ("dsr", "reskill")
        for key in (
            "hl_steps_per_epoch=10",
            "skills.overrides.dataset_episodes=12",
            "skills.overrides.epochs=1",
            "skills.overrides.flow_hidden=32",
        )
    ),
]


def _run_and_report(tmp_path: Path, set_values: list[str]) -> tuple[Path, Path]:
    results, artifacts, report = tmp_path / "results", tmp_path / "artifacts", tmp_path / "report"
    sets = [item for value in set_values for item in ("--set", value)]
    command = ["run", str(SUITE), "--results", str(results), "--artifacts", str(artifacts)]
    assert main([*command, "--workers", "1", *sets]) == 0
    assert main(["report", str(results), "--out", str(report)]) == 0
    return results, report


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


def test_quickstart_runs_the_skill_pipeline_and_its_report(tmp_path: Path) -> None:
    results, report = _run_and_report(tmp_path, SHRINK)
    built = {p.parent.parent.name for p in (tmp_path / "artifacts").glob("*/*/manifest.json")}
    assert {"datasets", "skills"} <= built  # the dataset and the skill models were built
    assert len(list((tmp_path / "artifacts" / "skills").glob("*/manifest.json"))) == 2
    _check(results, report, budget=400, interval=200)


@pytest.mark.slow
def test_quickstart_as_written(tmp_path: Path) -> None:
    results, report = _run_and_report(tmp_path, [])
    _check(results, report, budget=6000, interval=2000)
