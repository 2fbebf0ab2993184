"""Every check of the contract, in order."""

from __future__ import annotations

from collections.abc import Callable

from benchmark.check.config_checks import (
    check_config_defaults_valid,
    check_config_documented,
    check_config_forbids_extra,
    check_preset_valid,
)
from benchmark.check.fresh import FreshProcess
from benchmark.check.results import CheckResult
from benchmark.check.run_checks import (
    check_budget,
    check_killed_resume,
    check_other_seed,
    check_same_seed,
    check_skill_model,
    check_stopped_resume,
)
from benchmark.check.runs import run_once
from benchmark.check.subject import Subject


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
