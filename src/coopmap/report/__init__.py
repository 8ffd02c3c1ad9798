"""The reports: one document model, rendered as Markdown and as one HTML page.

Modules:
    document: the blocks (paragraphs, tables of ours-beside-the-paper's cells, figure
        rows, key figures) and :class:`Report`, with ``to_markdown`` / ``to_html``.
    html: the HTML writer (one self-contained page, images embedded).
    reference: the paper's figures (Tables 1, 3, 4), in one place.
    results: typed scenario scores (:class:`ScenarioMetrics` from ``metrics.json``).
    tables: the table builders (Table 1, Table 3, Table 4, tracking, goals, timings).
    evaluation / scenario / demo: the reports of ``coopmap evaluate``, ``coopmap map``
        and ``coopmap demo``.

The package imports no scenario-running code, so ``coopmap.scenario.run`` can use it
without an import cycle.
"""

from coopmap.report.document import (
    Block,
    Bullets,
    Cell,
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
from coopmap.report.reference import (
    PAPER_HEADLINE,
    PAPER_MAP,
    PAPER_TABLE1,
    PAPER_TABLE3,
    PAPER_TABLE3_TOTAL,
    PAPER_TABLE4,
)
from coopmap.report.results import ScenarioMetrics
from coopmap.report.scenario import scenario_report, write_scenario_report

__all__ = [
    "PAPER_HEADLINE",
    "PAPER_MAP",
    "PAPER_TABLE1",
    "PAPER_TABLE3",
    "PAPER_TABLE3_TOTAL",
    "PAPER_TABLE4",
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
    "ScenarioMetrics",
    "Section",
    "Table",
    "scenario_report",
    "write_scenario_report",
]
