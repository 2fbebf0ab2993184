"""One SAC update at this checkout against the same update at another commit, side by side.

    python scripts/sac_update_ab.py REV [--rounds 11] [--calls 40]

Two worker processes, one importing this checkout's `algorithms` and one that of REV (extracted
with `git archive` into a temporary folder), each build the same `SACCore` (Pendulum's spaces,
batch 256, 256-256 networks, one torch thread, denormals flushed as every run trains) and take
turns timing `--calls` updates in CPU time (`time.process_time`: the time other processes take
the core from a worker does not count, so a busy machine gives usable ratios), so that a change of
machine load affects both alike. Prints the median CPU ms per update of each and the median of
the per-round ratios (here / REV: below 1, this checkout is faster). A measurement for a
change's commit message and `docs/performance.md`, not a target:
`benchmarks/bench_sac_throughput.py` holds those.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BATCH, WIDTH, WARMUP = 256, 256, 30


def worker(root: str) -> None:
    """Build a core from the `algorithms` under `root`, then time the updates asked on stdin."""
    sys.path.insert(0, root)
    import numpy as np
    import torch

    from algorithms.common.replay import Batch
    from algorithms.common.sac_core import SACCore

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    torch.manual_seed(0)
    core = SACCore(3, np.array([-2.0]), np.array([2.0]), hidden_sizes=(WIDTH, WIDTH), seed=0)
    gen = torch.Generator().manual_seed(0)
    batches = [
        Batch(
            obs=torch.randn(BATCH, 3, generator=gen),
            action=torch.rand(BATCH, 1, generator=gen) * 4 - 2,
            reward=torch.randn(BATCH, generator=gen),
            next_obs=torch.randn(BATCH, 3, generator=gen),
            terminated=torch.zeros(BATCH),
        )
        for _ in range(8)
    ]
    for i in range(WARMUP):
        core.update(batches[i % len(batches)])
    print("ready", flush=True)
    for line in sys.stdin:
        calls = int(line)
        start = time.process_time()
        for i in range(calls):
            core.update(batches[i % len(batches)])
        print((time.process_time() - start) / calls * 1e3, flush=True)


def extract(rev: str, into: Path) -> None:
    """`algorithms/` as it is at `rev`, under `into`."""
    archive = into / "algorithms.tar"
    with archive.open("wb") as out:
        subprocess.run(
            ["git", "-C", str(REPO), "archive", rev, "algorithms"], stdout=out, check=True
        )
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rev", help="the commit to compare against (anything git names)")
    parser.add_argument("--rounds", type=int, default=11, help="turns each side takes")
    parser.add_argument("--calls", type=int, default=40, help="updates timed per turn")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        extract(args.rev, Path(tmp))
        roots = {"here": str(REPO), args.rev: tmp}
        procs = {
            name: subprocess.Popen(
                [sys.executable, __file__, "-", "--worker", root],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            for name, root in roots.items()
        }
        for proc in procs.values():
            assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        times: dict[str, list[float]] = {name: [] for name in procs}
        for _ in range(args.rounds):
            for name, proc in procs.items():
                assert proc.stdin is not None and proc.stdout is not None
                proc.stdin.write(f"{args.calls}\n")
                proc.stdin.flush()
                times[name].append(float(proc.stdout.readline()))
        for proc in procs.values():
            assert proc.stdin is not None
            proc.stdin.close()
            proc.wait()
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name}: {median:.2f} CPU ms per update (median of {args.rounds})")
    ratios = [h / r for h, r in zip(times["here"], times[args.rev], strict=True)]
    print(f"here / {args.rev}: {statistics.median(ratios):.3f} (median of the per-round ratios)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
