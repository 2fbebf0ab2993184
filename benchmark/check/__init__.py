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
for bad input (an unknown algorithm, task or skill preset, a bad `--set

The package: `settings` (the small configs and tasks, the one place the check knows any
algorithm), `results` (a checked promise), `compare` (nested states and run rows),
`subject` (the small suite an algorithm is checked with), `config_checks`, `runs` (one run of
the check), `run_checks` (seeding, budget, resume, state, skills), `fresh` (the fresh process
a killed run resumes in), `contract` (every check in order) and `cli` (the command).
"""

from __future__ import annotations

from benchmark.check.cli import add_check_command, run_check_command
from benchmark.check.compare import first_difference, row_differences
from benchmark.check.contract import check_algorithm
from benchmark.check.fresh import FreshProcess
from benchmark.check.results import CheckResult
from benchmark.check.settings import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    FLAT_TASK,
    SKILL_TASK,
    SMALL_CONFIGS,
    TINY_SKILL_MODELS,
)
from benchmark.check.subject import BadInput, Subject, make_subject

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILED",
    "EXIT_OK",
    "FLAT_TASK",
    "SKILL_TASK",
    "SMALL_CONFIGS",
    "TINY_SKILL_MODELS",
    "BadInput",
    "CheckResult",
    "FreshProcess",
    "Subject",
    "add_check_command",
    "check_algorithm",
    "first_difference",
    "make_subject",
    "row_differences",
    "run_check_command",
]
