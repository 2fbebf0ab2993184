"""Running one cell into its run folder: fresh, resumed from a checkpoint, or skipped if done.

The runner knows nothing about any one algorithm. It builds the task's envs and the algorithm from
the resolved run, hooks evaluation, checkpoints and the training-episode log into the training
env (see `benchmark.context`), and writes the run folder (`benchmark.store`). Launchers call
`run_cell` in whatever process they like; it only needs the resolved run and a folder, whose
parent is the results folder: a skill model a cell uses is copied there
(`benchmark.artifacts.carried`) and its hash and weight digests go into the run's provenance.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch

from algorithms.base import Algorithm, AlgorithmConfig
from algorithms.registry import get_algorithm
from benchmark import provenance
from benchmark.artifacts.carried import carry, import_carried, weight_digests
from benchmark.artifacts.store import MANIFEST, ArtifactStore, verify
from benchmark.context import BudgetEnv, RunContext
from benchmark.evaluation import evaluate
from benchmark.files import read_json, write_json
from benchmark.resolved import ResolvedRun
from benchmark.seeding import flushed_denormals, get_rng_states, seed_everything, set_rng_states
from benchmark.store import EPISODE_COLUMNS, EpisodeLog, NotARun, RunFolder
from benchmark.tasks import TaskSpec, get_task

ProgressFn = Callable[[Mapping[str, Any]], None]
PROGRESS_PERIOD_S = 1.0


class RunInterrupted(Exception):
    """A stop was requested; the run checkpointed at its next episode start and left."""


@dataclass(frozen=True)
class RunResult:
    folder: Path
    status: str
    """'done', 'skipped' (was done already), 'failed' or 'interrupted'."""
    steps: int = 0
    reason: str = ""


@dataclass(frozen=True)
class RunOptions:
    """How to run a cell, beyond its resolved run (none of it changes the results)."""

    keep_checkpoint: bool = False
    """Keep the last checkpoint after the run finishes (it holds the replay buffer: large)."""
    artifacts: Path = Path("artifacts")
    """The artifact store that datasets and skill models are taken from, or built into."""
    build_artifacts: bool = True
    """Build a missing skill model (and its dataset) at the run's start. Launchers build every
    planned artifact before the cells and pass False: a cell then only loads."""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("the suite asks for device 'cuda' but torch sees no CUDA device")
    return torch.device(name)


def build_algorithm(
    cls: type[Algorithm],
    config: AlgorithmConfig,
    task_name: str,
    env: gym.Env,
    seed: int,
    device: torch.device,
    skills: Callable[[], Any],
) -> Algorithm:
    """A cell's algorithm on its training env's spaces, as a run builds it (the cost model's
    probe too, so that it times what a run trains).

    Args:
        cls: the algorithm's class (its registry entry's).
        config: its config.
        task_name: the cell's task (named where its spaces are not Box).
        env: the training env.
        seed: the run's seed.
        device: where the algorithm computes.
        skills: gives the skill model; called only where the class `needs_skills`.

    Returns:
        The algorithm. Raises TypeError where the env's spaces are not Box.
    """
    obs_space, act_space = env.observation_space, env.action_space
    if not (isinstance(obs_space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)):
        raise TypeError(f"task {task_name!r} must have Box spaces, has {obs_space}, {act_space}")
    if cls.needs_skills:
        return cls(config, obs_space, act_space, seed, device, skills=skills())
    return cls(config, obs_space, act_space, seed, device)


def run_cell(
    resolved: ResolvedRun,
    folder: Path,
    *,
    progress: ProgressFn | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    options: RunOptions = RunOptions(),
) -> RunResult:
    """Run (or resume, or skip) a cell in its folder.

    Args:
        resolved: the cell's resolved run.
        folder: its run folder (created if need be; one holding another run is refused), in
            the results folder (its parent), which keeps a copy of the skill model it uses.
        progress: called with progress messages (`{"event": "progress", "steps": ...}`).
        should_stop: asked at every episode start; True checkpoints the run and stops it.
        options: how to run it (`RunOptions`).

    Returns:
        What happened: done, skipped (done already), failed (with the reason) or interrupted.
    """
    run = RunFolder(folder)
    if run.is_done():
        return RunResult(run.path, "skipped")
    run.path.mkdir(parents=True, exist_ok=True)
    if run.config.exists():
        if _stored_run(run) != resolved:
            raise RuntimeError(
                f"{run.config} holds a different config than this cell; not touching it"
            )
    else:
        run.write_run(resolved)
    session = _Session(resolved, run, progress, should_stop, options)
    try:
        with flushed_denormals():
            session.execute(options.keep_checkpoint)
    except RunInterrupted:
        return RunResult(run.path, "interrupted", session.steps)
    except Exception as error:
        reason = f"{type(error).__name__}: {error}"
        run.mark_failed(reason, traceback.format_exc(), session.steps)
        return RunResult(run.path, "failed", session.steps, reason)
    return RunResult(run.path, "done", session.steps)


def _stored_run(run: RunFolder) -> ResolvedRun | None:
    """The run a folder's config.yaml holds (None: it holds no resolved run)."""
    try:
        return run.read_run()
    except NotARun:
        return None


class _Session:
    """One attempt at a run: from scratch or from the run's last checkpoint."""

    def __init__(
        self,
        resolved: ResolvedRun,
        run: RunFolder,
        progress: ProgressFn | None,
        should_stop: Callable[[], bool],
        options: RunOptions,
    ) -> None:
        self.resolved = resolved
        self.artifacts = options.artifacts
        self.build_artifacts = options.build_artifacts
        self.run = run
        self.progress = progress
        self.should_stop = should_stop
        self.seed = resolved.seed
        self.budget = resolved.budget
        self.eval_interval = resolved.eval.interval
        self.eval_episodes = resolved.eval.episodes
        self.checkpoint_interval = resolved.checkpoint_interval
        self.evals: list[dict[str, float]] = []
        # An evaluation due at the last step, run at the algorithm's next env call or at the end
        # of training, so that it scores the policy after any update that followed that step.
        self.eval_due = False
        self.elapsed_before = 0.0  # wall time of earlier sessions of this run
        self.last_checkpoint_step = 0
        self.started = time.monotonic()
        self.last_progress = 0.0
        # (steps, time) at this session's first step, where its step rate is counted from
        self.rate_origin: tuple[int, float] | None = None
        self.env: BudgetEnv | None = None
        self.algo: Algorithm | None = None
        self.eval_env: Any = None
        self.tb: Any = None
        self.diagnostics: Any = None
        self.episode_log = EpisodeLog(run.episodes)
        self.finished_episode: dict[str, Any] | None = None  # the last episode's row, until reset
        self.episode_extras: dict[str, float] = {}  # what the algorithm annotated this episode
        self.skill_model: dict[str, Any] | None = None  # its hash and weight digests, if any

    @property
    def steps(self) -> int:
        return self.env.steps if self.env is not None else 0

    def wall_time(self) -> float:
        return self.elapsed_before + time.monotonic() - self.started

    # -- the run ------------------------------------------------------------------------------

    def execute(self, keep_checkpoint: bool) -> None:
        """Build the run, restore its checkpoint if it has one, train to the budget, finish."""
        device = resolve_device(self.resolved.device)
        self._build(device)
        assert self.env is not None and self.algo is not None
        checkpoint = self.run.load_checkpoint()
        if checkpoint is not None:
            self._restore(checkpoint)
        self._record_provenance(provenance.collect(self.seed, self.resolved.run_id, str(device)))
        self._open_logs(
            purge_step=self.steps if checkpoint is not None else None,
            keep_episodes=self.env.episodes if checkpoint is not None else None,
        )
        try:
            self.env.after_step = self._after_step
            self.env.before_step = self._evaluate_if_due
            self.env.before_reset = self._before_reset
            self.env.episode_end = self._episode_end
            if checkpoint is None:
                self.run.write_evals([])
                self._evaluate()  # step 0: the untrained policy
            ctx = RunContext(self.env, self.seed, device, self._log, self._annotate_episode)
            self.algo.train(ctx)
            if self.env.steps < self.budget:
                raise RuntimeError(
                    f"train() returned after {self.env.steps} of {self.budget} env steps"
                )
            self._evaluate_if_due()  # the budget's evaluation, after the algorithm's last update
            self._write_episode()  # the last episode, if it ended at the budget
        finally:
            self._close_logs()
        self._finish(keep_checkpoint)

    def _build(self, device: torch.device) -> None:
        """Seed everything, then make the training and eval envs and the algorithm."""
        task = get_task(self.resolved.task)
        entry = get_algorithm(self.resolved.algorithm)
        config = entry.config_class.model_validate(self.resolved.algorithm_config)
        seed_everything(self.seed)
        self.env = BudgetEnv(task.make_env(), self.budget, self.seed)
        self.eval_env = task.make_env()
        self.algo = build_algorithm(
            entry.cls,
            config,
            task.name,
            self.env,
            self.seed,
            device,
            lambda: self._skill_model(task, config, device),
        )

    def _finish(self, keep_checkpoint: bool) -> None:
        """Write done.json (with the checksums of the run's files); drop the checkpoint."""
        assert self.env is not None
        last = self.evals[-1]
        self.run.mark_done(
            {
                "steps": self.env.steps,
                "episodes": self.env.episodes,
                "evaluations": len(self.evals),
                "final_return": last["return"],
                "final_success": last["success"],
                "wall_time": self.wall_time(),
                # what the finished run's files hold: a later edit or truncation is detectable
                "checksums": self.run.checksums(),
            }
        )
        if not keep_checkpoint and self.run.checkpoint.exists():
            self.run.checkpoint.unlink()

    def _skill_model(self, task: TaskSpec, config: AlgorithmConfig, device: torch.device) -> Any:
        """The trained skill model an algorithm with `needs_skills` asked for: the planned
        artifact (imported from the results folder's copy where the store lacks it, built first
        only where neither has it and no launcher built it), verified, copied into the results
        folder (or checked against the copy there), then loaded."""
        from algorithms.skills.model import SkillModel
        from benchmark.artifacts.plan import build_artifact, plan_skill_model, skill_selection

        selection = skill_selection(task, config)
        assert task.data_family is not None
        store = ArtifactStore(self.artifacts)
        planned = plan_skill_model(task.data_family, selection, store)
        results = self.run.path.parent
        import_carried(store, planned.path, results)
        if not (planned.path / MANIFEST).exists():
            if not self.build_artifacts:
                raise RuntimeError(
                    f"{planned.kind}/{planned.hash} ({planned.what}) is missing: a launch builds "
                    "it before its cells (its log says why that build failed)"
                )
            build_artifact(planned.dataset, store)
            build_artifact(planned, store)
        verify(planned.path)
        carry(planned.path, results)
        self.skill_model = {"hash": planned.hash, "weights": weight_digests(planned.path)}
        return SkillModel.load(planned.path, device)

    # -- hooks called by the training env -----------------------------------------------------

    def _after_step(self, steps: int) -> None:
        if steps % self.eval_interval == 0 or steps == self.budget:
            self.eval_due = True
        now = time.monotonic()
        if self.rate_origin is None:
            self.rate_origin = (steps, now)
        if self.progress is not None and (
            now - self.last_progress >= PROGRESS_PERIOD_S or steps == self.budget
        ):
            self.last_progress = now
            self.progress(
                {
                    "event": "progress",
                    "steps": steps,
                    "budget": self.budget,
                    "steps_per_s": self._rate(steps, now),
                }
            )

    def _rate(self, steps: int, now: float) -> float:
        """Env steps per second since this session's first step (0 until a second one): the
        setup before it (env, algorithm, skill model) is no step rate."""
        assert self.rate_origin is not None
        first_steps, first_time = self.rate_origin
        if steps <= first_steps or now <= first_time:
            return 0.0
        return (steps - first_steps) / (now - first_time)

    def _episode_end(self, row: dict[str, Any]) -> None:
        # Held until the next reset (or the run's end): the algorithm may still annotate it.
        self._write_episode()
        self.finished_episode = row

    def _annotate_episode(self, extras: Mapping[str, float]) -> None:
        clash = sorted(set(extras) & set(EPISODE_COLUMNS))
        if clash:
            raise ValueError(f"annotate_episode: {clash} are the episode log's own columns")
        self.episode_extras.update(extras)

    def _write_episode(self) -> None:
        """Append the finished episode's row (with its extras) to episodes.csv."""
        row, self.finished_episode = self.finished_episode, None
        if row is None:
            return
        row = {**row, **self.episode_extras}
        self.episode_log.append(row)
        if self.tb is not None:
            self.tb.add_scalar("episode/return", row["return"], row["step"])

    def _before_reset(self) -> None:
        assert self.env is not None
        self._evaluate_if_due()  # before any checkpoint: it holds every evaluation so far
        self._write_episode()  # before any checkpoint: the log holds every episode before it
        self.episode_extras = {}
        steps = self.env.steps
        if self.should_stop():
            if steps > self.last_checkpoint_step:
                self._checkpoint()
            raise RunInterrupted
        if steps - self.last_checkpoint_step >= self.checkpoint_interval:
            self._checkpoint()

    # -- evaluation, checkpoints, logs --------------------------------------------------------

    def _evaluate_if_due(self) -> None:
        if self.eval_due:
            self.eval_due = False
            self._evaluate()

    def _evaluate(self) -> None:
        assert self.algo is not None
        row = {
            "step": self.steps,
            **evaluate(self.algo.eval_policy(), self.eval_env, self.eval_episodes, self.seed),
        }
        row["wall_time"] = self.wall_time()
        if self.tb is not None:
            for key in ("return", "success", "episode_length"):
                self.tb.add_scalar(f"eval/{key}", row[key], row["step"])
        self.evals.append(row)
        self.run.write_evals(self.evals)

    def _checkpoint(self) -> None:
        assert self.env is not None and self.algo is not None
        if self.diagnostics is not None:
            self.diagnostics.flush()
        harness = {
            "steps": self.env.steps,
            "episodes": self.env.episodes,
            "evals": self.evals,
            "wall_time": self.wall_time(),
            "diagnostics_bytes": self.run.diagnostics.stat().st_size
            if self.run.diagnostics.exists()
            else 0,
            "rng": get_rng_states(),
        }
        self.run.save_checkpoint(
            {"algorithm": self.algo.state_dict(), "harness": harness}, step=self.env.steps
        )
        self.last_checkpoint_step = self.env.steps

    def _restore(self, checkpoint: Mapping[str, Any]) -> None:
        assert self.env is not None and self.algo is not None
        harness = checkpoint["harness"]
        self.algo.load_state_dict(checkpoint["algorithm"])
        self.env.restore(int(harness["steps"]), int(harness["episodes"]))
        self.last_checkpoint_step = self.env.steps
        self.evals = [dict(row) for row in harness["evals"]]
        self.elapsed_before = float(harness["wall_time"])
        self.run.write_evals(self.evals)  # drop rows written after the checkpoint
        if self.run.diagnostics.exists():
            with self.run.diagnostics.open("r+b") as handle:
                handle.truncate(int(harness["diagnostics_bytes"]))
        set_rng_states(harness["rng"])

    def _record_provenance(self, session: dict[str, Any]) -> None:
        path = self.run.provenance
        record = (
            read_json(path)
            if path.exists()
            else {
                "run_id": session["run_id"],
                "config_hash": session["config_hash"],
                "seeds": {
                    "run": self.seed,
                    "derivation": "numpy SeedSequence([run, stream, index])",
                },
                "sessions": [],
            }
        )
        session = {**session, "resumed_at_step": self.steps}
        if self.skill_model is not None:
            session["skill_model"] = self.skill_model
        record["sessions"].append(session)
        write_json(path, record)

    def _open_logs(self, purge_step: int | None, keep_episodes: int | None) -> None:
        # A fresh run starts its logs afresh (a run begun elsewhere whose checkpoint did not come
        # with its folder starts again from step 0); a resumed one keeps what came before its
        # checkpoint (the rest is run again), in episodes.csv, evals.csv and diagnostics.jsonl.
        self.diagnostics = self.run.diagnostics.open("a" if purge_step is not None else "w")
        self.episode_log.open(keep_episodes)
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # tensorboard is optional
            self.tb = None
        else:
            self.tb = SummaryWriter(str(self.run.tensorboard), purge_step=purge_step)

    def _close_logs(self) -> None:
        if self.diagnostics is not None:
            self.diagnostics.close()
        self.episode_log.close()
        if self.tb is not None:
            self.tb.close()

    def _log(self, step: int, metrics: Mapping[str, float]) -> None:
        self.diagnostics.write(json.dumps({"step": step, **metrics}) + "\n")
        if self.tb is not None:
            for key, value in metrics.items():
                self.tb.add_scalar(f"train/{key}", value, step)
