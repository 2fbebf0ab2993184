"""`python -m benchmark dataset FAMILY [--episodes N] [--seed S] [--workers N]`.

`add_dataset_command(subparsers)` adds the subcommand to the CLI (`benchmark/__main__.py`).
"""

from __future__ import annotations

import argparse
from typing import Any

from benchmark.tasks.reskill.collect import DEFAULT_EPISODES, FAMILIES, collect


def add_dataset_command(subparsers: Any) -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "dataset",
        help="collect a ReSkill demonstration dataset (content-addressed artifact)",
        description="Run ReSkill's scripted controllers with Perlin action noise on a family's "
        "data-collection task and store the demonstrations as an artifact.",
    )
    parser.add_argument("family", choices=FAMILIES, help="blocks or hook")
    parser.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help=f"episodes to run (default {DEFAULT_EPISODES}, as ReSkill)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--workers", type=int, default=1, help="processes (results do not depend on it)"
    )
    parser.add_argument(
        "--root", default="artifacts", help="artifact store root (default artifacts/)"
    )
    parser.add_argument("--no-noise", action="store_true", help="noise-free demonstrations")
    parser.set_defaults(handler=run_dataset_command)
    return parser


def run_dataset_command(args: argparse.Namespace) -> int:
    path = collect(
        args.family,
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        out_dir=args.root,
        noise=not args.no_noise,
    )
    print(path)
    return 0
