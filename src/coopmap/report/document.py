"""The report's document model: sections of paragraphs, tables and figure rows.

A report is built once as a :class:`Report` and written twice: :meth:`Report.to_markdown`
(GitHub-flavoured Markdown, images referenced by relative path) and
:meth:`Report.to_html` (one self-contained page, images embedded as data URIs;
:mod:`coopmap.report.html`).

Table cells are plain strings or :class:`Pair` s, "ours beside the paper's": Markdown
writes a pair as ``ours (paper)``, HTML as the bold figure with the paper's in grey.
Paragraph text knows two inline marks, ``**bold**`` and ```code```.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "Block",
    "Bullets",
    "Cell",
    "Figure",
    "Figures",
    "KeyFigures",
    "Pair",
    "Paragraph",
    "Report",
    "Row",
    "Section",
    "Table",
]


@dataclass(frozen=True)
class Pair:
    """One table cell holding our figure and the paper's (already formatted; "-" if none)."""

    ours: str
    paper: str


Cell = str | Pair


@dataclass
class Paragraph:
    """A paragraph of text with ``**bold**`` and ```code``` marks."""

    text: str


@dataclass
class Table:
    """A table: header strings, rows of cells; ``emphasis`` = indices of rows set in bold."""

    header: list[str]
    rows: list[list[Cell]]
    caption: str = ""
    emphasis: tuple[int, ...] = ()


@dataclass
class Figure:
    """An image file (path relative to the report's folder) with a caption.

    ``width``: display width in CSS pixels (None: natural size up to the column);
    ``pixelated``: scale without smoothing (small raster maps).
    """

    path: str
    caption: str
    width: int | None = None
    pixelated: bool = False


@dataclass
class Figures:
    """A row of figures, wrapped to the page width."""

    items: list[Figure]


@dataclass
class Bullets:
    """A bulleted list; items know the same marks as a paragraph."""

    items: list[str]


@dataclass
class KeyFigures:
    """Headline figures: (label, ours, paper's or "-"); cards in HTML, a table in Markdown."""

    items: list[tuple[str, str, str]]


@dataclass
class Row:
    """Blocks side by side in HTML (one after the other in Markdown)."""

    blocks: list[Paragraph | Table | Figures]


Block = Paragraph | Bullets | Table | Figures | KeyFigures | Row


@dataclass
class Section:
    """A titled section of blocks."""

    title: str
    blocks: list[Block] = field(default_factory=list)


@dataclass
class Report:
    """The whole page: a title, a lead paragraph, sections."""

    title: str
    lead: str = ""
    sections: list[Section] = field(default_factory=list)

    def figures(self) -> list[Figure]:
        """Every figure of the report, in order."""
        return [
            f for s in self.sections for b in s.blocks if isinstance(b, Figures) for f in b.items
        ]

    # markdown ---------------------------------------------------------------------------
    def to_markdown(self) -> str:
        """GitHub-flavoured Markdown; images by relative path."""
        lines = [f"# {self.title}", ""]
        if self.lead:
            lines += [self.lead, ""]
        for s in self.sections:
            lines += [f"## {s.title}", ""]
            for b in s.blocks:
                lines += [*_block_markdown(b), ""]
        return "\n".join(lines).rstrip() + "\n"

    # html -------------------------------------------------------------------------------
    def to_html(self, base_dir: str | Path) -> str:
        """One self-contained HTML page; images under ``base_dir`` embedded as data URIs."""
        from coopmap.report.html import render_html

        return render_html(self, base_dir)


def _cell_markdown(c: Cell) -> str:
    return f"{c.ours} ({c.paper})" if isinstance(c, Pair) else c


def _block_markdown(b: Block) -> list[str]:
    if isinstance(b, Row):
        return [line for inner in b.blocks for line in [*_block_markdown(inner), ""]][:-1]
    if isinstance(b, KeyFigures):
        rows: list[list[Cell]] = [[label, ours, paper] for label, ours, paper in b.items]
        return _block_markdown(Table(["", "ours", "paper"], rows))
    if isinstance(b, Paragraph):
        return [b.text]
    if isinstance(b, Bullets):
        return [f"- {item}" for item in b.items]
    if isinstance(b, Table):
        out = ["| " + " | ".join(b.header) + " |", "|" + "---|" * len(b.header)]
        for k, row in enumerate(b.rows):
            cells = [_cell_markdown(c) for c in row]
            if k in b.emphasis:
                cells = [f"**{c}**" if c else c for c in cells]
            out.append("| " + " | ".join(cells) + " |")
        if b.caption:
            out += ["", f"*{b.caption}*"]
        return out
    return [f"![{f.caption}]({f.path})  \n*{f.caption}*\n" for f in b.items]
