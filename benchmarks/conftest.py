"""Shared fixtures of the benchmarks."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from benchmark import cost


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """One torch thread for the test: a benchmark suite runs one training per core."""
    with cost.one_torch_thread():
        yield
