"""Validating a suite imports neither torch nor any simulator, so a bad suite is rejected at once.

`load_suite` reads the suite, the task registry's names, horizons and data families, and every
algorithm's config class, preset and per-task defaults; none of that needs torch (the built-in
algorithm classes are declared by "module:Class" and imported on first use, `algorithms.builtin`)
or a simulator (the ReSkill envs import mujoco when the first env is built, the MetaWorld names are
listed without MetaWorld). Checked in a fresh interpreter, since the test process has imported
them all. The time this saves: `benchmarks/bench_validation.py`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from algorithms.registry import ALGORITHMS, algorithm_names, get_algorithm

REPO = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "mujoco", "metaworld", "robosuite", "gymnasium.envs.mujoco")
"""Modules that validation must not import (gymnasium's MuJoCo envs: mujoco by another way)."""
SHIPPED = (
    "suites/manipulation-short.yaml",
    "suites/metaworld-short.yaml",
    "suites/robosuite-short.yaml",
    "suites/smoke.yaml",
)
BAD_SUITE = """\
name: bad
tasks: [reskill/table_cleanp, metaworld/reech-v3, reskill/pyramid_stack]
algorithms:
  sac: {batch_sise: 64}
  dsr: {refinement: sometimes}
  direct_refinement: {refinement: rnd}
seeds: 1
budget: 1000
eval: {interval: 500}
"""
"""Unknown tasks (with suggestions), an unknown key, a bad value and a preset's key."""


def _in_fresh_process(code: str) -> dict[str, Any]:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    result: dict[str, Any] = json.loads(done.stdout.splitlines()[-1])
    return result


def test_validation_imports_no_torch_and_no_simulator(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD_SUITE)
    result = _in_fresh_process(
        f"""
        import json, sys
        from benchmark.spec import SuiteError, load_suite

        for path in {list(SHIPPED)!r}:
            load_suite(path)
        try:
            load_suite({str(bad)!r})
        except SuiteError as error:
            problems = error.problems
        else:
            raise SystemExit("the bad suite was accepted")
        print(json.dumps({{
            "problems": problems,
            "imported": [m for m in {HEAVY!r} if m in sys.modules],
        }}))
        """
    )
    assert result["imported"] == []
    problems = {path: message for path, message in result["problems"]}
    assert "did you mean 'reskill/table_cleanup'" in problems["tasks[0]"]
    assert "did you mean 'metaworld/reach-v3'" in problems["tasks[1]"]
    assert problems["algorithms.sac.batch_sise"].startswith("unknown key; did you mean batch_size")
    assert "algorithms.dsr.refinement" in problems
    assert "use the base algorithm 'DSR' to vary it" in problems["algorithms.direct_refinement"]


def test_rejecting_commands_import_no_torch_and_no_simulator(tmp_path: Path) -> None:
    """`run`, `run --dry-run` and `check` up to where they reject their input (exit 2)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD_SUITE)
    result = _in_fresh_process(
        f"""
        import contextlib, io, json, sys
        from benchmark.__main__ import main

        codes = []
        for argv in (
            ["run", {str(bad)!r}],
            ["run", {str(bad)!r}, "--dry-run"],
            ["check", "sac", "--set", "batch_sise=64"],
            ["check", "dsr", "--task", "reskill/table_cleanp"],
        ):
            with contextlib.redirect_stderr(io.StringIO()):
                codes.append(main(argv))
        print(json.dumps({{
            "codes": codes,
            "imported": [m for m in {HEAVY!r} if m in sys.modules],
        }}))
        """
    )
    assert result == {"codes": [2, 2, 2, 2], "imported": []}


@pytest.mark.parametrize("name", algorithm_names())
def test_every_entry_is_its_class(name: str) -> None:
    """A declared entry's config class and needs_skills are its class's own (`entry.cls` checks
    them when it imports the class), and its class name is the class's."""
    entry = get_algorithm(name)
    cls = entry.cls
    assert entry.config_class is cls.config_class
    assert entry.needs_skills == cls.needs_skills
    assert entry.class_name == cls.__name__


def test_a_declaration_that_is_not_its_class_fails_when_imported() -> None:
    from algorithms.configs import SACConfig
    from algorithms.registry import AlgorithmEntry

    wrong = AlgorithmEntry("wrong", "algorithms.dsr:DSR", SACConfig, needs_skills=True)
    with pytest.raises(TypeError, match="declared with config class"):
        _ = wrong.cls
    assert "wrong" not in ALGORITHMS


def test_metaworld_names_are_metaworlds_own() -> None:
    from benchmark.tasks.metaworld_tasks import MT1_TASKS, metaworld_task_names

    assert list(MT1_TASKS) == metaworld_task_names()


def test_reskill_envs_import_mujoco_when_built() -> None:
    """The ReSkill envs' `mujoco` is the real module once an env is built (the stand-in hands out
    its attributes)."""
    import mujoco

    from benchmark.tasks import get_task
    from benchmark.tasks.reskill import envs, fetch

    env = get_task("reskill/table_cleanup").make_env()
    try:
        env.reset(seed=0)
        assert fetch.mujoco.mj_step is mujoco.mj_step
        assert envs.mujoco.mjtObj is mujoco.mjtObj
    finally:
        env.close()
