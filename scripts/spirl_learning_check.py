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
import sys
import tempfile
from pathlib import Path

from _learning_check import run_and_judge


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4000, help="demonstration episodes")
    parser.add_argument("--epochs", type=int, default=200, help="skill-model epochs (SPiRL: 200)")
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
    return run_and_judge(suite, workdir, artifacts, args.margin)


if __name__ == "__main__":
    sys.exit(main())
