"""Shared fixtures: an artifact store for the session, writing suite files, stopping a run at a
known step. The plain helpers the tests share are in `tests/helpers.py`."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

# One torch thread in tests: the same numbers whatever the core count, and no oversubscription.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One artifact store for the session's skill-based runs: the tiny datasets and skill models
    the SPiRL, ReSkill and DSR tests share are built once."""
    return tmp_path_factory.mktemp("artifacts")


@pytest.fixture
def stop_after_resets() -> Callable[[int], Callable[[], bool]]:
    """Makes a `should_stop` for `run_cell` that asks the run to stop at its (n + 1)-th episode
    reset (the harness polls it at every reset), to interrupt a run at a known step."""

    def make(n: int) -> Callable[[], bool]:
        resets = 0

        def should_stop() -> bool:
            nonlocal resets
            resets += 1
            return resets > n

        return should_stop

    return make


@pytest.fixture
def write_suite(tmp_path: Path) -> Callable[..., Path]:
    def write(content: dict[str, Any] | str, name: str = "suite.yaml") -> Path:
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path

    return write
