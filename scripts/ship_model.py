"""Ship a training run's best checkpoint as the default model and write its model card.

    python scripts/ship_model.py --run runs/rand6 --recipe cpu_rand6 \\
        --dataset "coopmap generate --out data/rand --num 9000 --seed 0 --split train \\
                   --config randomised" \\
        --eval "paper's mount (seed 1001)" eval/new_nom eval/old_nom \\
        --eval "randomised mounts, true floor (seed 3003)" eval/new_rand eval/old_rand \\
        --eval "randomised mounts, --ground auto" eval/new_auto eval/old_auto \\
        --limits limits.md --out src/coopmap/models/coopmap_fast.pt

Each ``--eval LABEL NEW OLD`` names two ``coopmap evaluate`` output folders of the same
test split, same code: NEW for the run's ``best.pt``, OLD for the model shipped now.
The first split decides (issue 12's rule): the run ships only when its standard
mAP@0.5 there is higher than the shipped model's; otherwise nothing is written and the
script exits with 1. ``--card-only`` writes the card (``--card``) and leaves the weights
alone, e.g. to document a run that did not ship.

Writes ``--out`` (float16 weights, gzip-compressed; the run's facts in its meta) and
``--card`` (default: README.md beside ``--out``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from coopmap.classes import CLASS_NAMES

GOALS = {"map@0.5": 0.85, "map@0.5:0.95": 0.45, "seg": 0.55, "class_ap": 0.70}


@dataclass(frozen=True)
class RunFacts:
    """What a training run's ``log.csv`` and ``config.yaml`` say about it."""

    config: dict[str, Any]
    iterations: int
    optimizer_steps: int
    samples: int  # training samples seen (iterations x batch size)
    wall_min: float  # wall time to the last log row, minutes
    samples_per_s: float  # mean over the logged training windows
    val_totals: list[float]  # validation loss after each validation


def run_facts(run: Path) -> RunFacts:
    """Read ``run/log.csv`` and ``run/config.yaml`` of a ``coopmap train`` run."""
    log, cfg_path = run / "log.csv", run / "config.yaml"
    for p in (log, cfg_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p}: not found (is {run} a coopmap train output folder?)")
    rows = list(csv.DictReader(log.open()))
    train = [r for r in rows if r["phase"] == "train"]
    val = [r for r in rows if r["phase"] == "val"]
    if not train:
        raise ValueError(f"{log}: no training rows")
    config = yaml.safe_load(cfg_path.read_text())
    iterations = int(train[-1]["iteration"])
    speeds = [float(r["samples_per_s"]) for r in train if r.get("samples_per_s")]
    return RunFacts(
        config=config,
        iterations=iterations,
        optimizer_steps=int(train[-1]["step"]),
        samples=iterations * int(config["data"]["batch_size"]),
        wall_min=max(float(r["wall_s"]) for r in rows) / 60.0,
        samples_per_s=sum(speeds) / len(speeds) if speeds else float("nan"),
        val_totals=[float(r["total"]) for r in val],
    )


def scores(metrics: dict[str, Any]) -> dict[str, float | None]:
    """The card's figures from one ``coopmap evaluate`` metrics.json."""
    std, pap = metrics["detection"]["standard"], metrics["detection"]["paper"]
    fused = metrics.get("segmentation_fused") or {}
    argmax = metrics.get("segmentation_argmax") or {}
    return {
        "map@0.5": std["map@0.5"],
        "map@0.1:0.9": std["map@0.1:0.9"],
        "map@0.5:0.95": std["map@0.5:0.95"],
        "paper map@0.5": pap["map@0.5"],
        "seg": metrics["segmentation"]["miou_without_background"],
        "seg fused": fused.get("miou_without_background"),
        "seg argmax": argmax.get("miou_without_background"),
    }


def beats(new: dict[str, Any], old: dict[str, Any]) -> bool:
    """The ship rule: a higher standard mAP@0.5 on the deciding split."""
    return bool(scores(new)["map@0.5"] > scores(old)["map@0.5"])  # type: ignore[operator]


def _per_class(metrics: dict[str, Any], what: str) -> dict[str, float | None]:
    """Per class name: standard AP@0.5 (``what="ap"``) or the head's segmentation IoU ("seg")."""
    if what == "ap":
        ap: dict[str, float | None] = metrics["detection"]["standard"]["ap@0.5"]
        return ap
    return {k: v["iou"] for k, v in metrics["segmentation"]["per_class"].items()}


def _f(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _e(v: float) -> str:
    """1e-4 rather than 0.0001."""
    return f"{v:.0e}".replace("e-0", "e-") if v < 1e-2 else f"{v:g}"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def card(
    facts: RunFacts,
    evals: list[tuple[str, dict[str, Any], dict[str, Any]]],
    *,
    recipe: str,
    dataset: str,
    train_samples: int,
    arch: str,
    parts: dict[str, int],
    size_mb: float | None,
    shipped: bool,
    limits: str = "",
    reproduce: str = "",
    test_sets: str = "",
) -> str:
    """The model card (Markdown) of a run, before / after on every ``evals`` split.

    ``evals``: (label, metrics.json of the run, metrics.json of the shipped model) per
    split, the deciding split first; ``arch``: the model in words; ``parts``: parameter
    count per top-level module; ``size_mb``: the weights file (None: not written).
    """
    cfg = facts.config
    d, optim = cfg["data"], cfg["optim"]
    epochs = facts.samples / train_samples
    amp = "bf16 autocast" if cfg.get("amp") and cfg.get("amp_cpu", True) else "fp32"
    warm = cfg.get("init_weights")
    if not warm:
        provenance = "trained from scratch"
    elif warm == "shipped":
        provenance = "a warm restart of the previous shipped model (`init_weights: shipped`)"
    else:
        provenance = f"a warm restart of the checkpoint `{warm}` (`init_weights`)"
    vals = ", ".join(f"{v:.3f}" for v in facts.val_totals) or "-"
    total = sum(parts.values())
    part_text = ", ".join(f"{k} {v:,}" for k, v in parts.items())
    title = "`coopmap_fast.pt`" if shipped else f"the `{recipe}` run (not shipped)"
    if shipped:
        intro = (
            "The network every coopmap command loads by default (`coopmap evaluate`, `detect`,\n"
            "`map --detector cnn`, `demo`, the ROS detector node)."
        )
    elif beats(evals[0][1], evals[0][2]):
        intro = "A training run's candidate, documented without replacing the shipped model."
    else:
        intro = "A training run's candidate that did not beat the shipped model on the first split."
    size = "not written (card only)" if size_mb is None else f"{size_mb:.1f} MB"
    lines = [
        f"# Model card: {title}",
        "",
        intro,
        "",
        "| | |",
        "|---|---|",
        f"| architecture | `{cfg['preset']}` preset: {arch}, {total:,} parameters ({part_text}) |",
        f"| file | float16 weights, gzip-compressed torch archive, {size} |",
        f"| provenance | {provenance} |",
        f"| training data | `{dataset}` ({train_samples:,} scans); validation: "
        f"{d.get('max_val_samples') or 'all'} scans of the val split |",
        f"| training | {facts.iterations:,} iterations of batch {d['batch_size']} = "
        f"{facts.samples:,} samples ({epochs:.2f} epochs), {facts.optimizer_steps:,} Adam steps "
        f"of effective batch {d['effective_batch']}, {facts.wall_min:.0f} min wall, "
        f"{facts.samples_per_s:.2f} samples/s mean, {amp}, {cfg.get('threads')} compute "
        f"thread(s) + {d.get('workers')} loader worker(s) |",
        f"| recipe | `configs/train/{recipe}.yaml`: Adam {_e(optim['lr'])}, cosine to "
        f"{_e(optim['lr'] * optim['min_lr_factor'])} fitted to the time budget, "
        f"segmentation loss `{cfg.get('seg_loss')}`, seed {cfg.get('seed')} |",
        f"| validation loss | {vals} |",
        *([f"| test sets | {test_sets} |"] if test_sets else []),
        "",
        "## Metrics (`coopmap evaluate --data DIR/test`; before = the model shipped before, "
        "same split, same code)",
        "",
        "| split | model | mAP@0.5 std | mAP@0.1:0.9 | mAP@0.5:0.95 | mAP@0.5 paper "
        "| seg mIoU argmax | seg mIoU head | seg mIoU fused |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    name = "this" if shipped else "candidate"
    for label, new, old in evals:
        for who, m in (("before", old), (name, new)):
            s = scores(m)
            lines.append(
                f"| {label} | {who} | {_f(s['map@0.5'])} | {_f(s['map@0.1:0.9'])} "
                f"| {_f(s['map@0.5:0.95'])} | {_f(s['paper map@0.5'])} "
                f"| {_f(s['seg argmax'])} | {_f(s['seg'])} | {_f(s['seg fused'])} |"
            )
    first = scores(evals[0][1])
    ap = _per_class(evals[0][1], "ap")
    low = [
        f"{c} {_pct(ap[c])}"
        for c in CLASS_NAMES
        if (v := ap.get(c)) is not None and v < GOALS["class_ap"]
    ]
    reached = (
        (first["map@0.5"] or 0) >= GOALS["map@0.5"]
        and (first["map@0.5:0.95"] or 0) >= GOALS["map@0.5:0.95"]
        and (first["seg"] or 0) >= GOALS["seg"]
        and not low
    )
    lines += [
        "",
        f"Goals (issue 12, {evals[0][0]}): mAP@0.5 >= {GOALS['map@0.5']}, mAP@0.5:0.95 >= "
        f"{GOALS['map@0.5:0.95']}, head seg mIoU >= {GOALS['seg']}, every class AP@0.5 >= "
        f"{GOALS['class_ap']}: **{'reached' if reached else 'not reached'}** "
        f"({_f(first['map@0.5'], 4)} / {_f(first['map@0.5:0.95'], 4)} / {_f(first['seg'], 4)}"
        f"{'; below 0.70: ' + ', '.join(low) if low else ''}).",
        "",
    ]
    head = "| class | AP@0.5 " + evals[0][0] + " (before -> after) | seg IoU (before -> after)"
    second = evals[1] if len(evals) > 1 else None
    if second:
        head += f" | AP@0.5 {second[0]} (before -> after)"
    lines += [head + " |", "|---|---|---|" + ("---|" if second else "")]

    def pair(new: dict[str, Any], old: dict[str, Any], what: str, c: str) -> str:
        return f"{_pct(_per_class(old, what).get(c))} -> {_pct(_per_class(new, what).get(c))}"

    _, new0, old0 = evals[0]
    for c in CLASS_NAMES:
        row = f"| {c} | {pair(new0, old0, 'ap', c)} | {pair(new0, old0, 'seg', c)}"
        if second:
            row += f" | {pair(second[1], second[2], 'ap', c)}"
        lines.append(row + " |")
    counts = new0.get("detection_counts", {}).get("counts", {})
    if counts:
        sizes = ", ".join(f"{c} {counts[c]['gt']}" for c in CLASS_NAMES if c in counts)
        lines += ["", f"{evals[0][0]}, ground-truth boxes per class: {sizes}."]
    if limits.strip():
        lines += ["", "## Limits", "", limits.strip()]
    if reproduce:
        lines += ["", f"Reproduce: {reproduce}"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="coopmap train output folder")
    ap.add_argument("--recipe", required=True, help="configs/train/<recipe>.yaml of the run")
    ap.add_argument("--dataset", required=True, help="the command that made the train split")
    ap.add_argument(
        "--eval",
        nargs=3,
        action="append",
        required=True,
        metavar=("LABEL", "NEW", "OLD"),
        help="a split's label and the evaluate folders of the run and of the shipped model",
    )
    ap.add_argument("--out", type=Path, default=Path("src/coopmap/models/coopmap_fast.pt"))
    ap.add_argument("--card", type=Path, help="default: README.md beside --out")
    ap.add_argument("--limits", type=Path, help="Markdown for the card's Limits section")
    ap.add_argument("--test-sets", default="", help="how the test splits were made (Markdown)")
    ap.add_argument("--card-only", action="store_true", help="write the card, not the weights")
    args = ap.parse_args(argv)

    train_samples = _samples(args.dataset)
    facts = run_facts(args.run)
    evals = []
    for label, new_dir, old_dir in args.eval:
        pair = []
        for d in (new_dir, old_dir):
            p = Path(d) / "metrics.json"
            if not p.is_file():
                raise FileNotFoundError(f"--eval {label!r}: {p} not found")
            pair.append(json.loads(p.read_text()))
        evals.append((label, pair[0], pair[1]))
    if not beats(evals[0][1], evals[0][2]) and not args.card_only:
        new, old = scores(evals[0][1])["map@0.5"], scores(evals[0][2])["map@0.5"]
        print(
            f"not shipped: {args.run} has mAP@0.5 {new:.4f} on {evals[0][0]!r}, the shipped "
            f"model {old:.4f}; nothing written (--card-only documents the run)",
            file=sys.stderr,
        )
        return 1
    from coopmap.model import load_checkpoint, save_checkpoint  # torch: after the checks

    model, _ = load_checkpoint(args.run / "best.pt")
    parts = {n: sum(p.numel() for p in c.parameters()) for n, c in model.named_children()}
    mc, g = model.config, model.config.geometry
    arch = (
        f"{mc.backbone} backbone, `{mc.seg_head}` segmentation head, "
        + ("an `axis` output (yaw modulo pi; `yaw_axis`), " if mc.yaw_axis else "")
        + f"BEV {g.rows} x {g.cols} "
        f"over {g.max_x - g.min_x:g} x {g.max_y - g.min_y:g} m, outputs "
        f"{g.rows // mc.down_ratio} x {g.cols // mc.down_ratio}"
    )
    shipped = not args.card_only
    if shipped:
        meta = {
            "dataset": args.dataset,
            "train_samples": train_samples,
            "recipe": args.recipe,
            "iterations": facts.iterations,
            "samples_seen": facts.samples,
            "wall_time_min": round(facts.wall_min, 1),
            "train_config": facts.config,
            "test_metrics": {label: scores(new) for label, new, _ in evals},
        }
        save_checkpoint(args.out, model, half=True, compress=True, **meta)
    size_mb = args.out.stat().st_size / 1e6 if shipped else None
    text = card(
        facts,
        evals,
        recipe=args.recipe,
        dataset=args.dataset,
        train_samples=train_samples,
        arch=arch,
        parts=parts,
        size_mb=size_mb,
        shipped=shipped,
        limits=args.limits.read_text() if args.limits else "",
        test_sets=args.test_sets,
        reproduce="README, section Train; then `python scripts/ship_model.py` with the "
        "arguments of this run (its docstring shows them).",
    )
    card_path = args.card or args.out.parent / "README.md"
    card_path.write_text(text)
    print(f"wrote {card_path}" + (f" and {args.out} ({size_mb:.1f} MB)" if shipped else ""))
    return 0


def _samples(dataset: str) -> int:
    """The train split's size: the ``--num`` of the ``coopmap generate`` command."""
    words = dataset.split()
    k = words.index("--num") + 1 if "--num" in words else len(words)
    if k >= len(words) or not words[k].isdigit():
        raise ValueError(f"--dataset {dataset!r}: no --num N to read the train split's size from")
    return int(words[k])


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (FileNotFoundError, ValueError) as e:
        print(f"ship_model: {e}", file=sys.stderr)
        sys.exit(2)
