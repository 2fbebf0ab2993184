"""What a report section returns: its rendered blocks, its tables and the figures it asks for.

A section computes; `build` writes: it draws each figure into figures/, writes each table into
tables/ and renders the blocks of every section, in the report's order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from benchmark.report.render import Block
from benchmark.report.tables import DataTable


@dataclass(frozen=True)
class PendingFigure:
    """A figure to draw: `draw(path)` writes the PNG at `path` and returns the path."""

    name: str
    """File name under figures/ (its blocks link `figures/<name>`)."""
    draw: Callable[[Path], Path]


@dataclass(frozen=True)
class Section:
    """One part of the report, in the order it is shown."""

    blocks: tuple[Block, ...] = ()
    tables: tuple[DataTable, ...] = ()
    figures: tuple[PendingFigure, ...] = ()
    notes: tuple[str, ...] = ()
    """What the section leaves out, and why (listed in the Provenance section)."""


def joined(*parts: Section) -> Section:
    """The parts one after another: their blocks, tables, figures and notes in order.

    Args:
        parts: sections or parts of one.

    Returns:
        One section holding them all.
    """
    return Section(
        blocks=tuple(b for p in parts for b in p.blocks),
        tables=tuple(t for p in parts for t in p.tables),
        figures=tuple(f for p in parts for f in p.figures),
        notes=tuple(n for p in parts for n in p.notes),
    )
