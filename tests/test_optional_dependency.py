"""A missing optional package (robosuite) is bad input: every command that would need it names
the package and its install line, exits 2 and writes nothing; `list` marks what it disables."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from benchmark.__main__ import main

REPO = Path(__file__).resolve().parent.parent
INSTALL = "pip install --no-deps robosuite==1.5.2"


@pytest.fixture
def without_robosuite(monkeypatch):
    """As if robosuite were not installed: `import robosuite` raises, find_spec finds nothing."""
    monkeypatch.setitem(sys.modules, "robosuite", None)


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize(
    "command",
    [
        ["dataset", "robosuite", "--episodes", "2", "--root", "{artifacts}"],
        ["skills", "robosuite", "--episodes", "2", "--root", "{artifacts}"],
        ["run", "suites/robosuite-short.yaml", "--dry-run", "--no-probe"],
        ["run", "suites/robosuite-short.yaml", "--workers", "1"],
    ],
    ids=["dataset", "skills", "dry-run", "run"],
)
def test_a_missing_optional_package_exits_2_naming_it_and_writes_nothing(
    command, tmp_path, capsys, without_robosuite
):
    artifacts, results = tmp_path / "artifacts", tmp_path / "results"
    artifacts.mkdir()
    results.mkdir()
    before = _listing(tmp_path)
    argv = [word.format(artifacts=artifacts) for word in command]
    if argv[0] == "run":
        argv[1] = str(REPO / argv[1])
        argv += ["--artifacts", str(artifacts), "--results", str(results / "suite")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"needs robosuite: {INSTALL}" in err and "Traceback" not in err
    assert _listing(tmp_path) == before, "nothing may be written (no .lock, no run folder)"


def test_list_marks_the_tasks_a_missing_package_disables(capsys, without_robosuite):
    assert main(["list", "tasks"]) == 0
    lines = capsys.readouterr().out.splitlines()
    lift = next(line for line in lines if line.startswith("task robosuite/Lift:"))
    assert lift.endswith(f"(needs robosuite: {INSTALL})")
    pendulum = next(line for line in lines if line.startswith("task gym/Pendulum-v1:"))
    assert "needs" not in pendulum
    assert main(["list", "tasks", "--json"]) == 0
    tasks = json.loads(capsys.readouterr().out)["tasks"]
    assert tasks["robosuite/Stack"]["unavailable"] == f"needs robosuite: {INSTALL}"
    assert tasks["gym/Pendulum-v1"]["unavailable"] is None


def test_an_installed_package_disables_nothing(capsys):
    assert main(["list", "tasks", "--json"]) == 0
    tasks = json.loads(capsys.readouterr().out)["tasks"]
    assert tasks["robosuite/Lift"]["unavailable"] is None
