"""The estimate of a suite: each cell's and each build's predicted seconds on one core, from
finished runs or probes (run now where missing), and the wall time over the workers.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import ArtifactStore
from benchmark.cost.builds import Build, build_seconds, required_builds
from benchmark.cost.finished import cost_key, finished_run_seconds, results_folders
from benchmark.cost.probe_cache import (
    ProbeJob,
    Report,
    algorithm_key,
    cached,
    dataset_rate_key,
    env_rate_key,
    env_shape,
    process_start_key,
    run_probes,
    skill_rate_key,
)
from benchmark.cost.rates import AlgorithmCost, TrainingRates
from benchmark.cost.schedule import measure_core_share, schedule_makespan
from benchmark.files import content_hash
from benchmark.resolved import ResolvedRun
from benchmark.store import RunFolder, read_eval_rows

PROBE_BUDGET_S = 45.0
"""Seconds of probing after which variant configs are no longer probed (they borrow the rates of
their algorithm's first config); every algorithm's first config is always probed."""


@dataclass(frozen=True)
class CellEstimate:
    """One cell's predicted cost."""

    cell: ResolvedRun
    seconds: float | None
    """Predicted wall seconds of what is left of the cell on one core (None: unknown)."""
    source: str
    """Where its rates come from: 'probe', 'cached probe', 'N finished runs', 'done', or why it
    has no estimate."""
    done: bool = False
    resume_step: int = 0
    """The step an interrupted run resumes from (its last evaluation)."""
    rates: TrainingRates | None = None


@dataclass(frozen=True)
class BuildEstimate:
    build: Build
    seconds: float | None
    """Predicted seconds of building it (0 if it exists, None: unknown)."""


@dataclass
class SuiteEstimate:
    """A suite's predicted cost on this machine."""

    cells: list[CellEstimate]
    builds: list[BuildEstimate]
    workers: int
    probe_seconds: float = 0.0
    """What measuring the missing rates took now (0 when all were known)."""
    probes_run: int = 0
    process_start_s: float = 0.0
    """Start of a Python process with what a run imports: the launch's own, and once more (in
    parallel) for the workers when the runs go to a pool."""
    problems: list[str] = field(default_factory=list)
    cores: int = 1
    present_share: float = 1.0
    """The share of a core each of `workers` processes got when the estimate was made."""

    @property
    def todo(self) -> list[CellEstimate]:
        return [c for c in self.cells if not c.done]

    def core_share(self, idle: bool = False) -> float:
        """The share of a core each worker gets: at the present load, or on an idle machine."""
        return min(1.0, self.cores / self.workers) if idle else self.present_share

    def build_wall_seconds(self, idle: bool = False) -> float:
        """The missing builds, each dataset with the skill models on it as one chain, greedily
        over the workers; a lone chain's dataset is collected by all of them (as the launcher
        does: `benchmark.launchers.builds`)."""
        missing = [b for b in self.builds if not b.build.exists]
        collectors = self.workers if len({b.build.dataset for b in missing}) == 1 else 1
        chains: dict[Path, float] = defaultdict(float)
        for b in missing:
            share = collectors if b.build.kind == "datasets" else 1
            chains[b.build.dataset] += (b.seconds or 0.0) / share
        makespan = schedule_makespan(list(chains.values()), self.workers)
        return makespan / self.core_share(idle)

    def cell_wall_seconds(self, idle: bool = False) -> float:
        """The cells left, in suite order, greedily over the workers (unknown ones count 0)."""
        makespan = schedule_makespan([c.seconds or 0.0 for c in self.todo], self.workers)
        return makespan / self.core_share(idle)

    def wall_seconds(self, idle: bool = False) -> float:
        """The launch's start, builds, then cells (probing not included)."""
        if not self.todo:
            return 0.0
        starts = 2 if self.workers > 1 else 1
        start = starts * self.process_start_s / self.core_share(idle)
        return start + self.build_wall_seconds(idle) + self.cell_wall_seconds(idle)


def evaluation_count(budget: int, interval: int) -> int:
    """Evaluations of a run: at step 0, every `interval` steps and at the budget."""
    return 1 + budget // interval + (1 if budget % interval else 0)


def cell_seconds(
    resolved: ResolvedRun,
    rates: TrainingRates,
    warmup_steps: int,
    horizon: int,
    from_step: int = 0,
) -> float:
    """A cell's predicted wall seconds on one core from its probe's rates.

    Args:
        resolved: the cell's resolved run.
        rates: its training probe's rates.
        warmup_steps: env steps of its config before the steady state (the registry's hint).
        horizon: the task's episode length (an evaluation episode's at most).
        from_step: where a resumed run starts (0: from scratch).

    Returns:
        Seconds: setup, training, and the evaluations still to come.
    """
    budget = resolved.budget
    interval = resolved.eval.interval
    episodes = resolved.eval.episodes
    warm = max(min(budget, warmup_steps) - from_step, 0)
    steady = budget - max(from_step, min(budget, warmup_steps))
    train = warm / rates.warmup_steps_per_s + steady / rates.steady_steps_per_s
    evals = evaluation_count(budget, interval) - (
        evaluation_count(from_step, interval) if from_step else 0
    )
    return rates.setup_s + train + evals * episodes * horizon / rates.eval_steps_per_s


@dataclass
class _Rates:
    """The rates an estimate needs, by probe-key hash: known (cached or measured now: a dict, or
    the failure message of a probe) and the probes still to run."""

    store: ArtifactStore
    probe: bool
    known: dict[str, dict[str, Any] | str] = field(default_factory=dict)
    jobs: dict[str, ProbeJob] = field(default_factory=dict)
    cached_keys: set[str] = field(default_factory=set)

    def need(
        self,
        kind: str,
        key: dict[str, Any],
        args: tuple[Any, ...],
        label: str,
        optional: bool = False,
    ) -> str:
        """Name the rate of probe `key`: from the cache, else a probe job (when probing)."""
        name = content_hash(key)
        if name in self.known or name in self.jobs:
            return name
        value = cached(self.store, key)
        if value is not None:
            self.known[name] = value
            self.cached_keys.add(name)
        elif self.probe:
            self.jobs[name] = ProbeJob(kind, key, args, label, optional)
        return name

    def measure(self, workers: int, report: Report | None, optional_after_s: float | None) -> float:
        """Run the probes still to run, the required ones first, and keep their results.

        Args:
            workers: processes to probe in.
            report: called with a line per probe.
            optional_after_s: seconds after which optional probes are skipped (None: never).

        Returns:
            The seconds probing took (0 when nothing was missing).
        """
        if not self.jobs:
            return 0.0
        ordered = sorted(self.jobs.values(), key=lambda job: job.optional)  # required first
        measured, seconds = run_probes(ordered, self.store, workers, report, optional_after_s)
        self.known.update(measured)
        return seconds

    def of(self, name: str | None) -> dict[str, Any] | None:
        """The measured rate of `name` (None: unknown or its probe failed)."""
        value = self.known.get(name) if name else None
        return value if isinstance(value, dict) else None

    def problems(self) -> list[str]:
        """One line per failed probe."""
        failed = {n: v for n, v in self.known.items() if isinstance(v, str)}
        return sorted({f"probe failed: {self.jobs[n].label}: {v}" for n, v in failed.items()})


@dataclass
class _CellRates:
    """Which probes give each cell's rates: (algorithm probe, env probe) per cell, and for a
    variant config's probe, the first config's (borrowed once the probe budget is spent)."""

    of_cell: dict[str, tuple[str, str]] = field(default_factory=dict)
    sibling_of: dict[str, str] = field(default_factory=dict)


def _need_cell_rates(
    todo: Sequence[ResolvedRun], measured: Mapping[str, list[float]], rates: _Rates
) -> _CellRates:
    """Name the algorithm and env probes of every cell without finished runs to go by.

    Args:
        todo: the cells not done yet.
        measured: finished-run seconds by cost key (those cells need no probe).
        rates: where the needs are recorded.

    Returns:
        The probes of each cell, and which variant configs may borrow their first config's rates.
    """
    shapes: dict[str, dict[str, Any]] = {}
    first_config: dict[str, str] = {}  # (algorithm, task shape) -> its first config's probe
    out = _CellRates()
    for cell in todo:
        if cost_key(cell) in measured:
            continue
        if cell.task not in shapes:
            shapes[cell.task] = env_shape(cell.task)
        family = content_hash([cell.algorithm, shapes[cell.task]])
        algorithm = rates.need(
            "algorithm",
            algorithm_key(cell, shapes[cell.task]),
            (cell,),
            f"{cell.algorithm} on {cell.task}"
            + ("" if cell.variant_kind == "base" else f" ({cell.variant})"),
            optional=family in first_config,
        )
        first_config.setdefault(family, algorithm)
        if algorithm != first_config[family]:
            out.sibling_of[algorithm] = first_config[family]
        env = rates.need("env", env_rate_key(cell.task), (cell.task,), f"{cell.task} env alone")
        out.of_cell[cell.folder_name] = (algorithm, env)
    return out


def _need_build_rates(
    builds: Sequence[Build], rates: _Rates
) -> dict[Path, tuple[str | None, str | None]]:
    """Name the collection and skill-training probes of every build still to do.

    Returns:
        (dataset probe, skill-training probe or None) by the build's artifact path.
    """
    out: dict[Path, tuple[str | None, str | None]] = {}
    for b in builds:
        if b.exists:
            continue
        config = b.skill_config
        data = rates.need(
            "dataset", dataset_rate_key(b.family), (b.family,), f"{b.family} collection"
        )
        skills = None
        if b.kind == "skills":
            skills = rates.need(
                "skills",
                skill_rate_key(config, b.obs_dim, b.act_dim),
                (config, b.obs_dim, b.act_dim),
                f"skill training ({b.what})",
            )
        out[b.path] = (data, skills)
    return out


def _estimate_cell(
    cell: ResolvedRun,
    results: Path,
    measured: Mapping[str, list[float]],
    cell_rates: _CellRates,
    rates: _Rates,
    horizons: dict[str, int],
) -> CellEstimate:
    """One unfinished cell's estimate: from its finished siblings, else from its probes.

    Args:
        cell: the cell.
        results: the results folder (where it may resume from a checkpoint).
        measured: finished-run seconds by cost key.
        cell_rates: which probes give the cell's rates.
        rates: the known rates.
        horizons: task horizons, filled as tasks are met.

    Returns:
        The cell's estimate (seconds None when no rate is known, with the reason).
    """
    resume = _resume_step(cell.folder(results))
    key = cost_key(cell)
    if key in measured:
        return _from_finished_runs(cell, measured[key], resume)
    return _from_probes(cell, cell_rates, rates, horizons, resume)


def _from_finished_runs(cell: ResolvedRun, runs: Sequence[float], resume: int) -> CellEstimate:
    """A cell's estimate as the mean wall time of its finished siblings, less the part before
    the step it resumes from."""
    seconds = sum(runs) / len(runs) * (1 - resume / cell.budget)
    source = f"{len(runs)} finished run" + ("s" if len(runs) > 1 else "")
    return CellEstimate(cell, seconds, source, resume_step=resume)


def _from_probes(
    cell: ResolvedRun,
    cell_rates: _CellRates,
    rates: _Rates,
    horizons: dict[str, int],
    resume: int,
) -> CellEstimate:
    """A cell's estimate from its algorithm's and its env's probes.

    Args:
        cell: the cell.
        cell_rates: which probes give the cell's rates.
        rates: the known rates.
        horizons: task horizons, filled as tasks are met.
        resume: the step it resumes from (0: from scratch).

    Returns:
        The estimate, or (seconds None) why there is none.
    """
    from algorithms.registry import get_algorithm
    from benchmark.tasks import get_task

    algorithm_name, env_name = cell_rates.of_cell[cell.folder_name]
    algorithm_cost, borrowed = _algorithm_cost(algorithm_name, cell_rates, rates)
    env_rate = rates.of(env_name)
    if algorithm_cost is None or env_rate is None:
        why = "no cached rates (not probed)" if not rates.probe else "probe failed"
        return CellEstimate(cell, None, why, resume_step=resume)
    cost = AlgorithmCost(**algorithm_cost)
    training = TrainingRates.of(cost, float(env_rate["seconds"]))
    entry = get_algorithm(cell.algorithm)
    config = entry.config_class.model_validate(cell.algorithm_config)
    if cell.task not in horizons:
        horizons[cell.task] = get_task(cell.task).horizon
    warmup = int(entry.cost_hint.warmup_env_steps(config))
    seconds = cell_seconds(cell, training, warmup, horizons[cell.task], resume)
    if borrowed:
        source = "rates of the first config (probe budget spent)"
    else:
        source = "cached probe" if algorithm_name in rates.cached_keys else "probe"
        if cost.probed_task != cell.task:
            source += f" on {cost.probed_task}"
    return CellEstimate(cell, seconds, source, resume_step=resume, rates=training)


def _algorithm_cost(
    name: str, cell_rates: _CellRates, rates: _Rates
) -> tuple[dict[str, Any] | None, bool]:
    """An algorithm probe's result, or its first config's where the probe budget skipped it.

    Returns:
        (the `AlgorithmCost` as a dict, None if unknown; whether it is the first config's).
    """
    own, first = rates.of(name), rates.of(cell_rates.sibling_of.get(name))
    if own is None and first is not None:
        return first, True
    return own, False


def estimate_suite(
    cells: Sequence[ResolvedRun],
    results: Path,
    store: ArtifactStore,
    workers: int,
    *,
    probe: bool = True,
    report: Report | None = None,
    probe_budget_s: float | None = PROBE_BUDGET_S,
) -> SuiteEstimate:
    """Predict what running the suite's cells costs here (see `benchmark.cost`).

    Every algorithm with every task shape is probed with its first config; its other configs
    (variants) too while the probing has taken less than `probe_budget_s` seconds, and after that
    their cells borrow the first config's rates (their source says so).

    Args:
        cells: every cell of the suite.
        results: its results folder (read only: finished and interrupted runs).
        store: the artifact store (existing artifacts; the probe cache is read and written).
        workers: parallel runs of the launch.
        probe: measure missing rates (False: use only cached probes and finished runs).
        report: called with a line per probe that runs.
        probe_budget_s: seconds after which no further variant config is probed (None: no
            limit).

    Returns:
        The estimate.
    """
    done = {c.folder_name: RunFolder(c.folder(results)).is_done() for c in cells}
    todo = [c for c in cells if not done[c.folder_name]]
    workers = max(1, min(workers, len(todo) or 1))
    share = measure_core_share(workers) if probe else min(1.0, (os.cpu_count() or 1) / workers)
    measured = finished_run_seconds(results_folders(results)) if todo else {}
    builds = required_builds(todo, store, results) if todo else []

    rates = _Rates(store, probe)
    cell_rates = _need_cell_rates(todo, measured, rates)
    build_rates = _need_build_rates(builds, rates)
    start_name = rates.need("process-start", process_start_key(), (), "process start")
    probe_seconds = rates.measure(workers, report, probe_budget_s)

    horizons: dict[str, int] = {}
    estimates = [
        CellEstimate(cell, 0.0, "done", done=True)
        if done[cell.folder_name]
        else _estimate_cell(cell, results, measured, cell_rates, rates, horizons)
        for cell in cells
    ]
    build_estimates = _estimate_builds(builds, build_rates, rates)
    start = rates.of(start_name)
    return SuiteEstimate(
        estimates,
        build_estimates,
        workers,
        probe_seconds,
        len(rates.jobs),
        float(start["seconds"]) if start else 0.0,
        rates.problems(),
        os.cpu_count() or 1,
        share,
    )


def _estimate_builds(
    builds: Sequence[Build],
    build_rates: Mapping[Path, tuple[str | None, str | None]],
    rates: _Rates,
) -> list[BuildEstimate]:
    """Each build's seconds from its probes (0 where it needs no build)."""
    return [
        BuildEstimate(b, 0.0)
        if b.exists
        else BuildEstimate(b, build_seconds(b, *(rates.of(n) for n in build_rates[b.path])))
        for b in builds
    ]


def _resume_step(folder: Path) -> int:
    """The step an unfinished run resumes from: its last checkpoint, at its last evaluation."""
    run = RunFolder(folder)
    if not run.checkpoint.exists() or not run.evals.exists():
        return 0
    try:
        rows = read_eval_rows(run.evals)
    except (OSError, ValueError, KeyError):
        return 0
    return int(rows[-1]["step"]) if rows else 0
