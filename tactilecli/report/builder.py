"""``build_report``: runs and experiments in, one page (HTML or Markdown), PNG figures and tables out.

Layout of ``OUT/``::

    index.html | index.md     the page (HTML: self-contained, images as data URIs, no scripts)
    figures/*.png             every figure
    tables/*.md, tables/*.csv every table
    report.json               what was written and which sections were left out, and why
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tactilecli import __version__
from tactilecli.errors import ConfigError
from tactilecli.jsonio import write_json, write_text
from tactilecli.report._inputs import Inputs, load_inputs
from tactilecli.report.sections import SECTIONS, Omitted, Section

__all__ = ["FORMATS", "ReportResult", "build_report", "build_report_detailed"]

FORMATS = ("html", "md")

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}h3{font-size:1.05em}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#555}table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:center}td:first-child,th:first-child{text-align:left}
tr.paper td{font-style:italic;color:#555;background:#f7f7f2}tr.group td{font-weight:bold;background:#eef}
.note{font-size:.85em;color:#666}.omitted{color:#8a5a00}code{background:#f3f3f3;padding:0 .2em}
nav a{margin-right:1em}
"""


@dataclass
class ReportResult:
    """What :func:`build_report_detailed` wrote."""

    index: Path
    format: str
    sections: list[str] = field(default_factory=list)
    omitted: dict[str, str] = field(default_factory=dict)  # section title -> reason
    figures: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)


def _clean(out: Path) -> None:
    """Remove the figures and tables of an earlier report in ``out`` (only those, nothing else)."""
    for sub, exts in (("figures", (".png",)), ("tables", (".md", ".csv"))):
        d = out / sub
        if d.is_dir():
            for f in d.iterdir():
                if f.is_file() and f.suffix in exts:
                    f.unlink()


def _data_uri(png: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode("ascii")


def _md_inline(text: str) -> str:
    """Backticks in section text become <code> in HTML."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _render_html(sections: list[Section], result: ReportResult, inputs: list[str]) -> str:
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           "<title>tactilecli report</title>", f"<style>{_CSS}</style></head><body>",
           "<h1>tactilecli report</h1>",
           f'<p class="note">tactilecli {html.escape(__version__)}, {now}. Inputs: '
           + ", ".join(f"<code>{html.escape(i)}</code>" for i in inputs) + "</p>",
           "<nav>" + "".join(f'<a href="#{s.slug}">{html.escape(s.title)}</a>' for s in sections) + "</nav>"]
    for s in sections:
        out.append(f'<section id="{s.slug}"><h2>{html.escape(s.title)}</h2>')
        if s.intro:
            out.append(f"<p>{_md_inline(s.intro)}</p>")
        for png, caption in s.figures:
            out.append(f'<figure><img src="{_data_uri(png)}" alt="{html.escape(png.stem)}" data-file="figures/{png.name}">'
                       f"<figcaption>{_md_inline(caption)}</figcaption></figure>")
        for t in s.tables:
            out.append(f"<h3>{html.escape(t.title)}</h3>{t.to_html()}"
                       f'<p class="note">Also as <code>tables/{t.slug}.md</code> and <code>tables/{t.slug}.csv</code>.</p>')
        for n in s.notes:
            out.append(f'<p class="note">{_md_inline(n)}</p>')
        out.append("</section>")
    if result.omitted:
        out.append('<section id="omitted"><h2>Not in this report</h2><ul>')
        out += [f'<li class="omitted">{html.escape(k)}: {_md_inline(v)}</li>' for k, v in result.omitted.items()]
        out.append("</ul></section>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _render_md(sections: list[Section], result: ReportResult, inputs: list[str]) -> str:
    out = ["# tactilecli report", "", f"tactilecli {__version__}. Inputs: " + ", ".join(f"`{i}`" for i in inputs), ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        if s.intro:
            out += [s.intro, ""]
        for png, caption in s.figures:
            out += [f"![{caption}](figures/{png.name})", "", f"*{caption}*", ""]
        for t in s.tables:
            out += [f"### {t.title}", "", t.to_markdown()]
        out += [f"> {n}" for n in s.notes] + ([""] if s.notes else [])
    if result.omitted:
        out += ["## Not in this report", ""] + [f"- {k}: {v}" for k, v in result.omitted.items()] + [""]
    return "\n".join(out)


def build_report_detailed(
    inputs: list[Path] | list[str],
    out: Path | str,
    *,
    fmt: str = "html",
    on_progress: Callable[[int, int | None, str], None] | None = None,
) -> ReportResult:
    """Build the report; return what was written (see :class:`ReportResult`).

    ``on_progress(done, total, section)`` is called once the inputs are read and checked, and
    after every section.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: unknown report format (expected one of {', '.join(FORMATS)})")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder (expected a folder for the report)")
    loaded: Inputs = load_inputs([Path(p) for p in inputs])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create the folder ({exc.strerror or exc})") from exc
    _clean(out)
    index = out / ("index.html" if fmt == "html" else "index.md")
    result = ReportResult(index=index, format=fmt, inputs=[str(p) for p in inputs])
    sections: list[Section] = []
    for i, (slug, title, builder) in enumerate(SECTIONS):
        if on_progress is not None:
            on_progress(i, len(SECTIONS), slug)
        try:
            sec = builder(loaded, out)
        except Omitted as why:
            result.omitted[title] = str(why)
            continue
        sections.append(sec)
        result.sections.append(slug)
        result.figures += [p for p, _ in sec.figures]
        for t in sec.tables:
            result.tables += list(t.write(out / "tables"))
        result.notes += sec.notes
    render = _render_html if fmt == "html" else _render_md
    write_text(index, render(sections, result, result.inputs))
    summary = {
        "kind": "report", "format": fmt, "index": index.name, "sections": result.sections, "omitted": result.omitted,
        "figures": [str(p.relative_to(out)) for p in result.figures],
        "tables": [str(p.relative_to(out)) for p in result.tables], "inputs": result.inputs,
    }
    write_json(out / "report.json", summary)
    if on_progress is not None:
        on_progress(len(SECTIONS), len(SECTIONS), "done")
    return result


def build_report(inputs: list[Path] | list[str], out: Path | str, *, fmt: str = "html") -> Path:
    """Build the report from runs, experiments and result files; return the page's path.

    ``inputs``: run folders, experiment folders or single result files (JSON with a known
    ``kind``, embedding Parquet). ``fmt``: ``"html"`` (``OUT/index.html``, self-contained) or
    ``"md"`` (``OUT/index.md`` for ``docs/``). Figures go to ``OUT/figures``, tables to
    ``OUT/tables`` as Markdown and CSV. Raises :class:`~tactilecli.errors.ConfigError` for a
    missing input, a file that is not one of ours, or a document whose shape is wrong.
    """
    return build_report_detailed(inputs, out, fmt=fmt).index
