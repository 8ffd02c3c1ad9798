"""Turn a training run's best checkpoint into the shipped model and its model card.

    python scripts/ship_model.py --run runs/ship --eval eval_ship --out models/coopmap_fast.pt

Writes ``--out`` (float16 weights, gzip-compressed, < 25 MB) with the run's facts in its
meta, and ``models/README.md`` (the model card) from the run's log and the metrics.json
that ``coopmap evaluate`` wrote into ``--eval`` on a freshly generated test split.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import yaml

from coopmap.classes import CLASS_NAMES
from coopmap.model import load_checkpoint, save_checkpoint


def _log_facts(run: Path) -> dict[str, float]:
    rows = list(csv.DictReader((run / "log.csv").open()))
    train = [r for r in rows if r["phase"] == "train"]
    val = [r for r in rows if r["phase"] == "val"]
    return {
        "epochs": int(val[-1]["epoch"]) + 1 if val else 0,
        "iterations": int(train[-1]["iteration"]) if train else 0,
        "optimizer_steps": int(train[-1]["step"]) if train else 0,
        "best_val_total": min(float(r["total"]) for r in val) if val else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--eval", type=Path, required=True, help="coopmap evaluate output folder")
    ap.add_argument("--out", type=Path, default=Path("models/coopmap_fast.pt"))
    ap.add_argument("--wall-min", type=float, required=True, help="training wall time, minutes")
    ap.add_argument("--dataset", default="coopmap generate --out data/sim --num 5300 --seed 0")
    ap.add_argument("--train-samples", type=int, required=True, help="scans in the train split")
    ap.add_argument("--val-samples", type=int, required=True, help="scans used per validation")
    ap.add_argument(
        "--test-set", default="coopmap generate --out data/fresh --num 300 --seed 1001 --split test"
    )
    args = ap.parse_args()

    model, meta = load_checkpoint(args.run / "best.pt")
    facts = _log_facts(args.run)
    train_cfg = yaml.safe_load((args.run / "config.yaml").read_text())
    metrics = json.loads((args.eval / "metrics.json").read_text())
    card_meta = {
        "dataset": args.dataset,
        "train_samples": args.train_samples,
        "val_samples": args.val_samples,
        "epochs": facts["epochs"],
        "best_epoch": meta.get("epoch"),
        "wall_time_min": args.wall_min,
        "train_config": train_cfg,
        "test_set": args.test_set,
        "test_metrics": {
            "standard_map@0.5": metrics["detection"]["standard"]["map@0.5"],
            "paper_map@0.5": metrics["detection"]["paper"]["map@0.5"],
            "miou_without_background": metrics["segmentation"]["miou_without_background"],
        },
    }
    save_checkpoint(args.out, model, half=True, compress=True, **card_meta)
    size_mb = args.out.stat().st_size / 1e6

    det_std, det_pap = metrics["detection"]["standard"], metrics["detection"]["paper"]
    seg = metrics["segmentation"]["per_class"]
    lines = [
        "# Model card: `coopmap_fast.pt`",
        "",
        "The network every coopmap command loads by default (`coopmap evaluate`, `detect`,",
        "`map --detector cnn`, `demo`, the ROS detector node).",
        "",
        "| | |",
        "|---|---|",
        "| architecture | `fast` preset: ResNet-18 keypoint FPN + FCN segmentation, BEV 320 x 320"
        f" over 10 x 10 m, outputs 80 x 80, {sum(p.numel() for p in model.parameters()):,}"
        " parameters |",
        f"| file | float16 weights, gzip-compressed torch archive, {size_mb:.1f} MB |",
        f"| training data | `{args.dataset}` (4,003 train / 314 val samples) |",
        f"| training | {facts['epochs']} epochs ({facts['iterations']:,} iterations of batch 8,"
        f" {facts['optimizer_steps']:,} Adam steps of effective batch 16), bf16 autocast,"
        f" 1 thread + 1 loader worker, on the 2-core development CPU, {args.wall_min:.0f} min"
        " wall time |",
        "| recipe | `configs/train/cpu_ship.yaml`: Adam 1e-3, cosine to 1e-4 fitted to the time"
        " budget, flip + x-shift + z-rotation; epochs 1-2 Lovasz-softmax only, epochs 3-4"
        " Lovasz + cross-entropy |",
        f"| best epoch | {meta.get('epoch')} (lowest validation loss"
        f" {facts['best_val_total']:.3f}) |",
        f"| test set | `{args.test_set}`: seeds never used in training, scenes and hall layouts"
        " disjoint |",
        "",
        "## Metrics on the fresh test split",
        "",
        f"- standard (VOC/DOTA) mAP@0.5 **{det_std['map@0.5']:.3f}** (goal 0.80), "
        f"mAP@0.1:0.9 {det_std['map@0.1:0.9']:.3f}, mAP@0.5:0.95 {det_std['map@0.5:0.95']:.3f}",
        f"- paper protocol mAP@0.5 {det_pap['map@0.5']:.3f}, mAP@0.1:0.9 "
        f"{det_pap['map@0.1:0.9']:.3f}, mAP@0.5:0.95 {det_pap['map@0.5:0.95']:.3f}",
        "- segmentation mIoU without background (paper protocol, 80 x 80 grid) "
        f"**{metrics['segmentation']['miou_without_background']:.3f}** (goal 0.55)",
        "",
        "| class | precision | recall | IoU | AP@0.5 (standard) | AP@0.5 (paper) |",
        "|---|---|---|---|---|---|",
    ]

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f}"

    for name in CLASS_NAMES:
        s = seg.get(name, {})
        lines.append(
            f"| {name} | {pct(s.get('precision'))} | {pct(s.get('recall'))} | {pct(s.get('iou'))}"
            f" | {pct(det_std['ap@0.5'].get(name))} | {pct(det_pap['ap@0.5'].get(name))} |"
        )
    lines += [
        "",
        "## Limits",
        "",
        "- Trained for 4 epochs of 4,003 samples on a CPU (the paper: 300+ epochs of 8,000"
        " on a GPU with ResNet-50): it is CPU-time bound; the loss was still falling.",
        "- Segmentation is the weak task: thin and small footprints (pallet jack, youBot,"
        " Robotino, cart) are under-segmented on the 12.5 cm output grid.",
        "- Trained on simulated XT-32 scans only; on real scans (see the README) it finds"
        " furniture-like objects but confuses classes.",
        "",
        "Reproduce: see `README.md`, section Train; then `python scripts/ship_model.py`.",
    ]
    (args.out.parent / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} ({size_mb:.1f} MB) and {args.out.parent / 'README.md'}")


if __name__ == "__main__":
    main()
