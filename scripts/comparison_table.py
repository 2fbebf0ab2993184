"""The per-seed table of a results folder's finished cells, as docs/findings pages print it.

    python scripts/comparison_table.py reports/manipulation-short/results [--last-k 3]

One row per algorithm, one column per task, one entry per seed: the mean return of the last
`--last-k` evaluations, with the step-0 evaluation in brackets where it is not 0, and `–` where
the cell has not finished (no done.json). Algorithms, tasks and seeds in the suite's order
(suite.json). Prints Markdown, then the number of finished cells.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.store import RunFolder, read_eval_rows


def finished_cells(
    results: Path, suite: dict[str, Any], last_k: int
) -> dict[tuple[str, str, int], tuple[float, float]]:
    """(algorithm, task, seed) → (mean of the last `last_k` evaluation returns, step-0 return),
    for every cell of `suite` (its suite.json) whose folder holds done.json."""
    cells = {}
    for cell in suite["cells"]:
        folder = RunFolder(results / Path(cell["folder"]).name)
        if not folder.is_done():
            continue
        returns = [row["return"] for row in read_eval_rows(folder.evals)]
        tail = returns[-last_k:]
        cells[(cell["algorithm"], cell["task"], cell["seed"])] = (sum(tail) / len(tail), returns[0])
    return cells


def markdown_table(results: Path, last_k: int) -> tuple[str, int]:
    """The table and the number of finished cells."""
    suite = json.loads((results / "suite.json").read_text())
    order = suite["cells"]
    algorithms = list(dict.fromkeys(c["algorithm"] for c in order))
    tasks = list(dict.fromkeys(c["task"] for c in order))
    seeds = sorted({c["seed"] for c in order})
    cells = finished_cells(results, suite, last_k)
    lines = [
        "| method | " + " | ".join(t.split("/")[-1] for t in tasks) + " |",
        "|---|" + "---|" * len(tasks),
    ]
    for algorithm in algorithms:
        entries = []
        for task in tasks:
            values = []
            for seed in seeds:
                value = cells.get((algorithm, task, seed))
                if value is None:
                    values.append("–")
                else:
                    final, start = value
                    values.append(f"{final:.2f}" + (f" ({start:.2f})" if start else ""))
            entries.append(", ".join(values))
        lines.append(f"| {algorithm} | " + " | ".join(entries) + " |")
    return "\n".join(lines), len(cells)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="a results folder (with suite.json)")
    parser.add_argument("--last-k", type=int, default=3, help="evaluations averaged (default 3)")
    args = parser.parse_args()
    if not (args.results / "suite.json").is_file():
        print(f"error: {args.results / 'suite.json'} does not exist", file=sys.stderr)
        return 2
    table, finished = markdown_table(args.results, args.last_k)
    print(table)
    print(f"\n{finished} finished cells")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
