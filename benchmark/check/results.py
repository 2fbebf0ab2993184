"""One promise of the contract, checked: its name, what it promises, what differed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field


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


def result(name: str, title: str, problems: Sequence[str]) -> CheckResult:
    return CheckResult(name, title, list(problems))
