"""What the learning-check scripts share: their common options, their work folders, and running a
suite through the harness, printing each run's evaluation curve, and judging it: a run passes if
the mean return of its last three evaluations beats its step-0 return by `margin`."""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmark.__main__ import main as benchmark_main  # noqa: E402
from benchmark.artifacts.cli import parse_overrides  # noqa: E402


def add_common_arguments(
    parser: argparse.ArgumentParser,
    *,
    epochs_help: str,
    budget: int,
    budget_help: str,
    episodes: int = 4000,
) -> None:
    """The options of every learning check: skill data and epochs, budget, evaluation, seed, the
    pass margin and the work folders (the evaluation interval is added by each script)."""
    parser.add_argument("--episodes", type=int, default=episodes, help="demonstration episodes")
    parser.add_argument(
        "--epochs", type=int, default=None, help=f"{epochs_help} (default: the preset's)"
    )
    parser.add_argument("--budget", type=int, default=budget, help=budget_help)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--margin", type=float, default=1.0, help="required return gain")
    parser.add_argument("--workdir", type=Path, default=None, help="default: a temp folder")
    parser.add_argument("--artifacts", type=Path, default=None, help="default: <workdir>/artifacts")
    parser.add_argument(
        "--skill-set",
        dest="skill_set",
        action="append",
        default=[],
        metavar="K=V",
        help="more skill-config overrides (VALUE as YAML), e.g. validation_segments=2000 to reuse "
        "a model that scripts/skills_block_check.py built",
    )


def skill_overrides(args: argparse.Namespace, **overrides: Any) -> dict[str, Any]:
    """The skill-config overrides of a learning check: `overrides` (the script's own; None means
    the preset's value), then every `--skill-set` (its values are validated later, with the
    suite; a malformed item exits with code 2 and says which)."""
    own = {key: value for key, value in overrides.items() if value is not None}
    try:
        return {**own, **parse_overrides(args.skill_set, flag="--skill-set")}
    except ValueError as error:
        print(error, file=sys.stderr)
        raise SystemExit(2) from None


def work_folders(args: argparse.Namespace, prefix: str) -> tuple[Path, Path]:
    """(workdir, artifacts) from `--workdir` (default: a new temp folder named `prefix`...) and
    `--artifacts` (default: <workdir>/artifacts); the workdir is created."""
    workdir: Path = args.workdir or Path(tempfile.mkdtemp(prefix=prefix))
    workdir.mkdir(parents=True, exist_ok=True)
    return workdir, args.artifacts or workdir / "artifacts"


def run_folders(results: Path) -> list[Path]:
    """A results folder's run folders (those with a config.yaml: not `skills/`,
    `skill-progress/` or the suite history beside them), sorted by name."""
    return sorted(p for p in results.iterdir() if (p / "config.yaml").is_file())


def run_and_judge(
    suite: dict[str, Any], workdir: Path, artifacts: Path, margin: float, workers: int = 1
) -> int:
    """0 if every run of `suite` passes, 1 if one fails the rule, the harness's code if a run
    failed. Results go to `workdir`/results."""
    suite_path = workdir / "suite.yaml"
    suite_path.write_text(yaml.safe_dump(suite, sort_keys=False))
    results = workdir / "results"
    command = ["run", str(suite_path), "--results", str(results), "--artifacts", str(artifacts)]
    code = benchmark_main([*command, "--workers", str(workers)])
    if code != 0:
        print(f"a run failed (exit {code}); see {results}", file=sys.stderr)
        return code
    failures = 0
    for folder in run_folders(results):
        with (folder / "evals.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        print(f"\n{folder.name}")
        for row in rows:
            print(
                f"  step {int(row['step']):>8}  return {float(row['return']):7.2f}"
                f"  success {float(row['success']):.2f}  wall {float(row['wall_time']):7.0f} s"
            )
        start = float(rows[0]["return"])
        end = sum(float(row["return"]) for row in rows[-3:]) / len(rows[-3:])
        passed = end - start > margin
        failures += not passed
        print(f"  step-0 return {start:.2f}, last-3 mean {end:.2f}: {'PASS' if passed else 'FAIL'}")
    return 1 if failures else 0
