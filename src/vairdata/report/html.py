"""A self-contained HTML page: inline CSS, figures embedded as base64 PNG, no external URL.

A small inline script marks, once the page has loaded, whether every figure decoded
(``data-loaded`` on each ``<img>``, a summary in ``#img-status``); the browser test reads
it from the DOM that headless Chromium dumps. The page reads fine without scripts.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from html import escape


@dataclass
class FigureEntry:
    """One figure: PNG bytes, the file it is also written to, its caption."""

    slug: str
    title: str
    caption: str
    png: bytes

    @property
    def filename(self) -> str:
        """Name of the PNG file next to the report."""
        return f"{self.slug}.png"


@dataclass
class Section:
    """A heading, an optional paragraph, figures and optional raw HTML (tables)."""

    title: str
    intro: str = ""
    figures: list[FigureEntry] = field(default_factory=list)
    html: str = ""
    anchor: str = ""


@dataclass
class Page:
    """Everything on the page."""

    title: str
    meta: list[tuple[str, str]]
    notes: list[str]
    sections: list[Section]
    warnings: list[str] = field(default_factory=list)
    """Failed consistency checks, in words: a box at the top of the page."""
    checked: str = ""
    """One line saying which checks were made (under the box, or alone when all passed)."""


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto;
       max-width: 1080px; padding: 1em 1.5em 3em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; }
th[colspan] { text-align: center; }
td.left, th.left { text-align: left; }
table.meta td, table.meta th { text-align: left; }
figure { margin: 1.2em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.92em; color: #333; margin-top: 0.4em; }
.notes { background: #fff8e1; border-left: 4px solid #f0ad4e; padding: 0.5em 1em; }
.warnings { background: #fdecea; border-left: 5px solid #c9302c; padding: 0.5em 1em; margin: 1em 0; }
.passed { background: #eaf6ec; border-left: 5px solid #3c963c; padding: 0.5em 1em; margin: 1em 0; }
nav ol { columns: 2; font-size: 0.92em; }
.small { font-size: 0.85em; color: #555; }
"""

# Writes the decode status of every <img> into the DOM once the page has loaded
# (for the headless-browser test; harmless to a reader).
_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    var good = imgs[i].complete && imgs[i].naturalWidth > 0;
    imgs[i].setAttribute("data-loaded", good ? "yes" : "no");
    imgs[i].setAttribute("data-natural-width", String(imgs[i].naturalWidth));
    if (good) { ok++; }
  }
  var s = document.getElementById("img-status");
  s.setAttribute("data-total", String(imgs.length));
  s.setAttribute("data-ok", String(ok));
  s.textContent = ok + " of " + imgs.length + " figures loaded";
});
"""


def data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` of PNG bytes."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def render_page(page: Page) -> str:
    """The HTML text of ``page`` (all text escaped; figures numbered in order)."""
    out: list[str] = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{escape(page.title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        f"<h1>{escape(page.title)}</h1>",
    ]
    if page.warnings:
        out.append('<div class="warnings" id="consistency-warnings" role="alert">')
        out.append(f"<strong>Failed consistency checks ({len(page.warnings)})</strong><ul>")
        out.extend(f"<li>{escape(w)}</li>" for w in page.warnings)
        out.append(f'</ul><p class="small">{escape(page.checked)}</p></div>')
    elif page.checked:
        out.append(f'<div class="passed" id="consistency-passed">{escape(page.checked)}</div>')
    if page.meta:
        out.append('<table class="meta">')
        out.extend(f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>" for k, v in page.meta)
        out.append("</table>")
    if page.notes:
        out.append('<div class="notes"><strong>Notes</strong><ul>')
        out.extend(f"<li>{escape(n)}</li>" for n in page.notes)
        out.append("</ul></div>")
    out.append("<nav><strong>Contents</strong><ol>")
    for i, section in enumerate(page.sections):
        anchor = section.anchor or f"s{i + 1}"
        section.anchor = anchor
        out.append(f'<li><a href="#{escape(anchor)}">{escape(section.title)}</a></li>')
    out.append("</ol></nav>")
    number = 0
    for section in page.sections:
        out.append(f'<section id="{escape(section.anchor)}">')
        out.append(f"<h2>{escape(section.title)}</h2>")
        if section.intro:
            out.append(f"<p>{escape(section.intro)}</p>")
        if section.html:
            out.append(section.html)
        for fig in section.figures:
            number += 1
            out.append(f'<figure id="fig-{escape(fig.slug)}">')
            out.append(
                f'<img src="{data_uri(fig.png)}" alt="Figure {number}: {escape(fig.title)}"'
                f' data-file="{escape(fig.filename)}">'
            )
            out.append(
                f"<figcaption><strong>Figure {number}. {escape(fig.title)}.</strong> {escape(fig.caption)}"
                f' <span class="small">({escape(fig.filename)})</span></figcaption>'
            )
            out.append("</figure>")
        out.append("</section>")
    out.append('<p id="img-status" class="small" hidden></p>')
    out.append(f"<script>{_SCRIPT}</script>")
    out.append("</body>")
    out.append("</html>")
    return "\n".join(out) + "\n"


def table_html(
    header: list[list[tuple[str, int]]], rows: list[list[str]], caption: str = "", left_columns: int = 1
) -> str:
    """A table: ``header`` rows of (text, colspan); body ``rows``, first ``left_columns`` left-aligned."""
    out = ["<table>"]
    if caption:
        out.append(f"<caption>{escape(caption)}</caption>")
    out.append("<thead>")
    for hrow in header:
        heads = []
        for j, (text, span) in enumerate(hrow):
            attrs = (f' colspan="{span}"' if span > 1 else "") + (' class="left"' if j < left_columns else "")
            heads.append(f"<th{attrs}>{escape(text)}</th>")
        out.append(f"<tr>{''.join(heads)}</tr>")
    out.append("</thead><tbody>")
    for row in rows:
        cells = "".join(
            f'<td class="left">{escape(c)}</td>' if j < left_columns else f"<td>{escape(c)}</td>"
            for j, c in enumerate(row)
        )
        out.append(f"<tr>{cells}</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)
