"""`python -m benchmark check ALGORITHM [--task T] [--preset P] [--set KEY=VALUE ...]`: does an
algorithm keep the contract the harness relies on (`algorithms/base.py`)?

Gymnasium's `check_env` is the model: one call, before any long run, that tries every promise on
a small task and says which ones hold. It runs the algorithm through the harness's own machinery
(`validate_suite` and `expand` on a one-cell suite, `run_cell`, the artifact store) for a few
hundred env steps, with a small config (`SMALL_CONFIGS` for the built-ins, the defaults or
`--set` for a plugin) and, for a skill-based algorithm, a tiny skill model (`TINY_SKILL_MODELS`),
and checks:

- config: every field documented, unknown keys rejected, the defaults (and per-task defaults)
  valid, the entry's preset valid against the config;
- seeding: two runs of one seed give identical rows (evals.csv but its wall time, episodes.csv,
  diagnostics.jsonl); another seed gives other rows and another state at construction;
- budget: training stops at exactly the budget, evaluations fall at every interval;
- resume: a run stopped at a checkpoint (`should_stop`) and resumed gives the rows of the
  uninterrupted run, and so does one killed with SIGKILL after a checkpoint and resumed in a
  fresh process (the checkpoint read by an interpreter that never saw the run);
- state: after `load_state_dict(saved)` on a freshly built algorithm, `state_dict()` equals the
  saved checkpoint's state, nested tensors, arrays and scalars alike (optimisers, RNG streams);
- skills (skill-based algorithms): the skill model the run loaded (its provenance's `skill_model`
  hash and weight digests) is the artifact its config names.

Exit status: 0 when every check passes, 1 when one fails (each is listed with what differed), 2
for bad input (an unknown algorithm, task or skill preset, a bad `--set`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from algorithms.plugins import UnknownNameError
from algorithms.registry import AlgorithmEntry, get_algorithm
from benchmark.resolved import ResolvedRun

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

SKILL_TASK = "reskill/place_multigoal"
"""The task a skill-based algorithm is checked on (its data family builds a tiny model fast)."""
FLAT_TASK = "gym/Pendulum-v1"
"""The task any other algorithm is checked on."""

_TINY_HIERARCHICAL = {
    "hl_steps_per_epoch": 6,
    "hidden_sizes": [16, 16],
    "train_pi_iters": 5,
    "train_v_iters": 5,
}
SMALL_CONFIGS: dict[str, dict[str, Any]] = {
    # SAC: updates from step 100 on, small networks and batches
    "sac": {"learning_starts": 100, "batch_size": 32, "hidden_sizes": [32, 32], "log_interval": 50},
    # SPiRL: 3 warm-up skills, small critics and batches, a diagnostic every 2 skills
    "spirl": {
        "warmup_hl_steps": 3,
        "batch_size": 16,
        "critic_hidden_sizes": [32, 32],
        "log_interval": 2,
    },
    # the on-policy hierarchical family: a 6-skill epoch, small networks, few PPO iterations
    **{
        name: dict(_TINY_HIERARCHICAL)
        for name in (
            "reskill",
            "dsr",
            "direct_refinement",
            "direct_refinement_decoder",
            "no_refinement",
        )
    },
}
"""The one place the check knows any algorithm: config values that make a built-in algorithm's
check take seconds (its updates start early and are small). A plugin is checked with its
defaults, or with `--set`."""

_TINY_SKILL_DATA = {
    "dataset_episodes": 12,
    "epochs": 1,
    "batch_size": 16,
    "validation_segments": 50,
    "encoder_hidden": 32,
    "decoder_hidden": [32, 32],
}
TINY_SKILL_MODELS: dict[str, dict[str, Any]] = {
    "reskill": {**_TINY_SKILL_DATA, "flow_hidden": 32},
    "spirl": {**_TINY_SKILL_DATA, "prior_hidden": 32, "prior_layers": 2},
    "spirl_open_loop": {
        **_TINY_SKILL_DATA,
        "decoder_hidden": [32],
        "prior_hidden": 32,
        "prior_layers": 2,
    },
}
"""Skill-model overrides per skill preset (`algorithms.skills.config.PRESETS`) that build in
seconds: 12 demonstrations, one epoch, small networks. The tests use the same values, so that
their session's artifact store builds each model once."""

RUN_TIMEOUT_S = 600.0
"""A run of the check that takes longer is stopped as failed (an algorithm that never stops)."""


class BadInput(ValueError):
    """The check cannot start: an unknown name or a bad override (the message says which)."""


class RunTimeout(Exception):
    """A run of the check took longer than its time limit (recorded as the run's failure)."""


# ---- results -----------------------------------------------------------------------------


@dataclass
class CheckResult:
    """One promise, checked."""

    name: str
    """A short id, `area/what` (e.g. `resume/stopped`)."""
    title: str
    """What was promised, in words."""
    problems: list[str] = field(default_factory=list)
    """What differed (empty: passed)."""

    @property
    def passed(self) -> bool:
        return not self.problems


def _result(name: str, title: str, problems: Sequence[str]) -> CheckResult:
    return CheckResult(name, title, list(problems))


# ---- nested state comparison -------------------------------------------------------------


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


# ---- the subject: one small cell per seed ------------------------------------------------


@dataclass
class Subject:
    """What is checked: an algorithm entry on a task, as two cells (seeds 0 and 1) of a small
    validated suite, with the folders its runs go to."""

    entry: AlgorithmEntry
    task: str
    cells: tuple[ResolvedRun, ResolvedRun]
    overrides: dict[str, Any]
    scratch: Path
    artifacts: Path
    timeout_s: float

    @property
    def cell(self) -> ResolvedRun:
        return self.cells[0]

    def folder(self, label: str, seed_index: int = 0) -> Path:
        """The run folder of one run of the check (each in a results folder of its own)."""
        return self.scratch / label / self.cells[seed_index].folder_name


def default_budget(horizon: int) -> tuple[int, int]:
    """(budget, eval interval) of the check on a task: two episodes at least, 200 env steps at
    least, evaluated at steps 0, budget / 2 and budget."""
    budget = max(2 * horizon, 200)
    return budget, max(1, budget // 2)


def make_subject(
    name: str,
    *,
    task: str | None = None,
    preset: str | None = None,
    set_values: Sequence[str] = (),
    budget: int | None = None,
    scratch: Path,
    artifacts: Path,
    timeout_s: float = RUN_TIMEOUT_S,
) -> Subject:
    """The small suite an algorithm is checked with, validated and expanded by the harness.

    Args:
        name: the algorithm's registry name.
        task: the task (default: `SKILL_TASK` for a skill-based algorithm, else `FLAT_TASK`).
        preset: the skill preset of a skill-based algorithm (default: its config's).
        set_values: `KEY=VALUE` overrides of the algorithm's config (VALUE is YAML).
        budget: env steps per run (default: `default_budget`).
        scratch: where the runs go.
        artifacts: the artifact store.
        timeout_s: the time limit of each run.

    Returns:
        The subject.

    Raises:
        BadInput: an unknown algorithm, task or preset, or an override that does not validate.
    """
    from benchmark.plan import expand
    from benchmark.spec import SuiteError, parse_set, validate_suite
    from benchmark.tasks import get_task

    try:
        entry = get_algorithm(name)
    except UnknownNameError as error:
        raise BadInput(str(error)) from None
    task = task or (SKILL_TASK if entry.cls.needs_skills else FLAT_TASK)
    try:
        spec = get_task(task)
    except UnknownNameError as error:
        raise BadInput(str(error)) from None
    except Exception as error:  # a task family that cannot build this name says why
        raise BadInput(f"task {task!r} cannot be used: {error}") from None
    overrides = _small_overrides(entry, task, preset)
    steps, interval = default_budget(spec.horizon)
    if budget is not None:
        steps, interval = budget, max(1, budget // 2)
    raw: dict[str, Any] = {
        "name": "check",
        "tasks": [task],
        "algorithms": {name: overrides},
        "seeds": [0, 1],
        "budget": steps,
        "eval": {"interval": interval, "episodes": 1},
        "checkpoint": {"interval": 1},  # at every episode start after the first
    }
    try:
        assignments = [
            (["algorithms", name, *path], value, text)
            for path, value, text in parse_set(set_values)
        ]
        from benchmark.spec import apply_set

        apply_set(raw, assignments, "check")
        suite = validate_suite(raw, "check", assignments)
    except SuiteError as error:
        raise BadInput(str(error)) from None
    first, second = expand(suite)
    return Subject(
        entry,
        task,
        (first, second),
        dict(raw["algorithms"][name]),
        scratch,
        artifacts,
        timeout_s,
    )


def _small_overrides(entry: AlgorithmEntry, task: str, preset: str | None) -> dict[str, Any]:
    """`SMALL_CONFIGS`' values for a built-in, and a tiny skill model for a skill-based one.

    Raises:
        BadInput: `preset` is not a skill preset, or the algorithm takes no skill model.
    """
    from algorithms.skills.config import PRESETS, SkillSelection, preset_names

    overrides = dict(SMALL_CONFIGS.get(entry.name, {}))
    if not entry.cls.needs_skills:
        if preset is not None:
            raise BadInput(f"--preset: {entry.name!r} takes no skill model")
        return overrides
    if preset is not None and preset not in PRESETS:
        import difflib

        close = difflib.get_close_matches(preset, preset_names(), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise BadInput(
            f"--preset: unknown skill preset {preset!r} (choose from "
            f"{', '.join(preset_names())}){hint}"
        )
    if "skills" in entry.preset:
        return overrides
    defaults = entry.make_config({}, task)
    selection = getattr(defaults, "skills", None)
    chosen = preset or (selection.preset if isinstance(selection, SkillSelection) else "reskill")
    overrides["skills"] = {"preset": chosen, "overrides": dict(TINY_SKILL_MODELS.get(chosen, {}))}
    return overrides


# ---- config checks -----------------------------------------------------------------------


def check_config_documented(entry: AlgorithmEntry) -> CheckResult:
    """Every config field (and every field of a nested config model) has a description.

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result, naming each undocumented field.
    """
    missing = [f"{path} has no description" for path in _undocumented(entry.config_class, "")]
    hint = ["write its one-line doc as a string literal under the field"] if missing else []
    return _result("config/documented", "every config field has a description", missing + hint)


def _undocumented(model: type[BaseModel], prefix: str) -> list[str]:
    out = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        if not (info.description or "").strip():
            out.append(path)
        nested = _model_of(info.annotation)
        if nested is not None:
            out += _undocumented(nested, f"{path}.")
    return out


def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_of(arg)
        if found is not None:
            return found
    return None


UNKNOWN_KEY = "not_a_config_field"


def check_config_forbids_extra(entry: AlgorithmEntry) -> CheckResult:
    """The config rejects unknown keys (`extra="forbid"`, as `AlgorithmConfig` sets it).

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result.
    """
    problems = []
    if entry.config_class.model_config.get("extra") != "forbid":
        problems.append(
            f"{entry.config_class.__name__}.model_config has extra="
            f"{entry.config_class.model_config.get('extra')!r}: derive it from AlgorithmConfig"
        )
    try:
        entry.make_config({UNKNOWN_KEY: 1})
    except ValidationError:
        pass
    else:
        problems.append(f"an unknown key {UNKNOWN_KEY!r} was accepted (a typo would be ignored)")
    return _result("config/extra-forbidden", "unknown config keys are rejected", problems)


def check_config_defaults_valid(entry: AlgorithmEntry, task: str) -> CheckResult:
    """The defaults (and each per-task default) validate, and round-trip through JSON (as a
    run's config.yaml stores them).

    Args:
        entry: the algorithm's registry entry.
        task: the check's task.

    Returns:
        The result.
    """
    problems = []
    for where in [None, task, *entry.task_defaults]:
        label = "the defaults" if where is None else f"the defaults on {where}"
        try:
            config = entry.make_config({}, where)
            again = entry.config_class.model_validate(config.model_dump(mode="json"))
        except (ValidationError, ValueError) as error:
            problems.append(f"{label} do not validate: {' '.join(str(error).split())}")
            continue
        if again != config:
            problems.append(f"{label} change in a JSON round trip: {config!r} vs {again!r}")
    return _result(
        "config/defaults-valid", "the defaults validate and round-trip through JSON", problems
    )


def check_preset_valid(entry: AlgorithmEntry) -> CheckResult:
    """The entry's preset (`entry.preset`) names config fields and validates against the config.

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result.
    """
    fields = entry.config_class.model_fields
    problems = [
        f"preset key {key!r} is not a config field" for key in entry.preset if key not in fields
    ]
    if not problems:
        try:
            entry.config_class.model_validate(dict(entry.preset))
        except ValidationError as error:
            problems.append(f"the preset does not validate: {' '.join(str(error).split())}")
    return _result(
        "config/preset-valid", "the entry's preset validates against the config", problems
    )


# ---- runs --------------------------------------------------------------------------------


@dataclass
class Run:
    """One run of the check: its folder and how it ended."""

    folder: Path
    status: str
    reason: str = ""
    resets: int = 0
    """Episode starts the harness saw (calls of `should_stop`)."""

    @property
    def ok(self) -> bool:
        return self.status == "done"

    def why(self) -> str:
        return f"{self.status}" + (f": {self.reason}" if self.reason else "")


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Raise `RunTimeout` in the block after `seconds` (main thread only; elsewhere no limit)."""
    import threading

    if threading.current_thread() is not threading.main_thread() or seconds <= 0:
        yield
        return

    def expire(signum: int, frame: Any) -> None:
        raise RunTimeout(f"the run took longer than {seconds:g} s (does train() return?)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_once(
    subject: Subject,
    label: str,
    seed_index: int = 0,
    should_stop: Callable[[], bool] | None = None,
) -> Run:
    """Run (or resume) one cell of the subject with `run_cell`, counting its episode starts.

    Args:
        subject: what is checked.
        label: the run's results folder under the scratch folder.
        seed_index: 0 for seed 0, 1 for the other seed.
        should_stop: asked at every episode start (default: never stop).

    Returns:
        How the run ended.
    """
    from benchmark.runner import RunOptions, run_cell

    resets = 0

    def counting_stop() -> bool:
        nonlocal resets
        resets += 1
        return should_stop() if should_stop is not None else False

    folder = subject.folder(label, seed_index)
    with _time_limit(subject.timeout_s):
        result = run_cell(
            subject.cells[seed_index],
            folder,
            should_stop=counting_stop,
            options=RunOptions(artifacts=subject.artifacts),
        )
    return Run(folder, result.status, result.reason, resets)


def build_fresh(subject: Subject, folder: Path, seed_index: int = 0) -> Any:
    """The algorithm as the runner builds it for a run (seeded, with its skill model), before it
    trains or loads anything.

    Args:
        subject: what is checked.
        folder: a run folder of the subject (its results folder keeps the skill model's copy).
        seed_index: which seed.

    Returns:
        The algorithm.
    """
    import torch

    from benchmark.runner import RunOptions, _Session
    from benchmark.store import RunFolder

    # The runner's own build (seeding, envs, skill model), not a copy of it.
    session = _Session(
        subject.cells[seed_index],
        RunFolder(folder),
        None,
        lambda: False,
        RunOptions(artifacts=subject.artifacts),
    )
    session._build(torch.device("cpu"))
    return session.algo


def check_same_seed(reference: Run, again: Run) -> CheckResult:
    """Two runs of one seed give identical rows.

    Args:
        reference: the first run of seed 0.
        again: the second.

    Returns:
        The result.
    """
    title = "two runs of one seed give identical rows"
    if not (reference.ok and again.ok):
        return _result("seeding/same-seed", title, _not_finished(reference, again))
    return _result("seeding/same-seed", title, row_differences(reference.folder, again.folder))


def check_other_seed(subject: Subject, reference: Run, other: Run) -> CheckResult:
    """Another seed gives other rows and another algorithm state at construction (an algorithm
    that seeds its own RNG streams from its seed).

    Args:
        subject: what is checked.
        reference: the run of seed 0.
        other: the run of seed 1.

    Returns:
        The result.
    """
    title = "another seed gives other rows and another initial state"
    if not (reference.ok and other.ok):
        return _result("seeding/other-seed", title, _not_finished(reference, other))
    problems = []
    if not row_differences(reference.folder, other.folder):
        problems.append("seeds 0 and 1 wrote the same rows")
    first = build_fresh(subject, reference.folder, 0).state_dict()
    second = build_fresh(subject, other.folder, 1).state_dict()
    if first_difference(first, second) is None:
        problems.append(
            "state_dict() right after construction is the same for seeds 0 and 1: seed the "
            "algorithm's RNG streams (and weights) from its `seed`"
        )
    return _result("seeding/other-seed", title, problems)


def check_budget(subject: Subject, reference: Run) -> CheckResult:
    """Training stops at exactly the budget; evaluations fall at step 0, every interval and the
    budget; no episode row lies past the budget.

    Args:
        subject: what is checked.
        reference: the run of seed 0.

    Returns:
        The result.
    """
    from benchmark.store import read_episode_rows, read_eval_rows, read_json

    cell = subject.cell
    title = (
        f"training stops at exactly {cell.budget} env steps, evaluations every {cell.eval.interval}"
    )
    if not reference.ok:
        return _result("budget/exact", title, [f"the run {reference.why()}"])
    problems = []
    done = read_json(reference.folder / "done.json")
    if done["steps"] != cell.budget:
        problems.append(f"the run took {done['steps']} env steps, not {cell.budget}")
    expected = sorted({*range(0, cell.budget, cell.eval.interval), cell.budget})
    steps = [int(r["step"]) for r in read_eval_rows(reference.folder / "evals.csv")]
    if steps != expected:
        problems.append(f"evaluated at steps {steps}, expected {expected}")
    episodes = read_episode_rows(reference.folder / "episodes.csv")
    late = [r for r in episodes if float(r["step"] or 0) > cell.budget]
    if late:
        problems.append(f"{len(late)} episode rows past the budget, first {late[0]}")
    return _result("budget/exact", title, problems)


def check_stopped_resume(subject: Subject, reference: Run) -> tuple[CheckResult, CheckResult]:
    """A run stopped at an episode start in its middle (`should_stop`: the harness checkpoints
    there) and resumed gives the rows of the uninterrupted run; on the checkpoint it left, the
    state round trip is checked too (`check_state_round_trip`).

    Args:
        subject: what is checked.
        reference: the uninterrupted run of seed 0.

    Returns:
        The resume result and the state round trip's result.
    """
    from benchmark.store import RunFolder, read_json

    title = "a run stopped at a checkpoint and resumed gives the same rows"
    state_title = "load_state_dict(state_dict()) restores the saved state"
    if not reference.ok:
        problems = _not_finished(reference)
        return _result("resume/stopped", title, problems), _result(
            "state/round-trip", state_title, problems
        )
    if reference.resets < 2:
        problems = [f"the run had {reference.resets} episode start(s): raise --budget"]
        return _result("resume/stopped", title, problems), _result(
            "state/round-trip", state_title, problems
        )
    stop_at = reference.resets // 2 + 1  # an episode start in the middle of the run
    calls = 0

    def stop() -> bool:
        nonlocal calls
        calls += 1
        return calls >= stop_at

    first = run_once(subject, "stopped", should_stop=stop)
    run = RunFolder(first.folder)
    checkpoint = run.load_checkpoint() if first.status == "interrupted" else None
    if checkpoint is None:
        problems = [f"the stopped run {first.why()}, with no checkpoint"]
        return _result("resume/stopped", title, problems), _result(
            "state/round-trip", state_title, problems
        )
    step = int(checkpoint["harness"]["steps"])
    state = check_state_round_trip(subject, first.folder)
    second = run_once(subject, "stopped")
    if not second.ok:
        return _result("resume/stopped", title, [f"the resumed run {second.why()}"]), state
    problems = [
        f"stopped at step {step}: {d}" for d in row_differences(reference.folder, first.folder)
    ]
    sessions = [s.get("resumed_at_step") for s in read_json(run.provenance)["sessions"]]
    if sessions != [0, step]:
        problems.append(f"provenance.json sessions resumed at {sessions}, expected [0, {step}]")
    return _result("resume/stopped", f"{title} (stopped at step {step})", problems), state


def check_state_round_trip(subject: Subject, folder: Path) -> CheckResult:
    """On a freshly built algorithm, `load_state_dict(saved)` then `state_dict()` gives the saved
    state back (every nested tensor, array and scalar: optimisers and RNG streams included).

    Args:
        subject: what is checked.
        folder: a run folder holding a checkpoint.

    Returns:
        The result, naming the first differing key.
    """
    from benchmark.store import RunFolder

    title = "load_state_dict(state_dict()) restores the saved state"
    run = RunFolder(folder)
    saved, pristine = run.load_checkpoint(), run.load_checkpoint()  # one to load, one to compare
    assert saved is not None and pristine is not None
    algo = build_fresh(subject, folder)
    try:
        algo.load_state_dict(saved["algorithm"])
        restored = algo.state_dict()
    except Exception as error:
        return _result("state/round-trip", title, [f"{type(error).__name__}: {error}"])
    found = first_difference(pristine["algorithm"], restored)
    problems = [] if found is None else [f"{found} (after load_state_dict, state_dict() differs)"]
    return _result("state/round-trip", title, problems)


def check_killed_resume(subject: Subject, reference: Run, fresh: FreshProcess) -> CheckResult:
    """A run killed with SIGKILL after its first checkpoint (in a forked process, past that
    checkpoint: rows after it are on disk) and resumed in a fresh process gives the rows of the
    uninterrupted run.

    Args:
        subject: what is checked.
        reference: the uninterrupted run of seed 0.
        fresh: the fresh process that resumes it.

    Returns:
        The result.
    """
    from benchmark.store import RunFolder

    title = "a run killed (SIGKILL) after a checkpoint, resumed afresh, gives the same rows"
    if not reference.ok:
        return _result("resume/killed", title, _not_finished(reference))
    folder = subject.folder("killed")
    killed, how = _run_until_killed(subject, folder)
    if not killed:
        return _result("resume/killed", title, [how])
    checkpoint = RunFolder(folder).load_checkpoint()
    step = int(checkpoint["harness"]["steps"]) if checkpoint is not None else 0
    status, reason = fresh.resume(folder, subject)
    if status != "done":
        return _result("resume/killed", title, [f"the resumed run {status}: {reason}"])
    problems = [f"killed after step {step}: {d}" for d in row_differences(reference.folder, folder)]
    return _result("resume/killed", f"{title} (from step {step})", problems)


def _run_until_killed(subject: Subject, folder: Path) -> tuple[bool, str]:
    """Run the cell in a forked process that waits, at its first episode start (or its last
    step) after a checkpoint, to be killed; kill it with SIGKILL.

    Returns:
        (killed, what happened otherwise).
    """
    context = multiprocessing.get_context("fork")
    ready = context.Event()
    process = context.Process(target=_killable_run, args=(subject, folder, ready), daemon=True)
    process.start()
    deadline = time.monotonic() + subject.timeout_s
    while time.monotonic() < deadline and process.is_alive() and not ready.is_set():
        ready.wait(0.05)
    assert process.pid is not None
    if not ready.is_set():
        if process.is_alive():
            os.kill(process.pid, signal.SIGKILL)
            process.join()
            return False, f"no checkpoint within {subject.timeout_s:g} s"
        process.join()
        return (
            False,
            f"the run ended (exit code {process.exitcode}) before a checkpoint it could "
            "be killed after",
        )
    assert process.pid is not None
    os.kill(process.pid, signal.SIGKILL)
    process.join()
    return True, ""


def _killable_run(subject: Subject, folder: Path, ready: Any) -> None:
    """The forked run of `_run_until_killed` (it never returns once a checkpoint exists)."""
    from benchmark.runner import RunOptions, run_cell
    from benchmark.store import RunFolder

    run = RunFolder(folder)

    def wait_to_be_killed() -> None:
        ready.set()
        while True:
            time.sleep(60)

    def should_stop() -> bool:  # before this start's own checkpoint: one is on disk
        if run.checkpoint.exists():
            wait_to_be_killed()
        return False

    def progress(message: Mapping[str, Any]) -> None:
        if message.get("steps") == subject.cell.budget and run.checkpoint.exists():
            wait_to_be_killed()

    run_cell(
        subject.cell,
        folder,
        progress=progress,
        should_stop=should_stop,
        options=RunOptions(artifacts=subject.artifacts),
    )
    os._exit(3)  # finished without being killed


def check_skill_model(subject: Subject, reference: Run) -> CheckResult:
    """The skill model the run loaded (its provenance's `skill_model`: hash and weight digests)
    is the artifact its config names (planned from the config by the artifact plan).

    Args:
        subject: what is checked.
        reference: the run of seed 0.

    Returns:
        The result.
    """
    from benchmark.artifact_plan import plan_skill_model, skill_selection
    from benchmark.artifacts import ArtifactStore
    from benchmark.results_skills import weight_digests
    from benchmark.store import read_json
    from benchmark.tasks import get_task

    title = "the skill model loaded is the one the config names"
    if not reference.ok:
        return _result("skills/named-model", title, _not_finished(reference))
    task = get_task(subject.task)
    config = subject.entry.config_class.model_validate(subject.cell.algorithm_config)
    assert task.data_family is not None
    planned = plan_skill_model(
        task.data_family, skill_selection(task, config), ArtifactStore(subject.artifacts)
    )
    expected = {"hash": planned.hash, "weights": weight_digests(planned.path)}
    sessions = read_json(reference.folder / "provenance.json")["sessions"]
    problems = [
        f"session {i + 1} loaded {s.get('skill_model')!r}, the config names {expected!r}"
        for i, s in enumerate(sessions)
        if s.get("skill_model") != expected
    ]
    return _result("skills/named-model", f"{title} ({planned.hash[:12]})", problems)


def _not_finished(*runs: Run) -> list[str]:
    return [f"the run in {r.folder.parent.name}/ {r.why()}" for r in runs if not r.ok]


# ---- the fresh process -------------------------------------------------------------------


class FreshProcess:
    """A Python process started for the check, that resumes run folders it is sent (one JSON
    line each) with `run_cell`: it never saw the runs, so a checkpoint it resumes from makes a
    round trip through the disk and a fresh interpreter. One serves a whole session of checks
    (a process start costs seconds of imports)."""

    def __init__(self) -> None:
        self._process: subprocess.Popen[str] | None = None

    def __enter__(self) -> FreshProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self) -> subprocess.Popen[str]:
        if self._process is None or self._process.poll() is not None:
            paths = [p for p in sys.path if p and Path(p).is_dir()]
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
            self._process = subprocess.Popen(
                [sys.executable, "-m", "benchmark.check", "--serve"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                env=env,
            )
        return self._process

    def resume(self, folder: Path, subject: Subject) -> tuple[str, str]:
        """Resume a run folder there; returns (status, reason) of its `run_cell`."""
        process = self._start()
        assert process.stdin is not None and process.stdout is not None
        request = {
            "folder": str(folder),
            "artifacts": str(subject.artifacts),
            "module": subject.entry.cls.__module__,
            "timeout_s": subject.timeout_s,
        }
        process.stdin.write(json.dumps(request) + "\n")
        process.stdin.flush()
        line = process.stdout.readline()
        if not line:
            self.close()
            return "failed", "the fresh process died"
        reply = json.loads(line)
        return str(reply["status"]), str(reply["reason"])

    def close(self) -> None:
        if self._process is not None:
            if self._process.stdin is not None:
                self._process.stdin.close()
            try:
                self._process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None


def _serve() -> int:
    """The fresh process's loop: resume each run folder named on stdin, reply on stdout."""
    import importlib

    import torch

    from benchmark.launchers.local import TORCH_THREADS
    from benchmark.runner import RunOptions, run_cell
    from benchmark.store import RunFolder

    torch.set_num_threads(TORCH_THREADS)
    out = sys.stdout
    sys.stdout = sys.stderr  # only replies on the real stdout
    for line in sys.stdin:
        request = json.loads(line)
        try:
            if request["module"] != "__main__":
                importlib.import_module(request["module"])  # registers a plugin's algorithm
            folder = Path(request["folder"])
            with _time_limit(float(request["timeout_s"])):
                result = run_cell(
                    RunFolder(folder).read_run(),
                    folder,
                    options=RunOptions(artifacts=Path(request["artifacts"])),
                )
            reply = {"status": result.status, "reason": result.reason}
        except Exception as error:
            reply = {"status": "failed", "reason": f"{type(error).__name__}: {error}"}
        out.write(json.dumps(reply) + "\n")
        out.flush()
    return 0


# ---- the whole check ---------------------------------------------------------------------


def check_algorithm(
    subject: Subject, fresh: FreshProcess, report: Callable[[CheckResult], None] | None = None
) -> list[CheckResult]:
    """Every check, in order; each result is reported as soon as it is known.

    Args:
        subject: what is checked (`make_subject`).
        fresh: the fresh process that resumes the killed run.
        report: called with each result.

    Returns:
        The results.
    """
    import torch

    from benchmark.launchers.local import TORCH_THREADS

    torch.set_num_threads(TORCH_THREADS)  # as the launchers run cells: the numbers depend on it
    results: list[CheckResult] = []

    def add(*found: CheckResult) -> None:
        for result in found:
            results.append(result)
            if report is not None:
                report(result)

    entry = subject.entry
    add(
        check_config_documented(entry),
        check_config_forbids_extra(entry),
        check_config_defaults_valid(entry, subject.task),
        check_preset_valid(entry),
    )
    reference = run_once(subject, "reference")
    add(check_budget(subject, reference))
    if reference.ok:
        add(check_same_seed(reference, run_once(subject, "same-seed")))
        add(check_other_seed(subject, reference, run_once(subject, "other-seed", 1)))
    else:  # nothing else can pass: say so without running more
        add(check_same_seed(reference, reference), check_other_seed(subject, reference, reference))
    add(*check_stopped_resume(subject, reference))
    add(check_killed_resume(subject, reference, fresh))
    if entry.cls.needs_skills:
        add(check_skill_model(subject, reference))
    return results


def format_result(result: CheckResult) -> str:
    """A result as the command prints it: `passed  title`, or `FAILED  title` and its problems."""
    mark = "passed" if result.passed else "FAILED"
    lines = [f"  {mark}  {result.name}: {result.title}"]
    lines += [f"            {problem}" for problem in result.problems]
    return "\n".join(lines)


def describe_subject(subject: Subject) -> str:
    """The first line of the command's output: what runs, on what, for how long."""
    cell = subject.cell
    small = ", ".join(f"{k}={v}" for k, v in subject.overrides.items() if k != "skills")
    skills = subject.overrides.get("skills")
    return (
        f"check {subject.entry.name} on {subject.task}: {cell.budget} env steps, evaluated every "
        f"{cell.eval.interval}, seeds 0 and 1"
        + (f"; config: {small}" if small else "; config: its defaults")
        + (f"; skill model: {skills['preset']} preset, tiny" if isinstance(skills, dict) else "")
    )


def add_check_command(subparsers: Any) -> argparse.ArgumentParser:
    command = subparsers.add_parser(
        "check",
        help="check that an algorithm keeps the harness's contract (seconds to a minute)",
        description="Run an algorithm for a few hundred env steps on a small task, through the "
        "harness, and check every promise the harness relies on: config fields documented, "
        "unknown keys rejected, defaults and preset valid; the same seed gives the same rows "
        "and another seed others; training stops at the budget, evaluations at the interval; "
        "a run stopped at a checkpoint, or killed with SIGKILL and resumed in a fresh process, "
        "gives the same rows; load_state_dict(state_dict()) restores the state; a skill-based "
        "algorithm loads the skill model its config names. Exits 0 when all pass, 1 otherwise, "
        "2 for bad input.",
    )
    command.add_argument("algorithm", help="registry name (`python -m benchmark list algorithms`)")
    command.add_argument(
        "--task",
        default=None,
        help=f"task (default: {SKILL_TASK} for a skill-based algorithm, else {FLAT_TASK})",
    )
    command.add_argument(
        "--preset", default=None, help="skill preset of a skill-based algorithm (default: its own)"
    )
    command.add_argument(
        "--set",
        dest="set_values",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field of the algorithm, e.g. --set batch_size=64 (VALUE is "
        "YAML); repeatable",
    )
    command.add_argument(
        "--budget", type=int, default=None, help="env steps per run (default: a few hundred)"
    )
    command.add_argument(
        "--artifacts",
        type=Path,
        default=None,
        help="artifact store for the tiny skill model (default: a temporary one)",
    )
    command.add_argument(
        "--scratch", type=Path, default=None, help="keep the runs here (default: temporary)"
    )
    command.set_defaults(handler=run_check_command)
    return command


def run_check_command(args: argparse.Namespace) -> int:
    """The `check` command: exit 0 all passed, 1 a check failed, 2 bad input."""
    if args.budget is not None and args.budget < 1:
        print(f"--budget: expected a positive integer, got {args.budget}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with contextlib.ExitStack() as stack:
        scratch = args.scratch or Path(stack.enter_context(tempfile.TemporaryDirectory()))
        artifacts = args.artifacts or scratch / "artifacts"
        try:
            subject = make_subject(
                args.algorithm,
                task=args.task,
                preset=args.preset,
                set_values=args.set_values,
                budget=args.budget,
                scratch=Path(scratch) / "runs",
                artifacts=Path(artifacts).resolve(),
            )
        except BadInput as error:
            print(f"check: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        return _run_and_print(subject, stack.enter_context(FreshProcess()))
    return EXIT_FAILED  # not reached


def _run_and_print(subject: Subject, fresh: FreshProcess) -> int:
    started = time.monotonic()
    print(describe_subject(subject), flush=True)
    results = check_algorithm(subject, fresh, lambda r: print(format_result(r), flush=True))
    failed = [r for r in results if not r.passed]
    seconds = time.monotonic() - started
    if not failed:
        print(f"all {len(results)} checks passed ({seconds:.0f} s)")
        return EXIT_OK
    print(
        f"{len(failed)} of {len(results)} checks failed ({seconds:.0f} s): "
        + ", ".join(r.name for r in failed)
    )
    return EXIT_FAILED


if __name__ == "__main__":
    if sys.argv[1:] == ["--serve"]:
        sys.exit(_serve())
    sys.exit(EXIT_BAD_INPUT)
