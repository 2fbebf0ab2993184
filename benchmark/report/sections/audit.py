"""The reproducibility audits (`benchmark verify`, RESULTS/verify.json: the last per checkout
commit), if there are any."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.report.context import ReportContext
from benchmark.report.render import Heading, Paragraph, Table
from benchmark.report.section import Section
from benchmark.report.tables import text_rows
from benchmark.verify import AUDIT_FILE, read_audits


@dataclass(frozen=True)
class AuditRow:
    """One audited cell as verify.json records it (each field as written, "?" if absent)."""

    commit: str
    """The checkout's commit the audit ran from (12 characters)."""
    folder: str
    verdict: str
    rerun_steps: str
    rows_compared: str
    differences: str
    """How many differences, and the first ("–" if none)."""

    @classmethod
    def of(cls, commit: str, entry: Mapping[str, Any]) -> AuditRow:
        """The row of one entry of an audit's `cells`."""
        differences = list(entry.get("differences") or []) + list(
            entry.get("provenance_differences") or []
        )
        return cls(
            commit=commit[:12],
            folder=str(entry.get("folder", "?")),
            verdict=str(entry.get("verdict", "?")),
            rerun_steps=str(entry.get("rerun_steps", "?")),
            rows_compared=str(entry.get("rows_compared", "?")),
            differences="–"
            if not differences
            else f"{len(differences)}: {differences[0]}" + (" …" if len(differences) > 1 else ""),
        )

    def shown(self) -> tuple[str, ...]:
        return (
            self.commit,
            self.folder,
            self.verdict,
            self.rerun_steps,
            self.rows_compared,
            self.differences,
        )


def _read_audits(results: Path) -> dict[str, tuple[dict[str, Any], list[AuditRow]]]:
    """Each kept audit and its rows, by commit (raises OSError, ValueError, ... where verify.json
    cannot be read)."""
    return {
        commit: (audit, [AuditRow.of(commit, entry) for entry in audit["cells"]])
        for commit, audit in read_audits(results).items()
    }


def _summary(
    context: ReportContext, commit: str, audit: Mapping[str, Any], rows: Sequence[AuditRow]
) -> str:
    """When, from which commit and how the audit ran, and how many cells differ."""
    steps = audit.get("steps")
    differ = sum(r.verdict != "same" for r in rows)
    listed = {Path(c.folder).name for c in context.results.cells}
    elsewhere = [r.folder for r in rows if r.folder not in listed]
    return (
        f"From `{commit[:12]}`, the last `python -m benchmark verify` ran at "
        f"{audit.get('time', '?')} "
        + (
            f"on `{audit['results']}` "
            if audit.get("results") not in (None, str(context.results.path.resolve()))
            else ""
        )
        + f"(seed {audit.get('seed', '?')}): {len(rows)} of "
        + (
            f"{audit['drawn_from']} finished cells "
            + ("(of any commit) " if audit.get("any_commit") else "run at that commit ")
            + f"({audit.get('finished_cells', '?')} in all)"
            if "drawn_from" in audit
            else f"{audit.get('finished_cells', '?')} finished cells"
        )
        + " rerun from their config.yaml "
        + (f"for at least {steps} env steps" if steps else "for their whole budget")
        + ", their evaluation rows (every column but wall time) and provenance (commit, "
        "package versions) compared with the stored ones: "
        + (
            f"not verified ({audit['error']})."
            if audit.get("error")
            else f"{differ} differ."
            if differ
            else "every one the same."
        )
        + (
            f" Audited folders not in this suite ({len(elsewhere)}): "
            + ", ".join(f"`{n}`" for n in elsewhere)
            + "."
            if elsewhere
            else ""
        )
    )


def audit(context: ReportContext) -> Section:
    """The audit subsection of Provenance.

    Args:
        context: the scored results (verify.json is read from its results folder).

    Returns:
        Each audit's summary (one per checkout commit) and a verdict per audited cell; where
        verify.json is absent or unreadable, a paragraph saying so.
    """
    heading = Heading("Reproducibility audit", 3)
    path = context.results.path / AUDIT_FILE
    if not path.is_file():
        return Section(
            (
                heading,
                Paragraph(
                    f"No audit: `{AUDIT_FILE}` is absent (`python -m benchmark verify RESULTS` "
                    "reruns a sample of finished cells and compares their evaluation rows)."
                ),
            )
        )
    try:
        audits = _read_audits(context.results.path)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        text = f"`{AUDIT_FILE}` cannot be read ({error}); not shown."
        return Section((heading, Paragraph(text)))
    table = Table(
        ("commit", "folder", "verdict", "env steps rerun", "eval rows compared", "differences"),
        text_rows(r.shown() for _, rows in audits.values() for r in rows),
        f"Verdict per audited cell ({AUDIT_FILE})",
    )
    summaries = tuple(
        Paragraph(_summary(context, commit, audit, rows))
        for commit, (audit, rows) in audits.items()
    )
    return Section((heading, *summaries, table))
