"""Tables: rows of plain values written as CSV (deterministic formatting) and shown in the report.

Floats are written with 6 significant digits in CSV files and 3 decimals in the report; a missing
value is an empty CSV field and "–" in the report. Same rows → the same bytes.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from benchmark.files import atomic_write_text
from benchmark.report.aggregates import Interval

Value = str | int | float | None


def csv_value(value: Value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def shown(value: Value, digits: int = 3) -> str:
    """A value as the report shows it."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def shown_interval(interval: Interval | None, digits: int = 3) -> str:
    """`estimate [low, high]`, or the estimate alone where the CI is undefined."""
    if interval is None:
        return "–"
    if math.isnan(interval.low) or math.isnan(interval.high):
        return f"{interval.estimate:.{digits}f} (no CI)"
    return f"{interval.estimate:.{digits}f} [{interval.low:.{digits}f}, {interval.high:.{digits}f}]"


@dataclass(frozen=True)
class DataTable:
    """A named table: its columns and rows of plain values."""

    name: str
    """File stem under tables/ (`final_scores` → tables/final_scores.csv)."""
    columns: tuple[str, ...]
    rows: tuple[tuple[Value, ...], ...]

    def to_csv(self) -> str:
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([csv_value(v) for v in row])
        return out.getvalue()

    def write(self, folder: Path) -> Path:
        path = folder / f"{self.name}.csv"
        atomic_write_text(path, self.to_csv())
        return path

    def column(self, name: str) -> list[Value]:
        index = self.columns.index(name)
        return [row[index] for row in self.rows]

    def records(self) -> list[Mapping[str, Value]]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]


def interval_columns(prefix: str) -> tuple[str, str, str]:
    return (prefix, f"{prefix}_ci_low", f"{prefix}_ci_high")


def interval_values(interval: Interval | None) -> tuple[Value, Value, Value]:
    if interval is None:
        return (None, None, None)
    return (interval.estimate, interval.low, interval.high)


def rows_of(rows: Sequence[Sequence[Value]]) -> tuple[tuple[Value, ...], ...]:
    return tuple(tuple(r) for r in rows)


def text_rows(rows: Iterable[Sequence[object]]) -> tuple[tuple[str, ...], ...]:
    """Rows of already formatted report cells."""
    return tuple(tuple(str(c) for c in row) for row in rows)
