"""Where two nested states first differ, and what differs between two run folders' rows."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def first_difference(saved: Any, restored: Any, path: str = "state") -> str | None:
    """Where two nested states (dicts, lists, tuples, tensors, arrays, scalars) first differ.

    Args:
        saved: the state as saved.
        restored: the state to compare with it.
        path: the name of the top level in the answer.

    Returns:
        None when they are equal (NaN equals NaN; a list equals a tuple of equal items), else
        the first differing key path and how it differs, e.g.
        `state['optimizer']['state'][0]['exp_avg']: values differ (first at index (0, 1): ...)`.
    """
    import numpy as np
    import torch

    if isinstance(saved, Mapping) or isinstance(restored, Mapping):
        if not (isinstance(saved, Mapping) and isinstance(restored, Mapping)):
            return f"{path}: a {type(saved).__name__} vs a {type(restored).__name__}"
        missing = [k for k in saved if k not in restored]
        extra = [k for k in restored if k not in saved]
        if missing or extra:
            return f"{path}: keys only saved {missing!r}, only restored {extra!r}"
        for key in saved:
            found = first_difference(saved[key], restored[key], f"{path}[{key!r}]")
            if found is not None:
                return found
        return None
    arrays = (torch.Tensor, np.ndarray)
    if isinstance(saved, arrays) or isinstance(restored, arrays):
        return _array_difference(saved, restored, path)
    if isinstance(saved, list | tuple) or isinstance(restored, list | tuple):
        if not (isinstance(saved, list | tuple) and isinstance(restored, list | tuple)):
            return f"{path}: a {type(saved).__name__} vs a {type(restored).__name__}"
        if len(saved) != len(restored):
            return f"{path}: length {len(saved)} vs {len(restored)}"
        for i, (a, b) in enumerate(zip(saved, restored, strict=True)):
            found = first_difference(a, b, f"{path}[{i}]")
            if found is not None:
                return found
        return None
    if _same_scalar(saved, restored):
        return None
    return f"{path}: saved {_short(saved)}, restored {_short(restored)}"


def _array_difference(saved: Any, restored: Any, path: str) -> str | None:
    """How two tensors or arrays differ (shape, dtype, values), or None."""
    import numpy as np
    import torch

    def as_numpy(value: Any) -> Any:
        if isinstance(value, torch.Tensor):
            return value.detach().cpu().numpy()
        return np.asarray(value)

    a, b = as_numpy(saved), as_numpy(restored)
    if a.shape != b.shape:
        return f"{path}: shape {tuple(a.shape)} vs {tuple(b.shape)}"
    if a.dtype != b.dtype:
        return f"{path}: dtype {a.dtype} vs {b.dtype}"
    nan_equal = a.dtype.kind in "fc"
    if np.array_equal(a, b, equal_nan=nan_equal):
        return None
    unequal = ~((a == b) | (np.isnan(a) & np.isnan(b))) if nan_equal else a != b
    index = tuple(int(i) for i in np.argwhere(unequal)[0]) if a.ndim else ()
    return (
        f"{path}: values differ ({int(unequal.sum())} of {a.size}; first at index {index}: "
        f"saved {_short(a[index].item())}, restored {_short(b[index].item())})"
    )


def _same_scalar(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    try:
        return bool(a == b)
    except Exception:  # an object without a truth value for ==
        return repr(a) == repr(b)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# ---- run rows ----------------------------------------------------------------------------


def row_differences(reference: Path, other: Path, limit: int = 3) -> list[str]:
    """What differs between two run folders' rows: evals.csv (every column but wall_time),
    episodes.csv (extras included) and diagnostics.jsonl (the training diagnostics).

    Args:
        reference: the run folder to compare with.
        other: the run folder compared.
        limit: at most this many differences per file.

    Returns:
        One line per difference (empty: the same rows).
    """
    from benchmark.store import RunFolder, read_episode_rows, read_eval_rows

    ref, oth = RunFolder(reference), RunFolder(other)
    out: list[str] = []
    evals = [_without_wall_time(r) for r in read_eval_rows(ref.evals)]
    out += _list_differences("evals.csv", evals, [_without_wall_time(r) for r in _rows(oth)])
    episodes = _list_differences(
        "episodes.csv", read_episode_rows(ref.episodes), read_episode_rows(oth.episodes)
    )
    out += episodes[:limit]
    out += _list_differences("diagnostics.jsonl", _lines(ref.diagnostics), _lines(oth.diagnostics))[
        :limit
    ]
    return out


def _rows(run: Any) -> list[dict[str, float]]:
    from benchmark.store import read_eval_rows

    return read_eval_rows(run.evals) if run.evals.exists() else []


def _without_wall_time(row: Mapping[str, float]) -> dict[str, float]:
    return {k: v for k, v in row.items() if k != "wall_time"}


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def _row_difference(expected: Any, got: Any) -> str:
    """Two differing rows: the columns that differ (of a mapping), else both rows."""
    if isinstance(expected, Mapping) and isinstance(got, Mapping):
        keys = [k for k in {**expected, **got} if first_difference(expected.get(k), got.get(k))]
        where = f"(step {expected.get('step')}) " if "step" in expected else ""
        return where + ", ".join(
            f"{k} expected {_short(expected.get(k))}, got {_short(got.get(k))}" for k in keys
        )
    return f"expected {_short(expected)}, got {_short(got)}"


def _list_differences(what: str, expected: Sequence[Any], got: Sequence[Any]) -> list[str]:
    """The rows of `got` that differ from `expected` (by position), and a length difference."""
    out = [
        f"{what} row {i + 1}: {_row_difference(a, b)}"
        for i, (a, b) in enumerate(zip(expected, got, strict=False))
        if first_difference(a, b) is not None
    ]
    if len(expected) != len(got):
        out.append(f"{what}: {len(expected)} rows expected, {len(got)} written")
    return out
