"""Where a run came from: code version, packages, interpreter, machine, seeds, config hash."""

from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import platform
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import torch

from benchmark.seeding import denormals_flushed

# Packages whose versions can change results; recorded when installed.
TRACKED_PACKAGES = (
    "skillbench",
    "torch",
    "numpy",
    "gymnasium",
    "mujoco",
    "metaworld",
    "robosuite",
    "gymnasium-robotics",
    "pydantic",
    "stable-baselines3",
    "ray",
)

REPO_ROOT = Path(__file__).resolve().parent.parent


def git_state(root: Path = REPO_ROOT) -> dict[str, Any]:
    """The commit SHA and whether tracked files differ from it (None where there is no git)."""

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", *args], cwd=root, capture_output=True, text=True, timeout=10, check=True
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip()

    sha = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if sha else None
    return {"sha": sha, "dirty": None if status is None else bool(status)}


def package_versions() -> dict[str, str]:
    versions = {}
    for name in TRACKED_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


def numerics_platform() -> str:
    """The CPU code paths a run's floats depend on, e.g. "AVX2-AuthenticAMD": torch's kernel set
    (AVX2, AVX512) and the CPU's vendor (MKL picks its matmul kernels by both). Two machines that
    differ here give the same seeded run with different last digits (docs/known-gaps.md)."""
    vendor = platform.processor() or "unknown"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("vendor_id"):
                vendor = line.split(":", 1)[1].strip()
                break
    return f"{torch.backends.cpu.get_cpu_capability()}-{vendor}"


def collect(seed: int, run_id: str, device: str) -> dict[str, Any]:
    """One session's provenance (a run resumed later gets one more session entry)."""
    return {
        "run_id": run_id,
        "config_hash": run_id,
        "seed": seed,
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "git": git_state(),
        "packages": package_versions(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "host": socket.gethostname(),
        "torch_threads": torch.get_num_threads(),
        "numerics": numerics_platform(),
        "flush_denormals": denormals_flushed(),
        "device": device,
    }
