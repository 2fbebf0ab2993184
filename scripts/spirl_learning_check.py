"""SPiRL learning check: does SPiRL improve on the block family's data-collection task?

Runs `spirl` on reskill/place_multigoal through the normal harness (`python -m benchmark run`) with
SPiRL's skill model on the reference's 40,000 block episodes (the preset's 200 epochs of 10 passes
of one window per episode: ~5 h of training on 2 cores; `--skill-set epoch_cycles=1` trains a tenth
of that; built once into the artifact store and reused after) and a budget of 250k env steps (the
preset's warm-up of 5,000 high-level steps is ~50k of them), then prints the evaluation curve and
passes if the mean return of the last three evaluations beats step 0's by `--margin`. With 4,000
episodes (`--episodes 4000`) the check failed; see `docs/known-gaps.md`.

    python scripts/spirl_learning_check.py          # the check
    python scripts/spirl_learning_check.py --episodes 12 --epochs 1 --budget 300 --margin -1
    # reuse the model scripts/skills_block_check.py --preset spirl --episodes 40000 built:
    python scripts/spirl_learning_check.py --skill-set validation_segments=2000 --artifacts DIR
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
        budget=250_000,
        episodes=40_000,
        budget_help="env steps of SPiRL",
    )
    parser.add_argument("--eval-interval", type=int, default=10_000)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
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
            }
        },
        "seeds": [args.seed],
        "budget": args.budget,
        "eval": {"interval": args.eval_interval, "episodes": args.eval_episodes},
    }
    # Folders only once the options are known to be good: a bad one writes nothing.
    workdir, artifacts = work_folders(args, "spirl_check_")
    return run_and_judge(suite, workdir, artifacts, args.margin)


if __name__ == "__main__":
    sys.exit(main())
