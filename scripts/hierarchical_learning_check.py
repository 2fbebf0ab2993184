"""Learning check of the on-policy hierarchical family: do DSR's and ReSkill's evaluation returns
rise above their first evaluation on reskill/slippery_push and reskill/table_cleanup?

Runs the (algorithm × task) cells through the normal harness (`python -m benchmark run`) with
ReSkill's skill model at the reference scale (40,000 block episodes, the preset's 151 epochs of one
window per episode; built once into the artifact store, ~45 min of data collection and ~1.5 h of
training on one core, and reused after) at the presets' epoch size (3,000 high-level steps, about
30,000 env steps) and a budget of 600,000 env steps: ReSkill's gate is ½ at 270,000, so a run
sees ten epochs past it (about an hour per run on one core). It prints each run's evaluation
curve (weight-1 for ReSkill, DSR's RND weight) and, per epoch, the training return at the weight
the run acted with, that weight's mean and spread over the epoch's episodes, and the diagnostics
that explain it (ReSkill: the RMS of the residual's mean action; DSR: the RND error and its
scale). A run passes if the mean return of its last three evaluations beats its step-0 return by
`--margin`. With 4,000 episodes (`--episodes 4000`) every run failed; see `docs/known-gaps.md`.
Shorter epochs (`--hl-steps`) must scale the gate to the same number of updates before it opens
(`--gate-c`, `--gate-k`: ReSkill's C and k per worker), never the other way.

    python scripts/hierarchical_learning_check.py                 # the check (4 runs, 2 at a time)
    python scripts/hierarchical_learning_check.py --budget 2000 --episodes 12 --epochs 1 \\
        --hl-steps 20 --eval-interval 1000 --margin -1            # a smoke test of the script
    # reuse the model scripts/skills_block_check.py --episodes 40000 built (same artifact root):
    python scripts/hierarchical_learning_check.py --skill-set validation_segments=2000 \\
        --artifacts artifacts
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from pathlib import Path

from _learning_check import (
    add_common_arguments,
    run_and_judge,
    run_folders,
    skill_overrides,
    work_folders,
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(
        parser,
        epochs_help="skill-model epochs",
        budget=600_000,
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
        "--hl-steps", type=int, default=3000, help="high-level steps per PPO epoch (ReSkill: 3000)"
    )
    parser.add_argument("--gate-c", type=float, default=None, help="ReSkill's C (default: preset)")
    parser.add_argument("--gate-k", type=float, default=None, help="ReSkill's k (default: preset)")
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
    gate = {"gate_c": args.gate_c, "gate_k": args.gate_k}
    reskill_settings = {**settings, **{k: v for k, v in gate.items() if v is not None}}
    suite = {
        "name": "hierarchical-learning-check",
        "tasks": args.tasks,
        "algorithms": {
            name: reskill_settings if name == "reskill" else settings for name in args.algorithms
        },
        "seeds": [args.seed],
        "budget": args.budget,
        "eval": {"interval": args.eval_interval, "episodes": args.eval_episodes},
    }
    # Folders only once the options are known to be good: a bad one writes nothing.
    workdir, artifacts = work_folders(args, "hierarchical_check_")
    code = run_and_judge(suite, workdir, artifacts, args.margin, args.workers)
    for folder in run_folders(workdir / "results"):
        if (folder / "done.json").exists():
            print_epochs(folder)
    return code


def print_epochs(folder: Path) -> None:
    """Per epoch of a finished run: its last env step, the training episodes' mean return and
    the mean and spread (std over the episodes) of the weight they acted with, and the update's
    diagnostics that explain the weight's effect."""
    with (folder / "episodes.csv").open() as handle:
        episodes = list(csv.DictReader(handle))
    updates = [json.loads(line) for line in (folder / "diagnostics.jsonl").read_text().splitlines()]
    keys = ("residual_mean_rms", "residual_weight", "rnd_error", "rnd_error_scale")
    print(f"\n{folder.name}: per epoch (training episodes at the weight they acted with)")
    first = 0
    for update in updates:
        epoch = [e for e in episodes[first:] if int(e["step"]) <= update["step"]]
        first += len(epoch)
        if not epoch:
            continue
        returns = [float(e["return"]) for e in epoch]
        weights = [float(e.get("mean_weight") or 0.0) for e in epoch]
        spread = statistics.pstdev(weights) if len(weights) > 1 else 0.0
        shown = "  ".join(f"{k} {update[k]:.4g}" for k in keys if k in update)
        print(
            f"  step {update['step']:>8}  episodes {len(epoch):4d}  return"
            f" {statistics.fmean(returns):6.2f}  weight {statistics.fmean(weights):.3f}"
            f" ± {spread:.3f}  {shown}"
        )


if __name__ == "__main__":
    sys.exit(main())
