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

from _learning_check import add_common_arguments, run_and_judge, skill_overrides, work_folders


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(
        parser,
        epochs_help="skill-model epochs (SPiRL: 200)",
        budget=150_000,
        budget_help="env steps of SPiRL",
    )
    parser.add_argument("--eval-interval", type=int, default=10_000)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    workdir, artifacts = work_folders(args, "spirl_check_")
    suite = {
        "name": "spirl-learning-check",
        "tasks": ["reskill/place_multigoal"],
        "algorithms": {
            "spirl": {
                "skills": {
                    "preset": "spirl",
                    "overrides": skill_overrides(
                        args, dataset_episodes=args.episodes, epochs=args.epochs
                    ),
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
