"""Is the dry-run's wall-time estimate right? Predict, then run, a few small suites and compare.

    python scripts/estimate_check.py --artifacts STORE [--out FILE.json] [--workers N]

For each check suite (the smoke suite, one hierarchical cell and one SAC cell of a few thousand env
steps on a ReSkill task) this estimates the wall time exactly as `benchmark run --dry-run` does
(probes included, into a fresh probe cache), then times `python -m benchmark run` of the same suite
in a subprocess, as a user would start it, and prints predicted, measured and measured / predicted
(issue target: within ±30%). STORE must hold the skill model the hierarchical cell uses (the
`reskill` preset on the blocks data with `validation_segments: 2000`, as the short comparison suite
builds it), so that the check times a cell, not a skill build; its datasets/ and skills/ are linked
into a scratch store whose cost/ (the probe cache) starts empty.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.artifacts import ArtifactStore
from benchmark.cost import estimate_suite
from benchmark.plan import expand
from benchmark.spec import load_suite

ROOT = Path(__file__).resolve().parent.parent
RESKILL_SKILLS = {"preset": "reskill", "overrides": {"validation_segments": 2000}}


def check_suites() -> dict[str, dict[str, Any]]:
    """The suites to check, by name: raw suite mappings."""
    smoke = yaml.safe_load((ROOT / "suites" / "smoke.yaml").read_text())
    one_cell = {
        "tasks": ["reskill/slippery_push"],
        "seeds": [0],
        "budget": 5000,
        "eval": {"interval": 2500, "episodes": 5},
    }
    return {
        "smoke": smoke,
        "dsr-cell": {"name": "dsr-cell", "algorithms": {"dsr": {"skills": RESKILL_SKILLS}}}
        | one_cell,
        "sac-cell": {"name": "sac-cell", "algorithms": {"sac": {}}} | one_cell,
    }


def scratch_store(root: Path, artifacts: Path) -> Path:
    """A store that shares `artifacts`' datasets and skill models but has its own probe cache."""
    store = root / "store"
    store.mkdir()
    for kind in ("datasets", "skills"):
        if (artifacts / kind).is_dir():
            (store / kind).symlink_to((artifacts / kind).resolve())
    return store


def check(name: str, raw: dict[str, Any], root: Path, store: Path, workers: int) -> dict[str, Any]:
    """Estimate, then run and time, one suite.

    Returns:
        name, predicted and measured wall seconds, their ratio, and the estimate's builds count.
    """
    suite_file = root / f"{name}.yaml"
    suite_file.write_text(yaml.safe_dump(raw))
    results = root / "results" / name
    cells = expand(load_suite(suite_file))
    estimate = estimate_suite(cells, results, ArtifactStore(store), workers=workers)
    predicted = estimate.wall_seconds()
    command = [sys.executable, "-m", "benchmark", "run", str(suite_file), "--results", str(results)]
    command += ["--artifacts", str(store), "--workers", str(workers)]
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    measured = time.perf_counter() - start
    return {
        "suite": name,
        "cells": len(cells),
        "builds": len(estimate.builds),
        "predicted_s": round(predicted, 1),
        "measured_s": round(measured, 1),
        "measured_over_predicted": round(measured / predicted, 3),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--artifacts", type=Path, required=True)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", nargs="*", default=None, help="check only these suites")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        store = scratch_store(root, args.artifacts)
        for name, raw in check_suites().items():
            if args.only and name not in args.only:
                continue
            row = check(name, raw, root, store, args.workers)
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
