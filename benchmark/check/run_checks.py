"""The checks that run the algorithm: seeding, budget, resume (stopped, and killed then resumed
in a fresh process), the state round trip and the skill model loaded."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from benchmark.check.compare import first_difference, row_differences
from benchmark.check.fresh import FreshProcess
from benchmark.check.results import CheckResult, result
from benchmark.check.runs import Run, build_fresh, run_once
from benchmark.check.subject import Subject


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
        return result("seeding/same-seed", title, _not_finished(reference, again))
    return result("seeding/same-seed", title, row_differences(reference.folder, again.folder))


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
        return result("seeding/other-seed", title, _not_finished(reference, other))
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
    return result("seeding/other-seed", title, problems)


def check_budget(subject: Subject, reference: Run) -> CheckResult:
    """Training stops at exactly the budget; evaluations fall at step 0, every interval and the
    budget; no episode row lies past the budget.

    Args:
        subject: what is checked.
        reference: the run of seed 0.

    Returns:
        The result.
    """
    from benchmark.files import read_json
    from benchmark.store import read_episode_rows, read_eval_rows

    cell = subject.cell
    title = (
        f"training stops at exactly {cell.budget} env steps, evaluations every {cell.eval.interval}"
    )
    if not reference.ok:
        return result("budget/exact", title, [f"the run {reference.why()}"])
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
    return result("budget/exact", title, problems)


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
    from benchmark.files import read_json
    from benchmark.store import RunFolder

    title = "a run stopped at a checkpoint and resumed gives the same rows"
    state_title = "load_state_dict(state_dict()) restores the saved state"
    if not reference.ok:
        problems = _not_finished(reference)
        return result("resume/stopped", title, problems), result(
            "state/round-trip", state_title, problems
        )
    if reference.resets < 2:
        problems = [f"the run had {reference.resets} episode start(s): raise --budget"]
        return result("resume/stopped", title, problems), result(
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
        return result("resume/stopped", title, problems), result(
            "state/round-trip", state_title, problems
        )
    step = int(checkpoint["harness"]["steps"])
    state = check_state_round_trip(subject, first.folder)
    second = run_once(subject, "stopped")
    if not second.ok:
        return result("resume/stopped", title, [f"the resumed run {second.why()}"]), state
    problems = [
        f"stopped at step {step}: {d}" for d in row_differences(reference.folder, first.folder)
    ]
    sessions = [s.get("resumed_at_step") for s in read_json(run.provenance)["sessions"]]
    if sessions != [0, step]:
        problems.append(f"provenance.json sessions resumed at {sessions}, expected [0, {step}]")
    return result("resume/stopped", f"{title} (stopped at step {step})", problems), state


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
        return result("state/round-trip", title, [f"{type(error).__name__}: {error}"])
    found = first_difference(pristine["algorithm"], restored)
    problems = [] if found is None else [f"{found} (after load_state_dict, state_dict() differs)"]
    return result("state/round-trip", title, problems)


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
        return result("resume/killed", title, _not_finished(reference))
    folder = subject.folder("killed")
    killed, how = _run_until_killed(subject, folder)
    if not killed:
        return result("resume/killed", title, [how])
    checkpoint = RunFolder(folder).load_checkpoint()
    step = int(checkpoint["harness"]["steps"]) if checkpoint is not None else 0
    status, reason = fresh.resume(folder, subject)
    if status != "done":
        return result("resume/killed", title, [f"the resumed run {status}: {reason}"])
    problems = [f"killed after step {step}: {d}" for d in row_differences(reference.folder, folder)]
    return result("resume/killed", f"{title} (from step {step})", problems)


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
    from benchmark.artifacts.carried import weight_digests
    from benchmark.artifacts.plan import plan_skill_model, skill_selection
    from benchmark.artifacts.store import ArtifactStore
    from benchmark.files import read_json
    from benchmark.tasks import get_task

    title = "the skill model loaded is the one the config names"
    if not reference.ok:
        return result("skills/named-model", title, _not_finished(reference))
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
    return result("skills/named-model", f"{title} ({planned.hash[:12]})", problems)


def _not_finished(*runs: Run) -> list[str]:
    return [f"the run in {r.folder.parent.name}/ {r.why()}" for r in runs if not r.ok]
