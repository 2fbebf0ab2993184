"""Skill-model training: throughput at the reference batch size, memory at the reference size.

- Throughput: segments per second of the whole training step (gather a batch of 128 H-step segments
  from the memory-mapped dataset, normalise, VAE + prior forward and backward, both optimiser steps)
  for the reskill and spirl presets, on a dataset shaped like the block dataset (obs 25, action 4).
  The baseline run alongside is the same step on a batch already in memory; their ratio is the cost
  of the data path (target: at least 0.8 of the compute-only rate).
- Memory: arrays of the reference size (ReSkill's 40,000 episodes; synthesised, 30 steps each, so
  1.2M steps: not collected) are written once; two spawn workers then open them memory-mapped at
  the same time, as parallel runs do, compute the normalisation statistics and train for a few
  iterations. Each reports its peak RSS (VmHWM), its peak private (anonymous) memory and its
  Shared_Clean pages (file pages it shares with the other worker); the baseline is a worker
  doing the same on a 400-episode dataset. Target: each worker's private memory above the
  baseline is under 25% of the dataset's size (the steps live once, in the shared page cache).

    pytest benchmarks/bench_skills.py --benchmark-only -s
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.skills.segments import SegmentData
from algorithms.skills.training import make_optimizer, to_tensors
from benchmark.artifacts.skill_training import open_segments
from benchmark.datasets.format import ACTIONS, EPISODE_BOUNDS, OBSERVATIONS

REFERENCE_EPISODES = 40_000
EPISODE_STEPS = 30
OBS_DIM, ACT_DIM, H, BATCH = 25, 4, 10, 128
THROUGHPUT_TARGET = 0.8
MEMORY_TARGET = 0.25


def write_arrays(folder: Path, episodes: int, seed: int = 0) -> int:
    """A dataset folder of `episodes` × EPISODE_STEPS steps (random values); returns its bytes."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    steps = episodes * EPISODE_STEPS
    obs = np.lib.format.open_memmap(folder / OBSERVATIONS, "w+", np.float32, (steps, OBS_DIM))
    for lo in range(0, steps, 1 << 18):
        hi = min(lo + (1 << 18), steps)
        obs[lo:hi] = rng.normal(size=(hi - lo, OBS_DIM))
    obs.flush()
    del obs
    np.save(folder / ACTIONS, rng.uniform(-1, 1, (steps, ACT_DIM)).astype(np.float32))
    ends = np.arange(1, episodes + 1, dtype=np.int64) * EPISODE_STEPS
    np.save(folder / EPISODE_BOUNDS, np.stack([ends - EPISODE_STEPS, ends], 1))
    return sum((folder / n).stat().st_size for n in (OBSERVATIONS, ACTIONS))


class Step:
    """One training step of a preset's skill model on a SegmentData."""

    def __init__(self, data: SegmentData, preset: str) -> None:
        torch.manual_seed(0)
        self.cfg = resolve_skill_config(preset)
        self.data = data
        self.model = SkillModel(data.obs_dim, data.act_dim, self.cfg).train()
        self.opt_vae = make_optimizer(self.cfg.optimizer, self.model.vae.parameters(), self.cfg.lr)
        self.opt_prior = make_optimizer(
            self.cfg.optimizer, self.model.prior.parameters(), self.cfg.prior_lr
        )
        self.starts = data.segment_starts(np.arange(data.episodes), H)
        self.rng = np.random.default_rng(0)
        self.generator = torch.Generator().manual_seed(0)

    def batch(self) -> tuple[torch.Tensor, torch.Tensor]:
        picked = self.starts[self.rng.integers(len(self.starts), size=BATCH)]
        return to_tensors(*self.data.gather(picked, H), self.model)

    def __call__(self, batch: tuple[torch.Tensor, torch.Tensor] | None = None) -> None:
        s, a = batch if batch is not None else self.batch()
        loss, z = self.model.vae.loss(s, a, self.generator)
        nll = self.model.prior.nll(z.detach(), s[:, 0])
        self.opt_vae.zero_grad(set_to_none=True)
        self.opt_prior.zero_grad(set_to_none=True)
        (loss.total + nll).backward()
        self.opt_vae.step()
        self.opt_prior.step()


def _rate(fn: Any, iterations: int) -> float:
    start = time.perf_counter()
    for _ in range(iterations):
        fn()
    return iterations * BATCH / (time.perf_counter() - start)


@pytest.fixture(scope="module")
def block_shaped(tmp_path_factory: pytest.TempPathFactory) -> SegmentData:
    folder = tmp_path_factory.mktemp("block_shaped")
    write_arrays(folder, 2000)
    return open_segments(folder)


@pytest.mark.parametrize("preset", ["reskill", "spirl"])
def test_training_throughput(benchmark: Any, block_shaped: SegmentData, preset: str) -> None:
    torch.set_num_threads(1)
    step = Step(block_shaped, preset)
    fixed = step.batch()
    for _ in range(5):  # warm up
        step()
    rates = {"pipeline": [], "compute_only": []}
    for _ in range(3):  # interleaved rounds
        rates["pipeline"].append(_rate(step, 30))
        rates["compute_only"].append(_rate(lambda: step(fixed), 30))
    benchmark.pedantic(step, rounds=20, iterations=1)
    pipeline, compute = max(rates["pipeline"]), max(rates["compute_only"])
    benchmark.extra_info.update(
        {
            "preset": preset,
            "batch_size": BATCH,
            "torch_threads": 1,
            "segments_per_s": round(pipeline),
            "compute_only_segments_per_s": round(compute),
            "ratio": round(pipeline / compute, 3),
        }
    )
    print(
        f"\n{preset}: {pipeline:.0f} segments/s (compute only {compute:.0f}, ratio "
        f"{pipeline / compute:.2f}) at batch {BATCH}, 1 thread"
    )
    assert pipeline / compute >= THROUGHPUT_TARGET


def _memory_worker(folder: str, barrier: Any, iterations: int) -> dict[str, float]:
    torch.set_num_threads(1)
    data = open_segments(folder)
    barrier.wait()
    mean, std = data.observation_stats(np.arange(data.episodes))
    step = Step(data, "reskill")
    step.model.set_normalization(torch.as_tensor(mean).float(), torch.as_tensor(std).float())
    anon_peak = 0.0
    for _ in range(iterations):
        step()
        anon_peak = max(anon_peak, _status_kib("RssAnon"))
    barrier.wait()  # both workers hold their maps while the other measures
    rollup = Path("/proc/self/smaps_rollup").read_text()
    shared = sum(
        int(line.split()[1]) for line in rollup.splitlines() if line.startswith("Shared_Clean")
    )
    return {
        "peak_rss_mib": _status_kib("VmHWM") / 1024,
        "anon_peak_mib": anon_peak / 1024,
        "shared_clean_mib": shared / 1024,
    }


def _status_kib(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1])
    return 0.0


def _two_workers(folder: Path, iterations: int = 20) -> list[dict[str, float]]:
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(2)
        with ctx.Pool(2) as pool:
            jobs = [
                pool.apply_async(_memory_worker, (str(folder), barrier, iterations))
                for _ in range(2)
            ]
            return [job.get(timeout=600) for job in jobs]


def test_peak_memory_reference_size(benchmark: Any, tmp_path: Path) -> None:
    size = write_arrays(tmp_path / "reference", REFERENCE_EPISODES)
    write_arrays(tmp_path / "small", 400)
    result: dict[str, Any] = {}

    def measure() -> None:
        result["baseline"] = _two_workers(tmp_path / "small")
        result["reference"] = _two_workers(tmp_path / "reference")

    benchmark.pedantic(measure, rounds=1, iterations=1)
    base_anon = max(r["anon_peak_mib"] for r in result["baseline"])
    extra = [r["anon_peak_mib"] - base_anon for r in result["reference"]]
    info = {
        "dataset_mib": round(size / 2**20, 1),
        "episodes": REFERENCE_EPISODES,
        "steps": REFERENCE_EPISODES * EPISODE_STEPS,
        "workers": result["reference"],
        "baseline_workers": result["baseline"],
        "private_extra_mib_per_worker": [round(e, 1) for e in extra],
        "private_extra_fraction_of_dataset": round(max(extra) / (size / 2**20), 3),
        "shared_extra_mib_per_worker": [
            round(r["shared_clean_mib"] - b["shared_clean_mib"], 1)
            for r, b in zip(result["reference"], result["baseline"], strict=True)
        ],
    }
    benchmark.extra_info.update(info)
    print("\n" + json.dumps(info, indent=1))
    assert max(extra) < MEMORY_TARGET * size / 2**20
    os.sync()
