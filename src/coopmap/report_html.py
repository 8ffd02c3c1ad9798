"""Deprecated: the report lives in :mod:`coopmap.report`; these names are re-exported."""

from coopmap.report.demo import build_report, summary_figures
from coopmap.report.document import (
    Bullets,
    Figure,
    Figures,
    KeyFigures,
    Pair,
    Paragraph,
    Report,
    Row,
    Section,
    Table,
)
from coopmap.report.reference import PAPER_TABLE4

__all__ = [
    "PAPER_TABLE4",
    "Bullets",
    "Figure",
    "Figures",
    "KeyFigures",
    "Pair",
    "Paragraph",
    "Report",
    "Row",
    "Section",
    "Table",
    "build_report",
    "summary_figures",
]
