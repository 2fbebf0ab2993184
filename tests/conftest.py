"""Shared fixtures: writing suite files, running the CLI in-process, reading run folders."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

# One torch thread in tests: the same numbers whatever the core count, and no oversubscription.
os.environ.setdefault("OMP_NUM_THREADS", "1")

SMALL_SAC = {
    "learning_starts": 200,
    "batch_size": 32,
    "hidden_sizes": [32, 32],
    "log_interval": 50,
}


def small_suite(**changes: Any) -> dict[str, Any]:
    """A valid suite that finishes in seconds: SAC on Pendulum, 600 steps."""
    suite: dict[str, Any] = {
        "name": "t",
        "tasks": ["gym/Pendulum-v1"],
        "algorithms": {"sac": dict(SMALL_SAC)},
        "seeds": [0],
        "budget": 600,
        "eval": {"interval": 200, "episodes": 2},
    }
    suite.update(changes)
    return suite


@pytest.fixture
def write_suite(tmp_path: Path) -> Callable[..., Path]:
    def write(content: dict[str, Any] | str, name: str = "suite.yaml") -> Path:
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path

    return write
