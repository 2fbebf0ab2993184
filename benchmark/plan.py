"""A validated suite expanded into cells: task × algorithm × (base + variant points) × seed.

Each cell's resolved config (algorithm with its full typed config, task and its version, seed,
budget, evaluation protocol, variant label) is hashed into its run id, so a cell maps to exactly one
run folder: change anything that affects the run and the id changes; change nothing and the
finished run is found and skipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from algorithms.registry import get_algorithm
from benchmark.artifacts import content_hash
from benchmark.spec import Suite, variant_points
from benchmark.tasks import get_task

BASE_VARIANT = "base"
RESOLVED_FORMAT = 1
"""Version of the resolved-config layout; bump it when its meaning changes (it enters the hash)."""


@dataclass(frozen=True)
class Cell:
    """One run to do."""

    suite: str
    algorithm: str
    task: str
    seed: int
    variant: str
    resolved: dict[str, Any]
    """Everything that determines the run; written to config.yaml and hashed into run_id."""

    @property
    def run_id(self) -> str:
        return content_hash(self.resolved, length=12)

    @property
    def folder_name(self) -> str:
        """Readable and unique: the hash decides, the rest is for people listing the folder."""
        task = self.task.replace("/", "_")
        variant = "" if self.variant == BASE_VARIANT else f"-{_safe(self.variant)}"
        return f"{self.algorithm}-{task}{variant}-s{self.seed}-{self.run_id}"

    def folder(self, results: Path) -> Path:
        return Path(results) / self.folder_name


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "._-=," else "_" for c in text)[:60]


def expand(suite: Suite) -> list[Cell]:
    """All cells of a validated suite, in a stable order (task, algorithm, variant, seed)."""
    cells = []
    for task_name in suite.tasks:
        task = get_task(task_name)
        for algo, base_overrides in suite.algorithms.items():
            entry = get_algorithm(algo)
            points: list[tuple[str, dict[str, Any]]] = []
            if suite.include_base:
                points.append((BASE_VARIANT, {}))
            for variant in suite.variants:
                if variant.algorithms is None or algo in variant.algorithms:
                    points += variant_points(variant)
            for label, overrides in points:
                config = entry.make_config({**base_overrides, **overrides}, task=task_name)
                for seed in suite.seeds:
                    resolved = {
                        "format": RESOLVED_FORMAT,
                        "algorithm": algo,
                        "algorithm_config": config.model_dump(mode="json"),
                        "task": task_name,
                        "task_version": task.version,
                        "seed": seed,
                        "budget": suite.budget,
                        "eval": suite.eval.model_dump(mode="json"),
                        "checkpoint_interval": suite.checkpoint.interval or suite.eval.interval,
                        "device": suite.device,
                        "variant": label,
                        "variant_overrides": overrides,
                    }
                    cells.append(Cell(suite.name, algo, task_name, seed, label, resolved))
    return cells
