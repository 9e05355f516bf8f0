"""Tables of a report: one value type written as Markdown, CSV and HTML.

Rows from the paper carry ``paper=True``; every writer marks them (italics in Markdown and
HTML, a ``source`` column in CSV) so they are never read as ours.
"""

from __future__ import annotations

import csv
import html
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Row", "Table", "fmt_count", "fmt_mean_std", "fmt_rate"]


@dataclass(frozen=True)
class Row:
    cells: tuple[str, ...]
    paper: bool = False
    #: A group heading row (the paper's ``\multicolumn`` lines such as "Seen objects").
    heading: bool = False


@dataclass
class Table:
    """A titled table. ``slug`` names its files (``tables/<slug>.md``, ``tables/<slug>.csv``)."""

    slug: str
    title: str
    columns: tuple[str, ...]
    rows: list[Row] = field(default_factory=list)
    note: str = ""

    def add(self, *cells: str, paper: bool = False) -> None:
        if len(cells) != len(self.columns):
            raise ValueError(f"table {self.slug}: row has {len(cells)} cells, expected {len(self.columns)}")
        self.rows.append(Row(tuple(cells), paper=paper))

    def heading(self, text: str) -> None:
        self.rows.append(Row((text,) + ("",) * (len(self.columns) - 1), heading=True))

    # -- writers -------------------------------------------------------------------------------

    def to_markdown(self) -> str:
        def esc(s: str) -> str:
            return s.replace("|", "\\|")

        lines = ["| " + " | ".join(esc(c) for c in self.columns) + " |"]
        lines.append("|" + "|".join("---" if i == 0 else ":---:" for i in range(len(self.columns))) + "|")
        for row in self.rows:
            if row.heading:
                cells = [f"**{esc(row.cells[0])}**", *("" for _ in row.cells[1:])]
            elif row.paper:
                cells = [f"*{esc(c)}*" if c else "" for c in row.cells]
            else:
                cells = [esc(c) for c in row.cells]
            lines.append("| " + " | ".join(cells) + " |")
        text = "\n".join(lines) + "\n"
        if self.note:
            text += f"\n{self.note}\n"
        return text

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([*self.columns, "source"])
        group = ""
        for row in self.rows:
            if row.heading:
                group = row.cells[0]
                continue
            first = f"{group}: {row.cells[0]}" if group else row.cells[0]
            writer.writerow([first, *row.cells[1:], "paper (real robot)" if row.paper else "ours"])
        return buf.getvalue()

    def to_html(self) -> str:
        out = [f'<table id="table-{html.escape(self.slug)}">', "<thead><tr>"]
        out += [f"<th>{html.escape(c)}</th>" for c in self.columns]
        out.append("</tr></thead><tbody>")
        for row in self.rows:
            if row.heading:
                out.append(f'<tr class="group"><td colspan="{len(self.columns)}">{html.escape(row.cells[0])}</td></tr>')
                continue
            cls = ' class="paper"' if row.paper else ""
            out.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(c)}</td>" for c in row.cells) + "</tr>")
        out.append("</tbody></table>")
        if self.note:
            out.append(f'<p class="note">{html.escape(self.note)}</p>')
        return "".join(out)

    def write(self, folder: Path) -> tuple[Path, Path]:
        """Write ``<slug>.md`` and ``<slug>.csv`` into ``folder``; return both paths."""
        folder.mkdir(parents=True, exist_ok=True)
        md, cs = folder / f"{self.slug}.md", folder / f"{self.slug}.csv"
        md.write_text(f"### {self.title}\n\n" + self.to_markdown(), encoding="utf-8")
        cs.write_text(self.to_csv(), encoding="utf-8")
        return md, cs


def fmt_mean_std(mean: float | None, std: float | None = None) -> str:
    """``0.93 ± 0.02``; ``–`` for a missing value; no ``±`` where the std is unknown."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    if std is None or (isinstance(std, float) and math.isnan(std)):
        return f"{mean:.2f}"
    return f"{mean:.2f} ± {std:.2f}"


def fmt_count(success: int, total: int) -> str:
    return f"{success}/{total}"


def fmt_rate(success: int, total: int) -> str:
    return f"{success / total:.2f}" if total else "–"
