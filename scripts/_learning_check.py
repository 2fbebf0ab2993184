"""What the learning-check scripts share: run a suite through the harness, print each run's
evaluation curve, and judge it: a run passes if the mean return of its last three evaluations
beats its step-0 return by `margin`."""

from __future__ import annotations

import csv
import sys
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmark.__main__ import main as benchmark_main  # noqa: E402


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
    for folder in sorted(p for p in results.iterdir() if p.is_dir()):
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
