"""Episodes of a dataset whose observations leave the range of the rest (a diverged simulation).

    python scripts/dataset_outliers.py ARTIFACTS/datasets/998e9e926835dcc1 [--top 5] [--limit 10]

One such episode is enough to break a skill model's BatchNorm statistics: in metaworld-short's
first dataset, one peg-unplug-side episode of 10,000 held an object at up to 1,409 units against
|x| < 1 everywhere else (docs/long-horizon.md). Prints, as JSON: the largest |x| and the standard
deviation per observation feature (the five largest of each), the steps with any entry beyond
`--limit`, and the `--top` episodes by their largest |x|, each with its controller, its feature
and how far it is above the 99.9th percentile of that feature over the other episodes' steps.
Reads the dataset memory-mapped (holding one float32 copy of its |observations|); writes nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.datasets.format import EPISODE_INFO, METADATA, open_steps


def largest(values: np.ndarray, count: int) -> list[dict[str, float]]:
    """The `count` largest entries of a per-feature vector, as {feature, value} rows."""
    order = np.argsort(values)[::-1][:count]
    return [{"feature": int(i), "value": round(float(values[i]), 4)} for i in order]


def outlier_report(folder: Path, top: int = 5, limit: float = 10.0) -> dict[str, Any]:
    """The report the module docstring describes.

    Args:
        folder: a dataset artifact (`observations.npy`, `episode_bounds.npy`, ...).
        top: how many episodes (and features) to list.
        limit: the |x| beyond which a step counts as out of range.

    Returns:
        The report as a JSON-ready dict.
    """
    steps = open_steps(folder)
    magnitude = np.abs(steps.observations)  # one float32 copy; the memory map stays read-only
    step_max = magnitude.max(axis=1)
    info = np.load(folder / EPISODE_INFO)
    controllers = json.loads((folder / METADATA).read_text()).get("controllers", [])
    per_episode = np.array([step_max[s:e].max() for s, e in steps.episode_bounds])
    ranked = np.argsort(per_episode)[::-1][:top]
    episodes = []
    for rank in ranked:
        start, end = steps.episode_bounds[rank]
        feature = int(magnitude[start:end].max(axis=0).argmax())
        others = np.delete(magnitude[:, feature], np.arange(start, end))
        reference = float(np.quantile(others, 0.999)) if others.size else float("nan")
        index, controller = int(info[rank][0]), int(info[rank][1])
        episodes.append(
            {
                "episode": index,
                "controller": controllers[controller]
                if controller < len(controllers)
                else controller,
                "steps": int(end - start),
                "max_abs": round(float(per_episode[rank]), 4),
                "feature": feature,
                "others_p99_9": round(reference, 4),
                "ratio": round(float(per_episode[rank]) / reference, 1) if reference > 0 else None,
            }
        )
    return {
        "dataset": str(folder),
        "steps": len(step_max),
        "episodes": len(steps.episode_bounds),
        "max_abs_by_feature": largest(magnitude.max(axis=0), top),
        "std_by_feature": largest(np.std(steps.observations, axis=0, dtype=np.float64), top),
        "steps_beyond_limit": {"limit": limit, "count": int((step_max > limit).sum())},
        "top_episodes": episodes,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, help="a dataset artifact's folder")
    parser.add_argument("--top", type=int, default=5, help="episodes and features to list")
    parser.add_argument("--limit", type=float, default=10.0, help="|x| counted as out of range")
    args = parser.parse_args(argv)
    if not (args.dataset / METADATA).is_file():
        parser.error(f"{args.dataset}: not a dataset artifact (no {METADATA})")
    print(json.dumps(outlier_report(args.dataset, args.top, args.limit), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
