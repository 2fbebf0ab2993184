"""The command line: help, list, and the README's worked example of an external algorithm."""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmark.__main__ import main

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("command", [["--help"], ["run", "--help"], ["list", "--help"]])
def test_help(command, capsys):
    with pytest.raises(SystemExit) as exited:
        main(command)
    assert exited.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_list_shows_algorithm_configs_and_task_metadata(capsys):
    assert main(["list", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    sac = listing["algorithms"]["sac"]["config"]
    assert sac["gamma"]["default"] == 0.99 and sac["gamma"]["doc"]
    assert all(field["doc"] for field in sac.values()), "every config field documents itself"
    assert listing["tasks"]["gym/Pendulum-v1"]["horizon"] == 200
    assert listing["tasks"]["metaworld/reach-v3"]["score"]["kind"] == "success"
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    assert "algorithm sac:" in text and "batch_size: int = 256" in text
    assert "task metaworld/reach-v3: horizon 500" in text


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict | list):
        for item in value.values() if isinstance(value, dict) else value:
            yield from _strings(item)


def test_list_gives_one_line_per_paragraph_and_the_values_a_literal_allows(capsys):
    assert main(["list", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    cleanup = listing["tasks"]["reskill/table_cleanup"]["description"]
    assert "and lift the gripper away" in cleanup, cleanup
    for text in _strings(listing):  # docstrings' hard breaks and indentation are joined
        for paragraph in text.split("\n\n"):
            assert "\n" not in paragraph and "  " not in paragraph, repr(text)
    refinement = listing["algorithms"]["dsr"]["config"]["refinement"]
    assert refinement["type"] == "Literal['rnd', 'direct', 'decoder', 'none']"
    assert listing["algorithms"]["sac"]["config"]["hidden_sizes"]["type"] == "tuple[int, ...]"
    assert main(["list", "algorithms"]) == 0
    text = capsys.readouterr().out
    assert "    refinement: Literal['rnd', 'direct', 'decoder', 'none'] = 'rnd'" in text


def test_the_readme_names_one_fast_test_file_to_check_an_install():
    readme = (REPO / "README.md").read_text()
    [quick] = re.findall(r"`python -m pytest (tests/[\w/]+\.py) -q`", readme)
    assert (REPO / quick).is_file(), quick


def test_the_docs_call_the_comparison_in_progress_and_name_no_missing_folder():
    for name in ("README.md", "suites/quickstart.yaml"):
        text = (REPO / name).read_text()
        assert "first published comparison" not in text, name
        assert "reports/examples/" not in text, name  # there is none
        assert "reports/manipulation-short/results/" in text, name


def test_workers_must_be_positive(tmp_path, capsys):
    assert main(["run", "suites/smoke.yaml", "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err


def test_external_algorithm_from_entry_point_runs_from_a_suite(tmp_path):
    """The README's "Adding an algorithm" example, installed by `pip install -e examples/hillclimb`
    (the README's test command does), found through the `benchmark.algorithms` entry point."""
    names = [ep.name for ep in importlib.metadata.entry_points(group="benchmark.algorithms")]
    assert "hillclimb" in names, "install the example first: pip install -e examples/hillclimb"
    results = tmp_path / "results"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "benchmark",
            "run",
            str(REPO / "examples/hillclimb/suite.yaml"),
            "--results",
            str(results),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert out.returncode == 0, out.stderr
    [folder] = [p for p in results.iterdir() if p.is_dir()]
    assert folder.name.startswith("hillclimb-gym_Pendulum-v1-s0-")
    assert (folder / "done.json").exists()
    assert len((folder / "evals.csv").read_text().splitlines()) == 1 + 3  # steps 0, 1000, 2000


def test_every_shipped_suite_validates_and_lists_its_cells(capsys, tmp_path):
    """Each suite under suites/ expands with --dry-run (nothing runs, nothing is written; no cost
    probes here: `--no-probe` with an empty artifact store)."""
    suites = sorted(Path("suites").glob("*.yaml"))
    assert {p.stem for p in suites} >= {"smoke", "manipulation", "ablation_dsr", "quickstart"}
    for path in suites:
        command = ["run", str(path), "--dry-run", "--no-probe", "--artifacts", str(tmp_path)]
        assert main(command) == 0, path
        assert "cells; results would go to" in capsys.readouterr().out
