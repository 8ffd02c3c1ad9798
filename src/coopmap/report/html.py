"""HTML rendering of a :class:`~coopmap.report.document.Report`: one self-contained page."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from coopmap.report.document import (
    Block,
    Bullets,
    Cell,
    KeyFigures,
    Pair,
    Paragraph,
    Report,
    Row,
    Table,
)

__all__ = ["render_html"]


def render_html(report: Report, base_dir: str | Path) -> str:
    """One self-contained HTML page; images under ``base_dir`` embedded as data URIs."""
    base = Path(base_dir)
    toc = "".join(
        f'<a href="#s{k}">{html.escape(s.title)}</a>' for k, s in enumerate(report.sections)
    )
    body = [
        f"<header><h1>{html.escape(report.title)}</h1>",
        f'<p class="lead">{_inline_html(report.lead)}</p>' if report.lead else "",
        f"<nav>{toc}</nav></header>",
    ]
    for k, s in enumerate(report.sections):
        body.append(f'<section id="s{k}"><h2>{html.escape(s.title)}</h2>')
        body += [_block_html(b, base) for b in s.blocks]
        body.append("</section>")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(report.title)}</title><style>{_CSS}</style></head>"
        "<body><main>" + "\n".join(body) + "</main></body></html>\n"
    )


def _inline_html(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)


def _cell_html(c: Cell, tag: str) -> str:
    if isinstance(c, Pair):
        inner = f'<span class="ours">{html.escape(c.ours)}</span>'
        if c.paper != "-":
            inner += f' <span class="paper">{html.escape(c.paper)}</span>'
        return f'<{tag} class="num">{inner}</{tag}>'
    numeric = bool(re.fullmatch(r"[-+]?[\d.,]+\s*%?|-", c.strip())) if c else False
    return f"<{tag}{' class=num' if numeric else ''}>{_inline_html(c)}</{tag}>"


def _data_uri(path: Path) -> str:
    mime = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}
    kind = mime.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{kind};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _block_html(b: Block, base: Path) -> str:
    if isinstance(b, Row):
        return '<div class="row">' + "".join(_block_html(x, base) for x in b.blocks) + "</div>"
    if isinstance(b, KeyFigures):
        cards = "".join(
            f'<div class="card"><div class="v">{html.escape(ours)}</div>'
            f'<div class="k">{html.escape(label)}</div>'
            + (f'<div class="p">paper {html.escape(paper)}</div>' if paper != "-" else "")
            + "</div>"
            for label, ours, paper in b.items
        )
        return f'<div class="cards">{cards}</div>'
    if isinstance(b, Paragraph):
        return f"<p>{_inline_html(b.text)}</p>"
    if isinstance(b, Bullets):
        return "<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b.items) + "</ul>"
    if isinstance(b, Table):
        head = "".join(f"<th>{_inline_html(h)}</th>" for h in b.header)
        rows = []
        for k, row in enumerate(b.rows):
            cls = ' class="em"' if k in b.emphasis else ""
            rows.append(f"<tr{cls}>" + "".join(_cell_html(c, "td") for c in row) + "</tr>")
        cap = f"<caption>{_inline_html(b.caption)}</caption>" if b.caption else ""
        return (
            f'<div class="tw"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(rows)}</tbody></table></div>"
        )
    items = []
    for f in b.items:
        path = base / f.path
        style = []
        if f.width:
            style.append(f"width:{f.width}px")
        if f.pixelated:
            style.append("image-rendering:pixelated")
        src = _data_uri(path) if path.is_file() else html.escape(f.path)
        items.append(
            f'<figure><img src="{src}" alt="{html.escape(f.caption)}" '
            f'data-file="{html.escape(f.path)}" style="{";".join(style)}">'
            f"<figcaption>{_inline_html(f.caption)}</figcaption></figure>"
        )
    return f'<div class="figs">{"".join(items)}</div>'


_CSS = """
:root{--fg:#1d2430;--muted:#6b7480;--line:#e3e6ea;--band:#f6f7f9;--accent:#1f6feb}
*{box-sizing:border-box}
body{margin:0;background:#eef1f4;color:var(--fg);
font:15px/1.5 -apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif}
main{max-width:1360px;margin:0 auto;padding:24px 32px 48px;background:#fff;min-height:100vh}
header{border-bottom:3px solid var(--accent);margin-bottom:12px;padding-bottom:8px}
h1{font-size:28px;margin:4px 0 6px}
h2{font-size:20px;margin:28px 0 10px;padding-bottom:4px;border-bottom:1px solid var(--line)}
.lead{font-size:16px;color:#39424e;margin:4px 0 10px}
nav a{display:inline-block;margin:0 14px 4px 0;color:var(--accent);text-decoration:none;
font-size:13px}
code{font:13px/1.3 ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;background:var(--band);
padding:1px 4px;border-radius:3px}
.tw{overflow-x:auto;margin:8px 0 14px}
table{border-collapse:collapse;font-size:13.5px;min-width:50%}
caption{caption-side:bottom;text-align:left;color:var(--muted);font-size:12.5px;padding-top:6px}
th{background:#27313f;color:#fff;font-weight:600;text-align:left;padding:6px 10px;white-space:nowrap}
td{padding:4px 10px;border-bottom:1px solid var(--line)}
tbody tr:nth-child(even){background:var(--band)}
tr.em td{font-weight:700;border-top:2px solid #9aa3ad}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.ours{font-weight:600}
.paper{color:var(--muted);font-size:12px;font-weight:400}
.paper::before{content:"("}.paper::after{content:")"}
.figs{display:flex;flex-wrap:wrap;gap:16px;align-items:flex-start;margin:8px 0 12px}
figure{margin:0;max-width:100%}
figure img{display:block;max-width:100%;border:1px solid var(--line);border-radius:4px;
background:#111}
.row{display:flex;flex-wrap:wrap;gap:24px;align-items:flex-start}
.row .tw{margin-top:0}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(132px,1fr));gap:10px;
margin:14px 0 6px}
.card{background:var(--band);border-left:4px solid var(--accent);padding:8px 12px;
border-radius:4px}
.card .v{font-size:20px;font-weight:700;font-variant-numeric:tabular-nums;white-space:nowrap}
.card .k{font-size:12.5px;color:#39424e}
.card .p{font-size:12px;color:var(--muted)}
ul{margin:6px 0 10px;padding-left:22px}li{margin:3px 0}
figcaption{font-size:12.5px;color:var(--muted);margin-top:4px;max-width:640px}
"""
