"""The tables of `suites/dsr-sensitivity.yaml`: DSR's scores, refinement weight and RND error per
(task, RND learning rate, c), over the finished seeds of a results folder, as markdown.

    python scripts/dsr_sensitivity_table.py reports/dsr-sensitivity/results

Per cell group (seeds averaged; n is the number of finished seeds):
- evaluation: the step-0 return and the mean of the last three evaluations (10 episodes each);
- training return per episode, as the agent acted (refinement weight included), in the first
  epoch, at its best epoch and in the last epoch (episodes.csv, grouped by the epoch they ended in);
- the refinement weight per training episode (episodes.csv `mean_weight`), mean ± sd over the
  episodes of an epoch, at the epochs ending at `STEPS_SHOWN` env steps;
- the RND predictor's mean error on each epoch's pairs (diagnostics.jsonl `rnd_error`) and the
  error scale after the first epoch (`rnd_error_scale`: frozen there under `first_epoch`, the
  epoch's own mean error under `epoch_mean`).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from collections import defaultdict
from pathlib import Path

import yaml

STEPS_SHOWN = (60_000, 120_000, 180_000, 300_000)
"""Epoch ends (env steps) whose weight and RND error the second table shows."""


Key = tuple[str, str, float, float]
"""(task, error scale, RND learning rate, c)."""


def _cell_key(run: Path) -> Key:
    config = yaml.safe_load((run / "config.yaml").read_text())
    algo = config["algorithm_config"]
    scale = str(algo["rnd_error_scale"])
    return str(config["task"]), scale, float(algo["rnd_lr"]), float(algo["rnd_c"])


def _diagnostics(run: Path) -> list[dict[str, float]]:
    lines = (run / "diagnostics.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def _per_epoch(run: Path, size: int) -> dict[int, tuple[list[float], list[float]]]:
    """Epoch index (1-based) → (returns, mean weights) of the training episodes ending in it,
    for epochs of `size` env steps."""
    epochs: dict[int, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    with (run / "episodes.csv").open() as f:
        for row in csv.DictReader(f):
            epoch = (int(row["step"]) - 1) // size + 1
            epochs[epoch][0].append(float(row["return"]))
            epochs[epoch][1].append(float(row["mean_weight"]))
    return epochs


def _summarise(run: Path) -> dict[str, float]:
    with (run / "evals.csv").open() as f:
        evals = [float(row["return"]) for row in csv.DictReader(f)]
    diagnostics = _diagnostics(run)
    first = diagnostics[0]
    size = int(first["step"] / first["epoch"])  # an epoch's env steps: where epoch 1 was logged
    epochs = _per_epoch(run, size)
    means = {e: statistics.fmean(r) for e, (r, _) in epochs.items()}
    last = max(epochs)
    out = {
        "eval0": evals[0],
        "eval_last3": statistics.fmean(evals[-3:]),
        "train_first": means[1],
        "train_best": max(means.values()),
        "train_last": means[last],
    }
    by_step = {int(d["step"]): d for d in diagnostics}
    for steps in STEPS_SHOWN:
        _, weights = epochs.get(steps // size, ([], []))
        out[f"w{steps}"] = statistics.fmean(weights) if weights else float("nan")
        out[f"wsd{steps}"] = statistics.pstdev(weights) if weights else float("nan")
        out[f"rnd{steps}"] = float(by_step.get(steps, {}).get("rnd_error", float("nan")))
    out["scale"] = float(first.get("rnd_error_scale", float("nan")))
    return out


def _mean(rows: list[dict[str, float]], key: str) -> float:
    return statistics.fmean(row[key] for row in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="the sensitivity suite's results folder")
    args = parser.parse_args()
    groups: dict[Key, list[dict[str, float]]] = defaultdict(list)
    for done in sorted(args.results.glob("*/done.json")):
        groups[_cell_key(done.parent)].append(_summarise(done.parent))
    print(
        "| task | error scale | RND lr | c | n | eval step 0 → last 3 "
        "| training return: epoch 1, best, last |"
    )
    print("|---|---|---|---|---|---|---|")
    for (task, scale, lr, c), rows in sorted(groups.items()):
        print(
            f"| {task} | {scale} | {lr:g} | {c:g} | {len(rows)} | {_mean(rows, 'eval0'):.2f} → "
            f"{_mean(rows, 'eval_last3'):.2f} | {_mean(rows, 'train_first'):.2f}, "
            f"{_mean(rows, 'train_best'):.2f}, {_mean(rows, 'train_last'):.2f} |"
        )
    print()
    shown = ", ".join(f"{s // 1000}k" for s in STEPS_SHOWN)
    print(
        f"| task | error scale | RND lr | c | weight (mean ± sd over episodes) at {shown} "
        f"| RND error at {shown} | first scale |"
    )
    print("|---|---|---|---|---|---|---|")
    for (task, scale, lr, c), rows in sorted(groups.items()):
        weights = ", ".join(
            f"{_mean(rows, f'w{s}'):.2f} ± {_mean(rows, f'wsd{s}'):.2f}" for s in STEPS_SHOWN
        )
        errors = ", ".join(f"{_mean(rows, f'rnd{s}'):.3f}" for s in STEPS_SHOWN)
        first = _mean(rows, "scale")
        print(f"| {task} | {scale} | {lr:g} | {c:g} | {weights} | {errors} | {first:.3f} |")


if __name__ == "__main__":
    main()
