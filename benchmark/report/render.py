"""A small document model rendered twice: `report.md` (figures linked) and a self-contained
`index.html` (figures embedded as base64 PNG data URIs, styles inline, no external resources).

Both renderings are pure functions of the blocks: the same blocks give the same bytes.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    text: str
    """Plain text; `code` spans in backticks are kept as code in both renderings."""


@dataclass(frozen=True)
class BulletList:
    items: tuple[str, ...]


@dataclass(frozen=True)
class Table:
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    csv: str = ""
    """The table's CSV file, relative to the report folder (linked from both renderings)."""


@dataclass(frozen=True)
class FigureBlock:
    path: str
    """The PNG, relative to the report folder."""
    caption: str


Block = Heading | Paragraph | BulletList | Table | FigureBlock


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(title: str, blocks: Sequence[Block]) -> str:
    """GitHub-flavoured Markdown, figures as relative image links."""
    out = [f"# {title}", ""]
    for block in blocks:
        if isinstance(block, Heading):
            out += ["#" * block.level + " " + block.text, ""]
        elif isinstance(block, Paragraph):
            out += [block.text, ""]
        elif isinstance(block, BulletList):
            out += [f"- {item}" for item in block.items] + [""]
        elif isinstance(block, Table):
            if block.caption:
                out += [
                    f"*{block.caption}*" + (f" ([CSV]({block.csv}))" if block.csv else ""),
                    "",
                ]
            if not block.rows:
                out += ["(none)", ""]
                continue
            out.append("| " + " | ".join(_md_cell(h) for h in block.headers) + " |")
            out.append("|" + "|".join("---" for _ in block.headers) + "|")
            out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in block.rows]
            out.append("")
        else:
            out += [f"![{block.caption}]({block.path})", "", f"*{block.caption}*", ""]
    return "\n".join(out).rstrip("\n") + "\n"


_CODE = re.compile(r"`([^`]+)`")


def _inline(text: str) -> str:
    """Escape for HTML, turning `code` spans into <code>."""
    parts = _CODE.split(text)
    return "".join(
        f"<code>{html.escape(p)}</code>" if i % 2 else html.escape(p) for i, p in enumerate(parts)
    )


_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #1d1d1f; background: #fff; line-height: 1.45; }
main { max-width: 1180px; margin: 0 auto; padding: 1.5rem 2rem 4rem; }
h1 { font-size: 1.7rem; border-bottom: 2px solid #ddd; padding-bottom: .3rem; }
h2 { font-size: 1.3rem; margin-top: 2.2rem; border-bottom: 1px solid #eee; }
h3 { font-size: 1.1rem; margin-top: 1.6rem; }
table { border-collapse: collapse; margin: .5rem 0 1.2rem; font-size: .86rem; }
th, td { border: 1px solid #d8d8d8; padding: .25rem .55rem; text-align: left; vertical-align: top; }
th { background: #f3f4f6; position: sticky; top: 0; }
tr:nth-child(even) td { background: #fafafa; }
.caption { font-style: italic; color: #444; margin: .2rem 0; }
figure { margin: 1rem 0 1.8rem; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-style: italic; color: #444; font-size: .9rem; }
code { background: #f3f4f6; padding: 0 .2rem; border-radius: 3px; font-size: .9em; }
.status-failed, .status-missing, .status-unfinished, .status-differs {
  color: #a40000; font-weight: 600; }
.tablewrap { overflow-x: auto; max-height: 32rem; }
nav { font-size: .9rem; background: #f7f7f9; padding: .5rem 1rem; border-radius: 6px; }
nav a { margin-right: .8rem; }
"""

# Marks each image once loaded (naturalWidth > 0) or failed: a headless browser's DOM dump then
# shows whether every figure rendered.
_SCRIPT = """
function skillbenchMark() {
  var imgs = document.images, loaded = 0, failed = 0;
  for (var i = 0; i < imgs.length; i++) {
    var ok = imgs[i].complete && imgs[i].naturalWidth > 0;
    imgs[i].setAttribute('data-loaded', ok ? 'yes' : 'no');
    if (ok) { loaded++; } else { failed++; }
  }
  document.body.setAttribute('data-images-total', String(imgs.length));
  document.body.setAttribute('data-images-loaded', String(loaded));
  document.body.setAttribute('data-images-failed', String(failed));
}
window.addEventListener('load', skillbenchMark);
"""


def _anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


_STATUS_WORDS = {"failed", "missing", "unfinished", "differs"}


def render_html(title: str, blocks: Sequence[Block], root: Path) -> str:
    """One self-contained HTML page; figures read from `root` and embedded as data URIs."""
    toc = [b for b in blocks if isinstance(b, Heading) and b.level == 2]
    body = [f"<h1>{html.escape(title)}</h1>"]
    if toc:
        links = " ".join(f'<a href="#{_anchor(h.text)}">{html.escape(h.text)}</a>' for h in toc)
        body.append(f"<nav>{links}</nav>")
    for block in blocks:
        if isinstance(block, Heading):
            body.append(
                f'<h{block.level} id="{_anchor(block.text)}">{html.escape(block.text)}'
                f"</h{block.level}>"
            )
        elif isinstance(block, Paragraph):
            body.append(f"<p>{_inline(block.text)}</p>")
        elif isinstance(block, BulletList):
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in block.items) + "</ul>")
        elif isinstance(block, Table):
            if block.caption:
                csv_note = f" (<code>{html.escape(block.csv)}</code>)" if block.csv else ""
                body.append(f'<p class="caption">{_inline(block.caption)}{csv_note}</p>')
            if not block.rows:
                body.append("<p>(none)</p>")
                continue
            head = "".join(f"<th>{html.escape(h)}</th>" for h in block.headers)
            rows = []
            for row in block.rows:
                cells = []
                for cell in row:
                    cls = f' class="status-{cell}"' if cell in _STATUS_WORDS else ""
                    cells.append(f"<td{cls}>{_inline(cell)}</td>")
                rows.append("<tr>" + "".join(cells) + "</tr>")
            body.append(
                f'<div class="tablewrap"><table><thead><tr>{head}</tr></thead>'
                f"<tbody>{''.join(rows)}</tbody></table></div>"
            )
        else:
            data = base64.b64encode((root / block.path).read_bytes()).decode("ascii")
            body.append(
                f'<figure><img src="data:image/png;base64,{data}" '
                f'alt="{html.escape(block.caption)}">'
                f"<figcaption>{_inline(block.caption)}</figcaption></figure>"
            )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n"
        f"<script>{_SCRIPT}</script>\n</head>\n<body>\n<main>\n"
        + "\n".join(body)
        + "\n</main>\n</body>\n</html>\n"
    )
