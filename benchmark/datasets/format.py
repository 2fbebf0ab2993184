"""The on-disk format of a demonstration dataset: its files, their columns, write, read, verify.

Every dataset folder (a collected family's artifact, the tests' synthetic data, a cost probe's
scratch data) is written by `write_dataset` and read by `read_dataset` or `open_steps`:

| file | content |
|---|---|
| `observations.npy` | float32 (steps, obs_dim): the observation before each action |
| `actions.npy` | float32 (steps, act_dim): the action taken |
| `episode_bounds.npy` | int64 (episodes, 2): [start, end) step rows of each episode, in order |
| `episode_info.npy` | int64 (episodes, 3): `INFO_COLUMNS` of each episode |
| `metadata.json` | what the writer says about the data (a collected one: its key and counts) |

The steps of all episodes lie back to back in the step arrays, so a reader may map them
(`open_steps`) and slice an episode's rows without loading the rest.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_VERSION = 1
"""The layout above. Version-1 folders do not record it (they predate it, and their bytes are
content-addressed); a later layout writes `format_version` into metadata.json, and `read_dataset`
refuses a version it does not know."""
OBSERVATIONS = "observations.npy"
ACTIONS = "actions.npy"
EPISODE_BOUNDS = "episode_bounds.npy"
EPISODE_INFO = "episode_info.npy"
METADATA = "metadata.json"
INFO_COLUMNS = ("episode index", "controller index", "success")
"""The columns of `episode_info.npy`."""


class InvalidDataset(ValueError):
    """A dataset folder whose files do not have the layout above."""


@dataclass(frozen=True)
class Episode:
    """One demonstration: its `INFO_COLUMNS` and its steps."""

    index: int
    """The episode's index in its collection (dropped episodes leave gaps)."""
    controller: int
    """Which of the family's controllers acted (0 when it has one)."""
    success: bool
    """Whether the controller reported success before the episode ended."""
    observations: np.ndarray
    """(steps, obs_dim): the observation before each action."""
    actions: np.ndarray
    """(steps, act_dim): the action taken."""


@dataclass(frozen=True)
class Demonstrations:
    """What a data family collected: the kept episodes and what to record about them."""

    episodes: Sequence[Episode]
    """The kept episodes, in the order they are stored."""
    obs_dim: int
    """Observation size (the shape of the arrays when no episode was kept)."""
    act_dim: int
    """Action size (likewise)."""
    metadata: Mapping[str, Any] = field(default_factory=dict)
    """The content of metadata.json."""


@dataclass(frozen=True)
class Dataset:
    """A dataset folder's arrays and metadata, as `read_dataset` gives them."""

    observations: np.ndarray
    actions: np.ndarray
    episode_bounds: np.ndarray
    episode_info: np.ndarray
    metadata: dict[str, Any]


def describe_files(observations: str, actions: str, act_dim: int) -> dict[str, str]:
    """The files' layout in words, for a family's metadata.json.

    Args:
        observations: what an observation row holds, e.g. "observation + goal before each action".
        actions: what an action row holds.
        act_dim: the action size.

    Returns:
        File name -> "dtype (shape): meaning".
    """
    return {
        OBSERVATIONS: f"float32 (steps, obs_dim): {observations}",
        ACTIONS: f"float32 (steps, {act_dim}): {actions}",
        EPISODE_BOUNDS: "int64 (episodes, 2): [start, end) step rows per kept episode",
        EPISODE_INFO: f"int64 (episodes, 3): {', '.join(INFO_COLUMNS)}",
    }


def write_dataset(folder: Path | str, data: Demonstrations, *, indent: int | None = 2) -> None:
    """Write `data` into `folder` (created if missing) in the layout above.

    Args:
        folder: the dataset folder.
        data: the episodes and the metadata to write.
        indent: metadata.json's indentation (None: one line).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    kept = data.episodes
    lengths = np.array([len(ep.actions) for ep in kept], dtype=np.int64)
    ends = np.cumsum(lengths)
    bounds = np.stack([ends - lengths, ends], axis=1) if len(kept) else np.zeros((0, 2), np.int64)
    obs = (
        np.concatenate([ep.observations for ep in kept])
        if kept
        else np.zeros((0, data.obs_dim), np.float32)
    )
    act = (
        np.concatenate([ep.actions for ep in kept])
        if kept
        else np.zeros((0, data.act_dim), np.float32)
    )
    info = np.array(
        [[ep.index, ep.controller, int(ep.success)] for ep in kept], dtype=np.int64
    ).reshape(-1, len(INFO_COLUMNS))
    np.save(folder / OBSERVATIONS, np.ascontiguousarray(obs, dtype=np.float32))
    np.save(folder / ACTIONS, np.ascontiguousarray(act, dtype=np.float32))
    np.save(folder / EPISODE_BOUNDS, bounds.astype(np.int64))
    np.save(folder / EPISODE_INFO, info)
    text = json.dumps(dict(data.metadata), sort_keys=True, indent=indent) + "\n"
    (folder / METADATA).write_text(text)
    verify_dataset(folder)


@dataclass(frozen=True)
class Steps:
    """A dataset's step arrays (memory-mapped, read-only) and its episode bounds."""

    observations: np.ndarray
    actions: np.ndarray
    episode_bounds: np.ndarray


def open_steps(folder: Path | str) -> Steps:
    """The step arrays of a dataset folder, memory-mapped read-only (parallel readers share the
    page cache instead of holding a copy each), and its episode bounds."""
    folder = Path(folder)
    return Steps(
        np.load(folder / OBSERVATIONS, mmap_mode="r"),
        np.load(folder / ACTIONS, mmap_mode="r"),
        np.load(folder / EPISODE_BOUNDS),
    )


def read_dataset(folder: Path | str) -> Dataset:
    """A dataset folder's arrays (loaded) and metadata.

    Raises:
        InvalidDataset: the folder's layout is not this format's.
    """
    folder = Path(folder)
    verify_dataset(folder)
    metadata = json.loads((folder / METADATA).read_text())
    return Dataset(
        np.load(folder / OBSERVATIONS),
        np.load(folder / ACTIONS),
        np.load(folder / EPISODE_BOUNDS),
        np.load(folder / EPISODE_INFO),
        metadata,
    )


def verify_dataset(folder: Path | str) -> None:
    """Check a dataset folder's layout: the files exist with their dtypes and shapes, the episodes
    tile the step rows in order, and the format version is known. Reads only the arrays' headers,
    the bounds and the metadata.

    Raises:
        InvalidDataset: naming the first problem found.
    """
    folder = Path(folder)
    missing = [
        name
        for name in (OBSERVATIONS, ACTIONS, EPISODE_BOUNDS, EPISODE_INFO, METADATA)
        if not (folder / name).is_file()
    ]
    if missing:
        raise InvalidDataset(f"{folder}: missing {', '.join(missing)}")
    version = json.loads((folder / METADATA).read_text()).get("format_version", 1)
    if version != FORMAT_VERSION:
        raise InvalidDataset(f"{folder}: format version {version!r}, expected {FORMAT_VERSION}")
    steps = open_steps(folder)
    info = np.load(folder / EPISODE_INFO, mmap_mode="r")
    bounds = steps.episode_bounds
    expected = (
        (OBSERVATIONS, steps.observations, np.float32, 2),
        (ACTIONS, steps.actions, np.float32, 2),
        (EPISODE_BOUNDS, bounds, np.int64, 2),
        (EPISODE_INFO, info, np.int64, 2),
    )
    for name, array, dtype, ndim in expected:
        if array.dtype != dtype or array.ndim != ndim:
            raise InvalidDataset(f"{folder}: {name} is {array.dtype} {array.shape}, not {dtype}")
    rows = len(steps.observations)
    if len(steps.actions) != rows:
        raise InvalidDataset(f"{folder}: {rows} observations but {len(steps.actions)} actions")
    if bounds.shape[1] != 2 or info.shape != (len(bounds), len(INFO_COLUMNS)):
        raise InvalidDataset(f"{folder}: bounds {bounds.shape} and info {info.shape} disagree")
    starts = np.concatenate([[0], bounds[:-1, 1]]) if len(bounds) else bounds[:, 0]
    ends = bounds[-1, 1] if len(bounds) else 0
    if not (bounds[:, 0] == starts).all() or (bounds[:, 1] < bounds[:, 0]).any() or ends != rows:
        raise InvalidDataset(f"{folder}: episode bounds do not tile the {rows} step rows in order")
