"""A new user's edge cases: broken plugins, bad suites, file modes, interrupts and pipes.

Each bad suite is a fixture that must exit 2 with a one-line reason per problem, no traceback,
and nothing written."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from algorithms.registry import ALGORITHMS, algorithm_names
from benchmark.__main__ import main
from benchmark.tasks import TASKS, task_names
from tests.helpers import small_suite

REPO = Path(__file__).resolve().parent.parent


# -- plugins that fail to import ----------------------------------------------------------------


def _dist(root: Path, name: str, entry_points: str, module: str, code: str) -> None:
    info = root / f"{name.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(entry_points))
    (root / f"{module}.py").write_text(textwrap.dedent(code))


@pytest.fixture
def plugins(tmp_path: Path) -> Path:
    """Two installed distributions: one whose algorithm and task plugins raise on import, one
    healthy task plugin (`plugtest/Pendulum-v1`)."""
    root = tmp_path / "site"
    _dist(
        root,
        "aaa-broken",
        """
        [benchmark.algorithms]
        brokenalgo = aaa_broken_plugin
        [benchmark.tasks]
        brokentasks = aaa_broken_plugin
        """,
        "aaa_broken_plugin",
        "import aaa_missing_dependency  # noqa\n",
    )
    _dist(
        root,
        "zzz-healthy",
        """
        [benchmark.tasks]
        healthy = zzz_healthy_plugin
        """,
        "zzz_healthy_plugin",
        """
        import dataclasses
        from benchmark.tasks import get_task, register_task

        register_task(dataclasses.replace(get_task("gym/Pendulum-v1"), name="plugtest/Pendulum-v1"))
        """,
    )
    return root


@pytest.fixture
def fresh_registries(plugins: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The in-process registries as if this process had just started with `plugins` installed
    (restored afterwards)."""
    algorithm_names(), task_names()  # built-ins in first, so that only plugins load again
    monkeypatch.syspath_prepend(str(plugins))
    for registry in (ALGORITHMS, TASKS):
        monkeypatch.setattr(registry, "_entries", dict(registry._entries))
        monkeypatch.setattr(registry, "_plugins_loaded", False)
        monkeypatch.setattr(registry, "plugin_failures", [])
    monkeypatch.delitem(sys.modules, "zzz_healthy_plugin", raising=False)
    return plugins


def _assert_names_broken_plugin(err: str) -> None:
    assert "plugin 'brokenalgo'" in err or "plugin 'brokentasks'" in err
    assert "aaa-broken 0.1" in err
    assert "ModuleNotFoundError: No module named 'aaa_missing_dependency'" in err
    assert "Traceback" not in err


def test_broken_plugin_is_named_and_the_others_still_load(fresh_registries, capsys):
    assert main(["list", "tasks", "--json"]) == 0
    captured = capsys.readouterr()
    listing = json.loads(captured.out)
    assert "plugtest/Pendulum-v1" in listing["tasks"], "the healthy plugin after it still loads"
    assert "gym/Pendulum-v1" in listing["tasks"]
    [failure] = listing["plugin_failures"]
    assert failure["name"] == "brokentasks" and failure["distribution"] == "aaa-broken 0.1"
    _assert_names_broken_plugin(captured.err)
    assert main(["list", "algorithms"]) == 0
    captured = capsys.readouterr()
    assert "algorithm sac:" in captured.out
    _assert_names_broken_plugin(captured.err)


@pytest.mark.parametrize("dry_run", [False, True])
def test_suite_using_a_broken_plugin_exits_2_naming_it(
    fresh_registries, write_suite, tmp_path, capsys, dry_run
):
    """The healthy plugin's task is known; the broken plugin's algorithm is reported with the
    plugin's failure, not blamed on a task."""
    path = write_suite(small_suite(tasks=["plugtest/Pendulum-v1"], algorithms={"brokenalgo": {}}))
    results = tmp_path / "results"
    argv = ["run", str(path), "--results", str(results)] + (["--dry-run"] if dry_run else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "algorithms.brokenalgo: unknown algorithm 'brokenalgo'" in err
    assert "the plugin 'brokenalgo'" in err and "failed to import" in err
    assert "tasks[0]" not in err, "the healthy plugin's task is known"
    _assert_names_broken_plugin(err)
    assert not results.exists()


def test_broken_plugin_in_a_fresh_process(plugins, tmp_path):
    """The real thing: a new interpreter with the broken distribution on its path."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugins), str(REPO)])}
    out = subprocess.run(
        [sys.executable, "-m", "benchmark", "list", "tasks"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert "task plugtest/Pendulum-v1" in out.stdout
    _assert_names_broken_plugin(out.stderr)


# -- bad suites: every problem, only real ones, blamed on what caused it --------------------------

_JAX = importlib.util.find_spec("jax") is not None
"""JAX installed (the optional `bench` extra): gymnasium then registers its phys2d ids too."""

BAD_SUITES: dict[str, tuple[object, list[str], list[str]]] = {
    # name: (file content, set values, expected lines (substrings))
    "schema_and_names": (
        small_suite(budget=1.5, tasks=["gym/Pendulum-v1", "nope/x"], algorithms={"sca": {}}),
        [],
        [
            "budget: Input should be a valid integer",
            "tasks[1]: unknown task 'nope/x'",
            "algorithms.sca: unknown algorithm 'sca'; did you mean 'sac'?",
        ],
    ),
    "negative_seed": (small_suite(seeds=[-1]), [], ["seeds[0]: Input should be greater than"]),
    "negative_seed_count": (
        small_suite(seeds=-1),
        [],
        ["seeds: a seed count must be positive (got -1)"],
    ),
    "empty_file": ("", [], ["the file is empty"]),
    "a_list": ("- 1\n- 2\n", [], ["expected a mapping of suite keys", "got a list"]),
    "yaml_syntax": ("tasks: [gym/Pendulum-v1\nseeds: 1\n", [], ["not valid YAML: line "]),
    "interval_over_budget": (
        small_suite(budget=100),
        [],
        ["eval.interval: 200 is larger than the budget (100)"],
    ),
    "name_escapes_results": (small_suite(name=".."), [], ["name: expected letters, digits"]),
    "set_value_blamed_on_set": (small_suite(), ["budget=abc"], ["--set budget=abc (applied to "]),
    "set_path_blamed_on_set": (small_suite(), ["budget.x=3"], ["--set budget.x=3 (applied"]),
    "unbuildable_suggestion": (
        small_suite(tasks=["gym/Pendulum-v0"]),
        [],
        # (where JAX is installed, gymnasium's 'gym/phys2d/Pendulum-v0' is suggested first)
        ["unknown task 'gym/Pendulum-v0'; did you mean ", "'gym/Pendulum-v1'"]
        if _JAX
        else ["unknown task 'gym/Pendulum-v0'; did you mean 'gym/Pendulum-v1'"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_SUITES))
def test_bad_suite_exits_2_with_no_traceback_and_writes_nothing(case, tmp_path, capsys):
    content, set_values, expected = BAD_SUITES[case]
    path = tmp_path / "suite.yaml"
    path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
    results = tmp_path / "results"
    argv = ["run", str(path), "--results", str(results)]
    for value in set_values:
        argv += ["--set", value]
    before = sorted(tmp_path.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    for line in expected:
        assert line in err, err
    assert "Traceback" not in err and "<unicode string>" not in err and "NoneType" not in err
    if not _JAX:
        assert "phys2d" not in err, "no suggestion that needs jax where it is not installed"
    assert "Value error" not in err and "(got dict)" not in err
    if set_values:
        assert f"{path}: budget" not in err, "a --set problem is not blamed on the file"
    assert sorted(tmp_path.rglob("*")) == before, "nothing written"


# -- files readable by others: atomic writes honour the umask -------------------------------------


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_writes_honour_the_umask(tmp_path, umask, mode):
    from benchmark.files import atomic_write_text, write_json
    from benchmark.resolved import ResolvedRun, RunEval
    from benchmark.store import RunFolder

    previous = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "index.html", "<html></html>")
        write_json(tmp_path / "suite.json", {"a": 1})
        run = RunFolder(tmp_path / "run")
        run.write_run(
            ResolvedRun(
                algorithm="sac",
                algorithm_config={},
                task="gym/Pendulum-v1",
                task_version="1",
                seed=0,
                budget=10,
                eval=RunEval(interval=10, episodes=1),
                checkpoint_interval=10,
                device="cpu",
                variant="base",
                variant_overrides={},
            )
        )
        run.write_evals([])
        written = ["index.html", "suite.json", "run/config.yaml", "run/evals.csv"]
        for name in written:
            assert (tmp_path / name).stat().st_mode & 0o777 == mode, name
    finally:
        os.umask(previous)


# -- packaging: version, licence, typing marker ----------------------------------------------------


def test_version_license_and_typing_markers(capsys):
    import tomllib

    from benchmark import __version__

    with pytest.raises(SystemExit) as exited:
        main(["--version"])
    assert exited.value.code == 0
    assert capsys.readouterr().out.strip() == f"skillbench {__version__}"
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert project["project"]["version"] == __version__
    assert project["project"]["license"] == {"text": "MIT"}
    assert (REPO / "LICENSE").read_text().startswith("MIT License")
    package_data = project["tool"]["setuptools"]["package-data"]
    for package in ("benchmark", "algorithms"):
        assert (REPO / package / "py.typed").exists()
        assert "py.typed" in package_data[package]


# -- interrupts and pipes -------------------------------------------------------------------------


def test_second_ctrl_c_exits_130_with_the_resume_hint(write_suite, tmp_path, capsys, monkeypatch):
    from benchmark.launchers import local

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # what the launchers raise on a second Ctrl-C

    monkeypatch.setattr(local, "launch", killed)
    path = write_suite(small_suite())
    assert main(["run", str(path), "--results", str(tmp_path / "results")]) == 130
    err = capsys.readouterr().err
    assert "run the same command again to resume" in err and "Traceback" not in err


def test_list_into_a_closed_pipe_exits_quietly(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "benchmark", "list", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert process.stdout is not None and process.stderr is not None
    process.stdout.read(10)  # `| head -c 10`
    process.stdout.close()
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err
