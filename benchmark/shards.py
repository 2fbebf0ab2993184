"""Shards: a suite's cells split over N machines that share no filesystem (`run --shard K/N`).

Every machine expands the same suite into the same cells and keeps shard K of N. The split must be
the same everywhere, whatever each machine's speed, so it uses nothing measured: each cell's
predicted cost is its budget in env steps (the registry's cost hints say how to time a probe, not
how costly one env step of an algorithm is, so there is no machine-independent per-step weight to
multiply by). Cells are taken by cost, largest first, then by folder name (the run id is in it, so
the order is total), and each goes to the least-loaded shard, the lowest index on a tie. Every cell
is in exactly one shard. `benchmark merge` brings the shards' results folders together.
"""

from __future__ import annotations

from collections.abc import Sequence

from benchmark.resolved import ResolvedRun


def parse_shard(text: str) -> tuple[int, int]:
    """Read a shard given as "K/N".

    Args:
        text: e.g. "2/4": the second of four shards.

    Returns:
        (K, N), with 1 <= K <= N. Raises ValueError saying what was expected otherwise.
    """
    parts = text.strip().split("/")
    try:
        k, n = (int(part) for part in parts) if len(parts) == 2 else (0, 0)
    except ValueError:
        k = n = 0
    if not 1 <= k <= n:
        raise ValueError(f"shard {text!r}: expected K/N with 1 <= K <= N, e.g. 1/4")
    return k, n


def predicted_cost(cell: ResolvedRun) -> int:
    """A cell's cost for balancing shards: its budget in env steps (machine-independent)."""
    return cell.budget


def select_shard(cells: Sequence[ResolvedRun], k: int, n: int) -> list[ResolvedRun]:
    """Shard K of N of a suite's cells (see the module docstring for the split).

    Args:
        cells: all the suite's cells (`benchmark.plan.expand`).
        k: the shard, from 1.
        n: the number of shards.

    Returns:
        The cells of shard K, in the order of `cells`. Raises ValueError unless 1 <= K <= N.
    """
    if not 1 <= k <= n:
        raise ValueError(f"shard {k}/{n}: expected 1 <= K <= N")
    loads = [0] * n
    shard_of: dict[str, int] = {}
    for cell in sorted(cells, key=lambda c: (-predicted_cost(c), c.folder_name)):
        lightest = min(range(n), key=lambda i: (loads[i], i))
        shard_of[cell.folder_name] = lightest
        loads[lightest] += predicted_cost(cell)
    return [cell for cell in cells if shard_of[cell.folder_name] == k - 1]
