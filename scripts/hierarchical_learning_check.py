"""Learning check of the on-policy hierarchical family: do DSR's and ReSkill's evaluation returns
rise above their first evaluation on reskill/slippery_push and reskill/table_cleanup?

Runs the (algorithm × task) cells through the normal harness (`python -m benchmark run`) with
ReSkill's skill model at the reference scale (40,000 block episodes, the preset's 151 epochs of one
window per episode; built once into the artifact store, ~20 min of data collection and ~1 h of
training on 2 cores, and reused after) and a budget that fits under 30 minutes per run on one of two
cores (~12 min each here), then prints each run's evaluation curve and passes a run if the mean
return of its last three evaluations beats its step-0 return by `--margin`. With 4,000 episodes
(`--episodes 4000`) every run failed; see `docs/known-gaps.md` for the measured curves.

    python scripts/hierarchical_learning_check.py                 # the check (4 runs, 2 at a time)
    python scripts/hierarchical_learning_check.py --budget 2000 --episodes 12 --epochs 1 \\
        --hl-steps 20 --eval-interval 1000 --margin -1            # a smoke test of the script
    # reuse the model scripts/skills_block_check.py --episodes 40000 built (same artifact root):
    python scripts/hierarchical_learning_check.py --skill-set validation_segments=2000 \\
        --artifacts artifacts
"""

from __future__ import annotations

import argparse
import sys

from _learning_check import add_common_arguments, run_and_judge, skill_overrides, work_folders


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(
        parser,
        epochs_help="skill-model epochs",
        budget=400_000,
        budget_help="env steps per run",
        episodes=40_000,
    )
    parser.add_argument("--algorithms", nargs="+", default=["dsr", "reskill"])
    parser.add_argument(
        "--tasks", nargs="+", default=["reskill/slippery_push", "reskill/table_cleanup"]
    )
    parser.add_argument(
        "--skill-lr", type=float, default=None, help="skill VAE learning rate (default: ReSkill's)"
    )
    parser.add_argument(
        "--hl-steps", type=int, default=500, help="high-level steps per PPO epoch (ReSkill: 3000)"
    )
    parser.add_argument("--eval-interval", type=int, default=20_000)
    parser.add_argument("--workers", type=int, default=2)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    skills = {
        "preset": "reskill",
        "overrides": skill_overrides(
            args, dataset_episodes=args.episodes, epochs=args.epochs, lr=args.skill_lr
        ),
    }
    settings = {"skills": skills, "hl_steps_per_epoch": args.hl_steps}
    suite = {
        "name": "hierarchical-learning-check",
        "tasks": args.tasks,
        "algorithms": {name: settings for name in args.algorithms},
        "seeds": [args.seed],
        "budget": args.budget,
        "eval": {"interval": args.eval_interval, "episodes": args.eval_episodes},
    }
    # Folders only once the options are known to be good: a bad one writes nothing.
    workdir, artifacts = work_folders(args, "hierarchical_check_")
    return run_and_judge(suite, workdir, artifacts, args.margin, args.workers)


if __name__ == "__main__":
    sys.exit(main())
