"""The report package: one document, two writers; the table builders; typed metrics."""

from __future__ import annotations

import re

import numpy as np
import pytest

from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES, CLASSES
from coopmap.evaluate import EvalResult, results_table
from coopmap.metrics.detection import DetectionAccumulator
from coopmap.metrics.segmentation import SegmentationAccumulator
from coopmap.report import (
    PAPER_TABLE1,
    PAPER_TABLE3,
    Figure,
    Figures,
    Pair,
    Paragraph,
    Report,
    ScenarioMetrics,
    Section,
    Table,
    scenario_report,
)
from coopmap.report.evaluation import evaluation_report
from coopmap.report.tables import FEW_BOXES, table1


def _metrics(classes: list[str] | None = ["person", "cart"]) -> dict:  # noqa: B006
    """A run's metrics.json: person and cart in the scenario, p3dx painted by a false
    detection only (a zero row in the map scores)."""
    per = {
        "person": {"precision": 0.8, "recall": 0.6, "iou": 0.5, "samples": 10},
        "cart": {"precision": 0.9, "recall": 0.9, "iou": 0.8, "samples": 10},
        "p3dx": {"precision": 0.0, "recall": 0.0, "iou": 0.0, "samples": 3},
    }
    loc = {
        "person": {"x_err": 0.02, "y_err": 0.01, "yaw_err": 0.1, "samples": 12},
        "cart": {"x_err": 0.01, "y_err": 0.02, "yaw_err": 0.05, "samples": 100},
    }
    m = {
        "scenario": "s1", "source": "cnn", "seed": 3, "duration_s": 5.0, "ticks": 50,
        "robots": ["r1", "r2"],
        "map": {"per_class": per, "mean_precision": 0.567, "mean_recall": 0.5,
                "mean_iou": 0.433, "snapshots": 10},
        "localization": {"x_err": 0.011, "y_err": 0.019, "yaw_err": 0.056,
                         "per_class": loc, "matched": 112},
        "tracking": {"id_switches": 2, "mota": 0.5, "idf1": 0.7, "motp": 0.1,
                     "precision": 0.9, "recall": 0.8, "fragmentations": 1},
        "velocity": {"speed_err": 0.1, "per_class": {"person": 0.2}},
        "goals": {"map.mean_iou >= 0.80": {"value": 0.433, "met": False}},
        "timings": {"builder_step": {"mean_ms": 1.0, "median_ms": 1.0, "p95_ms": 2.0,
                                     "max_ms": 3.0, "count": 50}, "wall_s": 12.0},
    }  # fmt: skip
    if classes is not None:
        m["classes"] = classes
    return m


def test_markdown_and_html_render_the_same_document(tmp_path) -> None:
    (tmp_path / "pic.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    report = Report(
        "T",
        "lead with `code`",
        [
            Section(
                "S",
                [
                    Paragraph("**bold** text"),
                    Table(["a", "b"], [["x <y>", Pair("1.00", "2.00")]], caption="cap"),
                    Figures([Figure("pic.png", "a picture", 300)]),
                ],
            )
        ],
    )
    md, page = report.to_markdown(), report.to_html(tmp_path)
    assert "| x <y> | 1.00 (2.00) |" in md and "![a picture](pic.png)" in md
    assert "x &lt;y&gt;" in page and "<b>bold</b>" in page and "<code>code</code>" in page
    assert re.search(r'<span class="ours">1\.00</span> <span class="paper">2\.00</span>', page)
    assert 'src="data:image/png;base64,' in page and 'data-file="pic.png"' in page


def test_scenario_metrics_are_typed_and_read_back() -> None:
    m = ScenarioMetrics.from_dict(_metrics())
    assert m.map.per_class["cart"].iou == pytest.approx(0.8)
    assert m.localization.per_class["person"].samples == 12 and m.localization.matched == 112
    assert m.tracking is not None and m.tracking.id_switches == 2
    assert m.timings["builder_step"].p95_ms == 2.0 and m.wall_s == 12.0
    assert not m.goals["map.mean_iou >= 0.80"].met
    assert m.present_classes() == ["person", "cart"]
    assert m.false_positive_classes() == ["p3dx"]
    # an older metrics.json without "classes": the classes with matches or some recall
    old = ScenarioMetrics.from_dict(_metrics(None))
    assert old.present_classes() == ["person", "cart"]
    assert ScenarioMetrics.from_dict({**_metrics(), "tracking": {}}).tracking is None


def test_table3_has_rows_only_for_the_scenarios_classes() -> None:
    md = scenario_report(_metrics(), figures=False).to_markdown()
    rows = [line for line in md.splitlines() if line.startswith("| ") and "(" in line]
    labels = [r.split("|")[1].strip() for r in rows if r.split("|")[1].strip()[:1].isdigit()]
    assert labels == ["0: Person", "6: Cart"]  # label-file ids, no P3-DX or RB-Kairos row
    assert f"| 0: Person | 80.00 ({PAPER_TABLE3['person'][0]:.2f})" in md
    assert "10: Pioneer 3-DX" in md and "false detections only" in md  # in the caption
    assert f"fewer than {FEW_BOXES} matches" in md and "0: Person." in md  # 12 matches


def test_table3_figures_reference_the_run_folder() -> None:
    report = scenario_report(_metrics())
    assert {f.path for f in report.figures()} >= {"map_semantic.png", "errors.png"}


def _eval(n_person: int, n_cart: int) -> EvalResult:
    det, seg = DetectionAccumulator(), SegmentationAccumulator()
    for k in range(max(n_person, n_cart)):
        rows = [[0, 2.0, 0.0, 0.0, 0.5, 0.4, 1.7, 0.0]] if k < n_person else []
        rows += [[6, 5.0, 1.0, 0.0, 0.6, 1.0, 1.1, 0.0]] if k < n_cart else []
        gt = Boxes.from_rows(np.array(rows).reshape(-1, 8))
        det.add(gt.with_(score=np.full(len(gt), 0.9, np.float32)), gt)
    g = np.zeros((8, 8), np.uint8)
    g[:2, :2] = 1
    seg.add(g, g)
    return EvalResult(det.result(), seg.result(), max(n_person, n_cart))


def test_table1_ids_are_the_label_files_and_few_boxes_get_a_note() -> None:
    ev = _eval(n_person=FEW_BOXES + 5, n_cart=4)
    t = table1(ev)[0]
    assert isinstance(t, Table)
    labels = [r[0] for r in t.rows]
    assert labels[0].startswith("Background") and labels[1] == "0: Person"
    assert labels[1 + 6] == "6: Cart" and labels[-1] == "Total w/o background"
    cart = t.rows[1 + 6]
    assert isinstance(cart[4], Pair) and cart[4].ours.endswith("†") and cart[-1] == "4"
    person = t.rows[1]
    assert isinstance(person[4], Pair) and not person[4].ours.endswith("†")
    assert person[4].paper == f"{100 * PAPER_TABLE1['person'][3]:.2f}"
    assert "Cart (4)" in t.caption and "Person" not in t.caption.split("†")[1]
    md = evaluation_report(ev).to_markdown()
    assert "| 6: Cart | " in md and "100.00 † (94.51)" in md


def test_evaluate_table_fits_80_columns_without_cutting_class_names() -> None:
    from rich.console import Console

    console = Console(width=80, record=True, color_system=None)
    console.print(results_table(_eval(3, 3)))
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    for name in CLASS_NAMES:
        assert re.search(rf"\b{name}\b", text), name
    assert "…" not in text


def test_cli_help_has_no_bool_placeholder_and_a_whole_demo_line() -> None:
    from typer.testing import CliRunner

    from coopmap.cli import app

    runner = CliRunner()
    top = runner.invoke(app, ["--help"], env={"COLUMNS": "80"}, terminal_width=80)
    assert top.exit_code == 0 and "<bool>" not in top.output
    flat = " ".join(re.sub(r"[│╭╮╰╯─]", " ", top.output).split())
    assert "demo Run the whole system on paper1 and write one report (HTML and Markdown)." in flat
    for cmd in (["map"], ["demo"], ["evaluate"], ["detect"], ["ros", "launch"], ["train"]):
        out = runner.invoke(app, [*cmd, "--help"], env={"COLUMNS": "80"}, terminal_width=80)
        assert out.exit_code == 0 and "<bool>" not in out.output, cmd
    assert len(CLASSES) == 14
