"""How fast a bad suite is rejected: `python -m benchmark run BAD` (exit 2, "invalid suite") against
a bare `python -c pass`, each a fresh process, in interleaved rounds.

Run with `pytest benchmarks/bench_validation.py --benchmark-only -q -s` (about 10 s idle, a
minute or more on a loaded machine).

Validating a suite imports neither torch nor a simulator (`tests/test_validation_imports.py`):
what is left is the interpreter, numpy, pydantic, PyYAML and gymnasium, the suite schema, the
task registry's names and the algorithms' config classes. Both commands run `ROUNDS` times, one
after the other, so that a change of machine load affects both alike; the assertion is the ratio
of their median wall times. The children's CPU times (user + system) are reported beside it: on a
loaded machine they move less than wall times. docs/performance.md records the measured ratio.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
ROUNDS = 5
RATIO_TARGET = 30.0
"""'About a second': at most 30 bare interpreter start-ups (each about 30-40 ms on an idle 2-core
machine here, so 1 s or so). Before validation stopped importing torch and the simulators, the
rejection took about 6 s idle, 120-140 start-ups."""
BAD_SUITE = """\
name: bad
tasks: [reskill/table_cleanup, metaworld/reach-v3]
algorithms:
  sac: {batch_sise: 64}
seeds: 1
budget: 1000
eval: {interval: 500}
"""


def _timed(command: list[str]) -> tuple[float, float, subprocess.CompletedProcess[str]]:
    """(wall seconds, CPU seconds of the child, the finished process)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done


def test_bad_suite_rejected_in_about_a_second(benchmark: Any, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD_SUITE)
    bare: list[tuple[float, float]] = []
    rejected: list[tuple[float, float]] = []

    def bare_round() -> None:  # untimed by pytest-benchmark; interleaved with the rejection
        wall, cpu, done = _timed([sys.executable, "-c", "pass"])
        assert done.returncode == 0, done.stderr
        bare.append((wall, cpu))

    def rejection_round() -> None:
        wall, cpu, done = _timed([sys.executable, "-m", "benchmark", "run", str(bad)])
        assert done.returncode == 2, done.stderr
        assert done.stderr.startswith("invalid suite:\n"), done.stderr
        assert "algorithms.sac.batch_sise: unknown key; did you mean batch_size?" in done.stderr
        rejected.append((wall, cpu))

    benchmark.pedantic(rejection_round, setup=bare_round, rounds=ROUNDS, iterations=1)
    wall = [statistics.median(x[0] for x in runs) for runs in (rejected, bare)]
    cpu = [statistics.median(x[1] for x in runs) for runs in (rejected, bare)]
    ratio, cpu_ratio = wall[0] / wall[1], cpu[0] / cpu[1]
    benchmark.extra_info.update(
        rejection_wall_s=round(wall[0], 3),
        bare_wall_s=round(wall[1], 3),
        ratio=round(ratio, 1),
        rejection_cpu_s=round(cpu[0], 3),
        bare_cpu_s=round(cpu[1], 3),
        cpu_ratio=round(cpu_ratio, 1),
    )
    print(
        f"\nbad suite rejected in {wall[0]:.2f} s ({cpu[0]:.2f} CPU-s), bare python "
        f"{wall[1]:.3f} s ({cpu[1]:.3f} CPU-s): x{ratio:.1f} (CPU x{cpu_ratio:.1f}), "
        f"target x{RATIO_TARGET:.0f}"
    )
    assert len(bare) == len(rejected) == ROUNDS
    assert ratio < RATIO_TARGET, f"a bad suite took {ratio:.1f} bare start-ups to reject"
