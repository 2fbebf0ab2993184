"""The command line: help, list, the README's worked example of an external algorithm, and the
manual itself (README.md and docs/): its links resolve and its command synopsis is complete."""

from __future__ import annotations

import argparse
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
DOC_PAGES = sorted((REPO / "docs").rglob("*.md"))
"""The manual's pages beside the README."""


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
    for page in DOC_PAGES:
        text = page.read_text()
        assert "first published comparison" not in text, page
        assert "reports/examples/" not in text, page


def _slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _prose(text: str) -> list[str]:
    """The lines of a Markdown file outside its fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            lines.append(line)
    return lines


def _anchors(page: Path) -> set[str]:
    return {_slug(line.lstrip("#")) for line in _prose(page.read_text()) if line.startswith("#")}


def test_every_link_of_the_readme_and_the_docs_resolves():
    """Each relative Markdown link of README.md and docs/ names a file or folder that exists (and
    a heading of it, after `#`), and each `docs/<page>.md` named in their text exists."""
    broken = []
    for page in [REPO / "README.md", *DOC_PAGES]:
        prose = "\n".join(_prose(page.read_text()))
        for target in re.findall(r"\]\(([^)\s]+)\)", prose):
            if re.match(r"[a-z]+:", target):
                continue  # a web address
            path, _, anchor = target.partition("#")
            resolved = (page.parent / path).resolve() if path else page
            if not resolved.exists():
                broken.append(f"{page.relative_to(REPO)}: {target}")
            elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
                broken.append(f"{page.relative_to(REPO)}: {target} (no such heading)")
        for named in re.findall(r"(?<![\w./-])docs/[\w./-]*\w\.md", prose):
            if not (REPO / named).is_file():
                broken.append(f"{page.relative_to(REPO)}: {named}")
    assert not broken, broken


def test_the_readme_links_every_docs_page():
    readme = (REPO / "README.md").read_text()
    linked = {(REPO / target).resolve() for target in re.findall(r"\]\((docs/[^)#\s]+)", readme)}
    assert [p for p in DOC_PAGES if p.resolve() not in linked] == []


def test_the_command_synopsis_names_every_option_of_every_command():
    """docs/commands.md's synopsis lists each command with exactly the options its parser takes."""
    from benchmark.__main__ import _parser

    [commands] = [a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)]
    text = (REPO / "docs" / "commands.md").read_text()
    synopsis = text.split("```bash\n", 1)[1].split("```", 1)[0]
    listed = {}
    for line in synopsis.splitlines():
        name = line.split()[3]  # python -m benchmark NAME ...
        listed[name] = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", line))
    taken = {
        name: {o for a in sub._actions for o in a.option_strings if o.startswith("--")} - {"--help"}
        for name, sub in commands.choices.items()
    }
    assert listed == taken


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
