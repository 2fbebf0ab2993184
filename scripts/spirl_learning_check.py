"""SPiRL learning check: does SPiRL improve on the block family's data-collection task?

Runs `spirl` on reskill/place_multigoal through the normal harness (`python -m benchmark run`) with
a reduced skill stage and budget, sized for about 30 minutes on 2 CPU cores (measured pieces: an
env step ~0.8 ms, a decoder call ~0.1 ms, a high-level update at batch 256 ~12 ms, so ~2 ms per env
step at one update per H = 10 steps; an estimate: the skill stage is not timed), then prints the
evaluation curve and passes if the mean return of the last three evaluations beats step 0's by
`--margin`.

    python scripts/spirl_learning_check.py          # the check: an estimated ~30 min on 2 cores
    python scripts/spirl_learning_check.py --episodes 12 --epochs 1 --budget 300 --margin -1
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmark.__main__ import main as benchmark_main  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4000, help="demonstration episodes")
    parser.add_argument("--epochs", type=int, default=20, help="skill-model epochs")
    parser.add_argument("--budget", type=int, default=150_000, help="env steps of SPiRL")
    parser.add_argument("--eval-interval", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--margin", type=float, default=1.0, help="required return gain")
    parser.add_argument("--workdir", type=Path, default=None, help="default: a temp folder")
    parser.add_argument("--artifacts", type=Path, default=None, help="default: <workdir>/artifacts")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="spirl_check_"))
    workdir.mkdir(parents=True, exist_ok=True)
    artifacts = args.artifacts or workdir / "artifacts"
    suite = {
        "name": "spirl-learning-check",
        "tasks": ["reskill/place_multigoal"],
        "algorithms": {
            "spirl": {
                "skills": {
                    "preset": "spirl",
                    "overrides": {"dataset_episodes": args.episodes, "epochs": args.epochs},
                },
                "warmup_steps": min(5000, args.budget // 10),
            }
        },
        "seeds": [args.seed],
        "budget": args.budget,
        "eval": {"interval": args.eval_interval, "episodes": args.eval_episodes},
    }
    suite_path = workdir / "suite.yaml"
    suite_path.write_text(yaml.safe_dump(suite))
    results = workdir / "results"
    code = benchmark_main(
        ["run", str(suite_path), "--results", str(results), "--artifacts", str(artifacts)]
    )
    if code != 0:
        print(f"the run failed (exit {code}); see {results}", file=sys.stderr)
        return code
    [folder] = [p for p in results.iterdir() if p.is_dir()]
    with (folder / "evals.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        print(
            f"step {int(row['step']):>8}  return {float(row['return']):8.2f}  "
            f"success {float(row['success']):.2f}"
        )
    start = float(rows[0]["return"])
    end = sum(float(row["return"]) for row in rows[-3:]) / len(rows[-3:])
    passed = end - start > args.margin
    print(f"step-0 return {start:.2f}, last-3 mean {end:.2f}: {'PASS' if passed else 'FAIL'}")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
