"""How often each scripted controller of a data family reaches its goal, as its collector runs it.

    python scripts/measure_data_families.py robosuite --episodes 600 [--seed 0] [--no-noise]
    python scripts/measure_data_families.py metaworld --episodes 430 --workers 2

Runs the family's own collection (`DataFamily.collect`: the same per-episode seeding, controller
draw and noise as `benchmark dataset`), writes nothing, and prints one row per controller: its
episodes, how many reached their goal, and the rate, then the whole collection's. Episodes the
collector drops for being too short to hold one skill are not counted (the row says how many).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping
from typing import Any

from benchmark.datasets.families import data_family_names, get_data_family


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("family", choices=data_family_names())
    parser.add_argument("--episodes", type=int, default=600, help="episodes to run in all")
    parser.add_argument("--seed", type=int, default=0, help="the collection's seed")
    parser.add_argument("--no-noise", action="store_true", help="without the action noise")
    parser.add_argument("--workers", type=int, default=1)
    return parser.parse_args(argv)


def rate_rows(meta: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per controller, then the total, from a collection's metadata.

    Args:
        meta: the collection's metadata (`collection_counts`' keys).

    Returns:
        Rows of controller, episodes, successes and their ratio.
    """
    rows = [
        {"controller": name, **counts, "rate": counts["successes"] / max(counts["episodes"], 1)}
        for name, counts in meta["by_controller"].items()
    ]
    episodes = sum(row["episodes"] for row in rows)
    successes = sum(row["successes"] for row in rows)
    total = {"controller": "all", "episodes": episodes, "successes": successes}
    return [*rows, {**total, "rate": successes / max(episodes, 1)}]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    family = get_data_family(args.family)
    started = time.monotonic()
    demos = family.collect(
        args.episodes, args.seed, noise=not args.no_noise, workers=args.workers, progress=True
    )
    seconds = time.monotonic() - started
    for row in rate_rows(demos.metadata):
        counts = f"{row['successes']:>5} / {row['episodes']:<5}"
        print(f"{row['controller']:<28} {counts} {row['rate']:6.1%}")
    summary = {
        "family": args.family,
        "seed": args.seed,
        "noise": not args.no_noise,
        "episodes_run": args.episodes,
        "episodes_dropped": demos.metadata["episodes_dropped"],
        "steps": demos.metadata["steps"],
        "seconds": round(seconds),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
