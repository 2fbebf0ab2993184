"""A resolved run: everything that determines one run, as the plan produces it and config.yaml
holds it.

The planner (`benchmark.plan.expand`) resolves each cell of a suite into a `ResolvedRun`; the run
folder (`benchmark.store.RunFolder`) writes it to config.yaml and reads it back; the runner, the
launchers and the cost model take it as it is. Its dump, field by field in this order, is what
config.yaml holds and what the run id hashes: a change to any field is a different run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from benchmark.files import content_hash
from benchmark.variants import VariantKind, variant_kind, variant_name

RESOLVED_FORMAT = 1
"""Version of the resolved-config layout; bump it when its meaning changes (it enters the hash)."""


class _Record(BaseModel):
    # strict: config.yaml is read back as written (no coercion of a string into a number)
    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True
    )


class RunEval(_Record):
    """The evaluation protocol of a run."""

    interval: Annotated[int, Field(gt=0)]
    """Evaluate every this many env steps (and at step 0 and at the end of the budget)."""
    episodes: Annotated[int, Field(gt=0)]
    """Episodes of the deterministic policy per evaluation."""


class ResolvedRun(_Record):
    """One run to do: an algorithm with its full config on a task, for a seed and a budget."""

    format: int = RESOLVED_FORMAT
    """`RESOLVED_FORMAT` of the layout."""
    algorithm: str
    """Registry name of the algorithm."""
    algorithm_config: dict[str, Any]
    """The algorithm's full typed config, dumped as JSON (defaults, suite and variant overrides)."""
    task: str
    """Registry name of the task."""
    task_version: str
    """The task's version: a task whose behaviour changes gets a new one (and new run ids)."""
    seed: int
    """The run's seed."""
    budget: int
    """Env steps of the run."""
    eval: RunEval
    """When and how the policy is evaluated."""
    checkpoint_interval: int
    """Checkpoint at the first episode start at least this many env steps after the last one."""
    device: Literal["cpu", "cuda", "auto"]
    """Torch device; 'auto' takes CUDA when available."""
    variant: str
    """The variant label (`benchmark.variants`): `base`, an ablation's name, or a sweep point."""
    variant_overrides: dict[str, Any]
    """The overrides the variant applies on top of the suite's (empty for the base)."""

    def dump(self) -> dict[str, Any]:
        """The mapping config.yaml holds and the run id hashes, in field order."""
        return self.model_dump()

    @property
    def run_id(self) -> str:
        """12 hex digits of the hash of `dump()`: the same run always has the same id."""
        return content_hash(self.dump(), length=12)

    @property
    def variant_kind(self) -> VariantKind:
        """'base', 'ablation' or 'sweep'."""
        return variant_kind(self.variant)

    @property
    def variant_name(self) -> str:
        """The suite's name of the variant (`base` for the base)."""
        return variant_name(self.variant)

    @property
    def folder_name(self) -> str:
        """Readable and unique: the hash decides, the rest is for people listing the folder."""
        task = self.task.replace("/", "_")
        variant = "" if self.variant_kind == "base" else f"-{_safe(self.variant)}"
        return f"{self.algorithm}-{task}{variant}-s{self.seed}-{self.run_id}"

    def folder(self, results: Path) -> Path:
        """The run's folder in a results folder."""
        return Path(results) / self.folder_name


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "._-=," else "_" for c in text)[:60]
