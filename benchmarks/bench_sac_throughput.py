"""SAC's update against its matmul floor and against Stable-Baselines3, and SAC's memory with a full
replay buffer.

Run with `pytest benchmarks/bench_sac_throughput.py --benchmark-only -q` (about 2 minutes).

Update vs matmul floor (the target): one `SACCore.update` on Pendulum-v1's spaces (batch 256,
256-256 networks) against the time of its own 16 matmuls of 256×256×256 through the library the
update sends them to (`algorithms/common/gemm.py`; see `algorithms/common/sac_kernels.py`), and
against SB3's `train(gradient_steps=1)` with the same settings, all in this process on one torch
thread. The rounds interleave floor and ours, then SB3
and ours, so that a change of machine load affects both sides alike; the ratios are of medians.
Target: update time / floor ≤ `FLOOR_TARGET`. The SB3 ratio (SB3's time / ours, from rounds of
SB3 interleaved with rounds of ours, after those of the floor) is reported beside it.

Throughput: env steps per second of training on Pendulum-v1 with one gradient step per env step,
256-256 networks, batch 256, a 1e6 replay buffer, after a warm-up of `WARMUP` uniform random steps
(learning_starts = `WARMUP` in all, so that every measured step does one update), against two
peers with the same settings: Stable-Baselines3 (torch) and sbx (Stable-Baselines3 in JAX,
jit-compiled; the optional `bench` extra: skipped, with a message, where it is not installed).
All run in this process on one thread each (`torch.set_num_threads(1)`; XLA's CPU client with one
intra-op thread, set before JAX is first imported: one core each, as a suite runs one training per
core). Ours trains as every run does, with denormals flushed to zero (`flushed_denormals`); the
peers as they ship (XLA flushes on CPU by default, torch does not). The rounds interleave sbx, SB3
and ours, so that a change of machine load affects all alike; the ratios are of the median round
times. Target: ours / sbx ≥ `SBX_TARGET` (SB3's ratio is reported beside it).

Memory: the peak RSS (VmHWM) of a fresh process holding a SAC with its full 1e6 replay buffer on a
MetaWorld-sized space (39-d observation, 4-d action), once allocated (numpy commits the pages only
when written) and once every slot is written (as after 1e6 env steps).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import pytest
import torch

from algorithms.common.gemm import Gemm
from algorithms.common.replay import Batch
from algorithms.common.sac_core import SACCore
from algorithms.sac import SAC, SACConfig
from benchmark.context import RunContext
from benchmark.seeding import flushed_denormals

WARMUP = 1000
"""Random env steps that fill the buffer before learning (5 Pendulum episodes)."""
MEASURED = 600
"""Env steps per measured round, each with one update (3 Pendulum episodes)."""
ROUNDS = 3
FLOOR_TARGET = 2.0
"""The issue's target: one update at most twice the time of its own 16 matmuls."""
SBX_TARGET = 1.2
"""The target: our env steps/s at least 1.2x sbx's (JAX), the fastest peer measured."""
FLOOR_ROUNDS = 7
"""Interleaved rounds of floor and ours, then of SB3 and ours (the ratios are of the medians)."""
FLOOR_CALLS = 60
"""Calls of each per round (an update is ~5-10 ms on one busy core)."""
BATCH, WIDTH = 256, 256
MATMULS_PER_UPDATE = 16


class _Ours:
    def __init__(self) -> None:
        env = gym.make("Pendulum-v1")
        config = SACConfig(
            learning_starts=WARMUP,
            batch_size=256,
            buffer_size=1_000_000,
            hidden_sizes=(256, 256),
            updates_per_step=1,
            # SB3's single learning rate, for a like-for-like run (it does not change the speed).
            q_lr=3e-4,
            alpha_lr=3e-4,
        )
        obs_space, action_space = env.observation_space, env.action_space
        assert isinstance(obs_space, gym.spaces.Box) and isinstance(action_space, gym.spaces.Box)
        self.algo = SAC(config, obs_space, action_space, 0, torch.device("cpu"))
        self.ctx = RunContext.standalone(env, seed=0, budget=WARMUP)
        self.algo.train(self.ctx)  # the warm-up fill, no updates yet

    def run(self, steps: int) -> float:
        """Train `steps` more env steps (continuing from the last reset); the seconds taken."""
        self.ctx.env.budget += steps
        with flushed_denormals():  # as every training process runs
            start = time.perf_counter()
            self.algo.train(self.ctx)
            return time.perf_counter() - start


def _peer_settings() -> dict[str, Any]:
    """The SAC settings both peers (SB3 and sbx share the constructor) train with: ours."""
    return {
        "learning_starts": WARMUP,
        "batch_size": 256,
        "buffer_size": 1_000_000,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [256, 256]},
        "seed": 0,
        "verbose": 0,
    }


class _SB3:
    def __init__(self) -> None:
        from stable_baselines3 import SAC as SB3SAC

        env = gym.make("Pendulum-v1")
        self.model = SB3SAC("MlpPolicy", env, device="cpu", **_peer_settings())
        self.model.learn(WARMUP)  # the warm-up fill, no updates yet

    def run(self, steps: int) -> float:
        start = time.perf_counter()
        self.model.learn(steps, reset_num_timesteps=False)
        return time.perf_counter() - start


class _SBX(_SB3):
    """sbx's SAC (JAX, jit-compiled) with the same settings; its first round compiles."""

    def __init__(self) -> None:
        if "jax" not in sys.modules:  # XLA reads its flags once, at its first import
            os.environ["XLA_FLAGS"] = (
                os.environ.get("XLA_FLAGS", "")
                + " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
            )
        from sbx import SAC as SBXSAC

        self.model = SBXSAC("MlpPolicy", gym.make("Pendulum-v1"), **_peer_settings())
        self.model.learn(WARMUP)  # the warm-up fill, no updates yet
        self.model.learn(10, reset_num_timesteps=False)  # and the jit compile of the update


def _sbx_or_none() -> _SBX | None:
    """sbx's SAC, or None (with a message) where the optional `bench` extra is not installed."""
    try:
        return _SBX()
    except ImportError as error:
        print(f"\nsbx not installed ({error}): pip install -e '.[bench]' to compare against it")
        return None


@pytest.fixture
def one_core() -> Any:
    """This process on one CPU core while the test runs: XLA's CPU client runs work on threads of
    its own despite its one-thread flags (sbx used ~1.6 cores of an idle 2-core machine), so
    "one core each" holds only by affinity (Linux; elsewhere the test runs unpinned)."""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, cores)


@pytest.mark.usefixtures("one_torch_thread", "one_core")
def test_sac_throughput_vs_peers(benchmark: Any) -> None:
    ours, sb3, sbx = _Ours(), _SB3(), _sbx_or_none()
    times: dict[str, list[float]] = {"ours": [], "sb3": [], "sbx": []}

    def peer_rounds() -> None:
        # pytest-benchmark times only our SAC; the peers' rounds run, untimed by it, just before
        # each of ours (interleaved, so that all see the same machine load).
        if sbx is not None:
            times["sbx"].append(sbx.run(MEASURED))
        times["sb3"].append(sb3.run(MEASURED))

    def ours_round() -> None:
        times["ours"].append(ours.run(MEASURED))

    benchmark.pedantic(ours_round, setup=peer_rounds, rounds=ROUNDS, iterations=1)

    sps = {key: MEASURED / statistics.median(values) for key, values in times.items() if values}
    ratios = {f"ours_over_{peer}": sps["ours"] / sps[peer] for peer in sps if peer != "ours"}
    benchmark.extra_info.update(
        env="Pendulum-v1",
        threads=1,
        measured_steps_per_round=MEASURED,
        warmup_steps=WARMUP,
        steps_per_s={key: round(value, 1) for key, value in sps.items()},
        round_s={key: [round(t, 3) for t in values] for key, values in times.items()},
        **{key: round(value, 3) for key, value in ratios.items()},
        sbx_target=SBX_TARGET,
    )
    rates = ", ".join(f"{key} {value:.1f}" for key, value in sps.items())
    shown = ", ".join(f"{key} {value:.2f}" for key, value in ratios.items())
    print(f"\nSAC throughput on Pendulum-v1, one core each, env steps/s: {rates}; {shown}")
    # Each did exactly one gradient step per measured env step.
    assert ours.algo.core.num_updates == ROUNDS * MEASURED
    assert sb3.model._n_updates == ROUNDS * MEASURED
    if sbx is not None:
        assert sbx.model._n_updates == ROUNDS * MEASURED + 10
        assert ratios["ours_over_sbx"] >= SBX_TARGET, (
            f"ours / sbx = {ratios['ours_over_sbx']:.2f} < {SBX_TARGET} ({rates})"
        )


def _ms_per_call(fn: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e3


@pytest.mark.usefixtures("one_torch_thread")
def test_sac_update_vs_matmul_floor(benchmark: Any) -> None:
    from stable_baselines3 import SAC as SB3SAC

    torch.manual_seed(0)
    a, w = torch.randn(BATCH, WIDTH), torch.randn(WIDTH, WIDTH)
    out, gemm = torch.empty(BATCH, WIDTH), Gemm()  # the library the update's products use

    def floor() -> None:
        for _ in range(MATMULS_PER_UPDATE):
            gemm.matmul(a, w, out)

    env = gym.make("Pendulum-v1")
    obs_space, action_space = env.observation_space, env.action_space
    assert isinstance(obs_space, gym.spaces.Box) and isinstance(action_space, gym.spaces.Box)
    obs_dim, action_dim = obs_space.shape[0], action_space.shape[0]
    core = SACCore(
        obs_dim, action_space.low, action_space.high, hidden_sizes=(WIDTH, WIDTH), seed=0
    )
    gen = torch.Generator().manual_seed(0)
    low, high = torch.as_tensor(action_space.low), torch.as_tensor(action_space.high)
    batches = [
        Batch(
            obs=torch.randn(BATCH, obs_dim, generator=gen),
            action=low + (high - low) * torch.rand(BATCH, action_dim, generator=gen),
            reward=torch.randn(BATCH, generator=gen),
            next_obs=torch.randn(BATCH, obs_dim, generator=gen),
            terminated=torch.zeros(BATCH),
        )
        for _ in range(8)
    ]
    calls = [0]

    def ours() -> None:
        core.update(batches[calls[0] % len(batches)])
        calls[0] += 1

    sb3 = SB3SAC(
        "MlpPolicy",
        env,
        batch_size=BATCH,
        learning_starts=0,
        policy_kwargs={"net_arch": [WIDTH, WIDTH]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    sb3.learn(300)  # fill its buffer (and do its first updates)

    def theirs() -> None:
        sb3.train(gradient_steps=1, batch_size=BATCH)

    for fn in (floor, ours, theirs):  # warm-up: optimiser state, buffers, caches
        for _ in range(20):
            fn()
    times: dict[str, list[float]] = {"floor": [], "ours": [], "ours_vs_sb3": [], "sb3": []}

    def floor_round() -> None:
        # pytest-benchmark times our updates; the floor runs, untimed by it, just before each
        # round of ours (interleaved, so that both see the same machine load).
        times["floor"].append(_ms_per_call(floor, FLOOR_CALLS))

    def ours_round() -> None:
        times["ours"].append(_ms_per_call(ours, FLOOR_CALLS))

    benchmark.pedantic(ours_round, setup=floor_round, rounds=FLOOR_ROUNDS, iterations=1)
    # SB3 in rounds of its own, interleaved with ours: run between the floor rounds, SB3's
    # training makes our next update round slower (by ~5-10% of the floor on a busy machine,
    # not page faults: none in ours either way), which is no part of the update's own cost.
    for _ in range(FLOOR_ROUNDS):
        times["sb3"].append(_ms_per_call(theirs, FLOOR_CALLS))
        times["ours_vs_sb3"].append(_ms_per_call(ours, FLOOR_CALLS))

    median = {key: statistics.median(values) for key, values in times.items()}
    floor_ratio = median["ours"] / median["floor"]
    sb3_ratio = median["sb3"] / median["ours_vs_sb3"]
    benchmark.extra_info.update(
        env_spaces="Pendulum-v1",
        torch_threads=1,
        batch=BATCH,
        hidden=[WIDTH, WIDTH],
        calls_per_round=FLOOR_CALLS,
        floor_ms=round(median["floor"], 3),
        update_ms=round(median["ours"], 3),
        sb3_train_ms=round(median["sb3"], 3),
        rounds_ms={key: [round(t, 3) for t in values] for key, values in times.items()},
        update_over_floor=round(floor_ratio, 3),
        floor_target=FLOOR_TARGET,
        sb3_over_ours=round(sb3_ratio, 3),
    )
    print(
        f"\nSAC update, Pendulum-v1 spaces, batch {BATCH}, 1 torch thread: "
        f"{median['ours']:.2f} ms, {MATMULS_PER_UPDATE} matmuls {median['floor']:.2f} ms: "
        f"update / floor {floor_ratio:.2f} (target <= {FLOOR_TARGET}); "
        f"SB3 train(1) {median['sb3']:.2f} ms, SB3 / ours {sb3_ratio:.2f}"
    )
    assert floor_ratio <= FLOOR_TARGET, (
        f"update / matmul floor = {floor_ratio:.2f} > {FLOOR_TARGET} "
        f"({median['ours']:.2f} vs {median['floor']:.2f} ms)"
    )


_MEMORY_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys
    import gymnasium as gym, numpy as np, torch
    from algorithms.sac import SAC, SACConfig

    def peak_rss_bytes():
        # This process's peak RSS. Not getrusage's ru_maxrss: on Linux a child starts with the
        # parent's (here pytest's) RSS as its ru_maxrss, and keeps it across exec.
        try:
            with open("/proc/self/status") as status:
                for line in status:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) * 1024  # kB
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux

    baseline = peak_rss_bytes()
    obs_space = gym.spaces.Box(-np.inf, np.inf, (39,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    algo = SAC(SACConfig(buffer_size=1_000_000), obs_space, action_space, 0, torch.device("cpu"))
    allocated = peak_rss_bytes()
    replay = algo.replay
    for name in ("obs", "action", "reward", "next_obs", "terminated"):
        getattr(replay, name)[...] = 1  # write every slot, as a run of 1e6 env steps does
    replay.size = replay.capacity
    algo.core.update(replay.sample(256))  # and hold optimiser state and one update's tensors
    full = peak_rss_bytes()
    json.dump({"baseline": baseline, "allocated": allocated, "full": full,
               "replay_nbytes": replay.nbytes}, sys.stdout)
    """
)


def test_sac_peak_memory_with_full_replay(benchmark: Any) -> None:
    result: dict[str, int] = {}

    def measure() -> None:
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT], capture_output=True, text=True, check=True
        )
        result.update(json.loads(out.stdout))

    benchmark.pedantic(measure, rounds=1, iterations=1)
    mib = 2**20
    figures = {
        "replay_nbytes_mib": round(result["replay_nbytes"] / mib, 1),
        "peak_rss_process_baseline_mib": round(result["baseline"] / mib, 1),
        "peak_rss_allocated_mib": round(result["allocated"] / mib, 1),
        "peak_rss_full_replay_mib": round(result["full"] / mib, 1),
    }
    benchmark.extra_info.update(obs_dim=39, action_dim=4, buffer_size=1_000_000, **figures)
    print(f"\nSAC memory, 39-d obs / 4-d action, 1e6 replay: {figures}")
    # The buffer is float32 obs/next_obs/action/reward and a bool flag: 333 bytes a transition.
    assert result["replay_nbytes"] == 1_000_000 * (4 * (39 + 39 + 4 + 1) + 1)
    assert result["full"] - result["baseline"] >= result["replay_nbytes"]
