"""``coopmap generate``: write a synthetic, annotated LiDAR dataset."""

from __future__ import annotations

import time
from pathlib import Path

import typer

__all__ = ["register"]

EPILOG = """Examples:

  coopmap generate --out data --num 10593 --seed 0 --workers 2     # the paper's size, 3 splits

  coopmap generate --out data --num 200 --seed 1 --split val       # all 200 into data/val

  coopmap generate --out data --num 10593 --seed 0 --shard 3/8     # one of 8 batch jobs

Without --split the samples are divided 75.52 / 5.93 / 18.9 % into train / val / test;
each split draws its scenes and hall layouts from its own seed stream, so test scenes never
occur in training. The same arguments give byte-identical files whatever --workers or
--shard (on one kind of CPU; another may differ in the last bit of a float); an interrupted run resumes where it stopped (complete samples are skipped).
Layout per split: lidar/NNNNNN.bin, label/NNNNNN.txt, seg_labels/NNNNNN.png,
instances/NNNNNN.png, meta.json (see coopmap.dataset).
"""


def generate(
    out: Path = typer.Option(
        ..., "--out", help="Dataset root; splits go to OUT/train, OUT/val, OUT/test."
    ),
    num: int = typer.Option(
        ..., "--num", min=1, help="Number of samples (over all splits unless --split)."
    ),
    seed: int = typer.Option(0, "--seed", min=0, help="Dataset seed."),
    split: str | None = typer.Option(
        None, "--split", help="Put all samples in this split: train, val or test."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="Generator YAML (default configs/sim/default.yaml)."
    ),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes."),
    shard: str | None = typer.Option(
        None, "--shard", help="I/N: only sample indices with index % N == I."
    ),
) -> None:
    """Generate annotated synthetic XT-32 scans: points, boxes, segmentation, instances."""
    from coopmap.sim.generate import parse_shard, plan

    shard_kn = parse_shard(shard)
    counts = plan(num, split)

    from rich.console import Console
    from rich.table import Table
    from tqdm import tqdm

    from coopmap.sim.generate import class_table_rows, generate_dataset, load_generator_config

    cfg = load_generator_config(config)
    console = Console()
    t0 = time.perf_counter()

    def bar(it, total):  # type: ignore[no-untyped-def]
        return tqdm(it, total=total, desc="generate", unit="sample", dynamic_ncols=True)

    metas = list(
        generate_dataset(
            out, counts, seed, cfg, workers=workers, shard=shard_kn, progress=bar
        ).values()
    )
    elapsed = time.perf_counter() - t0
    for m in metas:
        console.print(
            f"{m['split']}: {m['samples_written']}/{m['num_samples']} samples in {out / m['split']}"
        )

    table = Table(title=f"Boxes per class (samples containing the class) — {out}")
    table.add_column("class")
    names = [m["split"] for m in metas]
    for s in names:
        table.add_column(s, justify="right")
    for cls_name, boxes, samples in class_table_rows(metas):
        table.add_row(cls_name, *(f"{b} ({s})" for b, s in zip(boxes, samples, strict=True)))
    table.add_row(
        "[bold]samples[/]", *(str(m.get("samples_written", 0)) for m in metas), end_section=True
    )
    console.print(table)
    console.print(f"done in {elapsed:.1f} s")


def register(app: typer.Typer) -> None:
    app.command("generate", epilog=EPILOG)(generate)
