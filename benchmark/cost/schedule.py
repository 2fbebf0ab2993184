"""Spreading jobs over workers: the makespan of a greedy schedule, and the share of a core each
worker gets at the present load.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import time
from collections.abc import Sequence


def measure_core_share(processes: int, seconds: float = 0.3) -> float:
    """The share of a core each of `processes` processes gets now: that many forked children
    spin together for `seconds` and report their CPU time (1.0 where fork is missing).

    Args:
        processes: how many run at once (the launch's workers).
        seconds: how long they spin.

    Returns:
        Mean CPU seconds per wall second of the children, at most 1.
    """
    if not hasattr(os, "fork"):
        return 1.0
    children = []
    for _ in range(processes):
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: spin, report, leave at once (no cleanup of the parent's state)
            os.close(read)
            start, cpu = time.perf_counter(), time.process_time()
            while time.perf_counter() - start < seconds:
                pass
            used = (time.process_time() - cpu) / (time.perf_counter() - start)
            os.write(write, f"{used}".encode())
            os._exit(0)
        os.close(write)
        children.append((pid, read))
    shares = []
    for pid, read in children:
        with os.fdopen(read) as pipe:
            text = pipe.read()
        os.waitpid(pid, 0)
        with contextlib.suppress(ValueError):
            shares.append(float(text))
    return min(1.0, sum(shares) / len(shares)) if shares else 1.0


def schedule_makespan(
    durations: Sequence[float], workers: int, busy_until: Sequence[float] = ()
) -> float:
    """When the last job ends if each job, in order, starts on the worker that frees up first.

    Args:
        durations: the jobs' seconds, in the order they are handed out.
        workers: parallel workers.
        busy_until: seconds until each already busy worker frees up (at most `workers`).

    Returns:
        Seconds from now until every job is done.
    """
    free = sorted(list(busy_until)[:workers] + [0.0] * max(workers - len(busy_until), 0))
    end = max(free, default=0.0)
    for seconds in durations:
        start = heapq.heappop(free)
        heapq.heappush(free, start + seconds)
        end = max(end, start + seconds)
    return end
