"""Variants of a suite: their schema, their expansion into labelled points, and their labels.

A variant is an ablation (one set of overrides) or a sweep (a grid, or seeded random draws). Each
configuration it stands for is a *point* with a label, the label every cell of that point carries
(in its run folder's name, config.yaml, suite.json and the report):

    base                        the suite's algorithms without any variant (`BASE_VARIANT`)
    small_batch                 an ablation: the variant's name
    lr[policy_lr=0.0001]        a sweep point: the variant's name, then its values

Variant names allow no '[' (see `Variant.name`), so a label alone tells its kind (`variant_kind`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

BASE_VARIANT = "base"
"""The label of the cells that run an algorithm without any variant."""

VariantKind = Literal["base", "ablation", "sweep"]
"""What a label stands for: the base, an ablation (overrides), or a point of a sweep."""


class SchemaModel(BaseModel):
    """A part of the suite schema: unknown keys are errors; each field's docstring documents it."""

    model_config = ConfigDict(extra="forbid", use_attribute_docstrings=True, frozen=True)


class Choice(SchemaModel):
    choice: Annotated[list[Any], Field(min_length=1)]


class Uniform(SchemaModel):
    uniform: tuple[float, float]


class LogUniform(SchemaModel):
    log_uniform: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]]


class IntUniform(SchemaModel):
    int_uniform: tuple[int, int]
    """Inclusive bounds."""


Distribution = Choice | Uniform | LogUniform | IntUniform


class RandomSearch(SchemaModel):
    samples: Annotated[int, Field(gt=0)]
    """How many configurations to draw."""
    seed: int = 0
    """Seed of the draw: the same seed gives the same configurations."""
    space: Annotated[dict[str, Distribution], Field(min_length=1)]
    """Hyperparameter -> distribution ({choice: [..]}, {uniform: [lo, hi]}, {log_uniform: [lo, hi]},
    {int_uniform: [lo, hi]})."""


class Variant(SchemaModel):
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    """Label of the variant in results and reports."""
    algorithms: list[str] | None = None
    """Algorithms it applies to (default: all of the suite's)."""
    overrides: dict[str, Any] | None = None
    """A named ablation: one set of config overrides."""
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] | None = None
    """A grid sweep: every combination of these values."""
    random: RandomSearch | None = None
    """A random sweep: seeded draws from these distributions."""

    @model_validator(mode="after")
    def _exactly_one_kind(self) -> Variant:
        given = [k for k in ("overrides", "grid", "random") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "a variant needs exactly one of 'overrides', 'grid' or 'random'"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self

    @property
    def points_key(self) -> str:
        """The key that holds its points: 'overrides', 'grid' or 'random'."""
        return "overrides" if self.overrides is not None else "grid" if self.grid else "random"


def variant_points(variant: Variant) -> list[tuple[str, dict[str, Any]]]:
    """The configurations a variant stands for.

    Args:
        variant: a validated variant.

    Returns:
        (label, overrides) per point: one for an ablation, one per combination of a grid, one
        per draw of a random sweep (the same draws for the same seed).
    """
    if variant.overrides is not None:
        return [(variant.name, dict(variant.overrides))]
    if variant.grid is not None:
        keys = list(variant.grid)
        combinations = itertools.product(*(variant.grid[k] for k in keys))
        points = [dict(zip(keys, values, strict=True)) for values in combinations]
    else:
        assert variant.random is not None
        rng = np.random.default_rng(variant.random.seed)
        space = variant.random.space
        points = [
            {key: _draw(dist, rng) for key, dist in space.items()}
            for _ in range(variant.random.samples)
        ]
    return [(sweep_label(variant.name, point), point) for point in points]


def _draw(dist: Distribution, rng: np.random.Generator) -> Any:
    if isinstance(dist, Choice):
        return dist.choice[int(rng.integers(len(dist.choice)))]
    if isinstance(dist, Uniform):
        return float(rng.uniform(*dist.uniform))
    if isinstance(dist, LogUniform):
        low, high = dist.log_uniform
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    low, high = dist.int_uniform
    return int(rng.integers(low, high + 1))


def sweep_label(name: str, point: Mapping[str, Any]) -> str:
    """The label of a sweep point: `name[key=value,...]` (floats to 4 significant digits)."""

    def show(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    return f"{name}[" + ",".join(f"{k}={show(v)}" for k, v in point.items()) + "]"


def variant_kind(label: str) -> VariantKind:
    """What a cell's variant label stands for.

    Args:
        label: `base`, an ablation's name, or a sweep point's `name[...]`.

    Returns:
        'base', 'ablation' or 'sweep'.
    """
    if label == BASE_VARIANT:
        return "base"
    return "sweep" if "[" in label else "ablation"


def variant_name(label: str) -> str:
    """The suite's name of the variant a label belongs to (`base` for the base)."""
    return label.split("[", 1)[0]
