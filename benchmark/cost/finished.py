"""Finished runs as the cost of their cells: the measured wall time of a run of this host with
the same cost-relevant config (any seed) is the estimate of a cell.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from benchmark.cost.rates import host_name
from benchmark.files import content_hash, read_json
from benchmark.resolved import ResolvedRun
from benchmark.store import RunFolder

NON_RESULT_KEYS = ("seed", "variant", "variant_overrides", "format")
"""Resolved-config entries that do not change a cell's cost (finished runs that differ only in
these tell the cost of a cell)."""


def cost_key(resolved: ResolvedRun) -> str:
    """The hash of everything in a resolved run that changes a cell's cost."""
    return content_hash({k: v for k, v in resolved.dump().items() if k not in NON_RESULT_KEYS})


def results_folders(results: Path) -> list[Path]:
    """The suite's results folder and its siblings that hold suite results (a `suite.json`)."""
    folders = [results] if results.is_dir() else []
    parent = results.parent
    if parent.is_dir():
        folders += sorted(
            p for p in parent.iterdir() if p != results and (p / "suite.json").is_file()
        )
    return folders


def finished_run_seconds(folders: Sequence[Path]) -> dict[str, list[float]]:
    """Measured wall times of the finished runs of this host (on one torch thread), by cost key.

    Args:
        folders: results folders to read (each holds run folders).

    Returns:
        Wall seconds of each finished run, grouped by `cost_key` of its config.
    """
    measured: dict[str, list[float]] = defaultdict(list)
    host = host_name()
    for folder in folders:
        for run_path in sorted(p for p in folder.iterdir() if (p / "done.json").is_file()):
            run = RunFolder(run_path)
            try:
                done = read_json(run.done)
                sessions = read_json(run.provenance)["sessions"]
                resolved = run.read_run()
            except (OSError, ValueError, KeyError, TypeError):
                continue
            if not sessions or any(
                s.get("host") != host or s.get("torch_threads") != 1 for s in sessions
            ):
                continue
            if "wall_time" in done and done.get("steps") == resolved.budget:
                measured[cost_key(resolved)].append(float(done["wall_time"]))
    return dict(measured)
