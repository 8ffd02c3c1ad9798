#!/usr/bin/env bash
# One-shot GPU training run for a lent machine (one H100, 16 CPU cores, 128 GB, no network),
# everything inside BUDGET_S (510 s) of wall time:
#   0. Python: .venv if it imports coopmap, else the machine's python3 with src/ on
#      PYTHONPATH; packages it lacks come from the wheels in .whl/ (made on a networked
#      machine by `scripts/gpu_wheels.sh`; the run must carry ".whl"), installed into
#      /tmp/coopmap_site; without open3d (its wheel is too large to travel) the simulator
#      casts rays through scripts/o3d_embree (the same Embree BVH, via embreex);
#   1. generate NUM (20,000) training and NUM_VAL (400) validation scans of the randomised
#      simulator with all cores, and a fresh test split of NUM_TEST (600) scans from a seed
#      never used for training;
#   2. train the `fast` preset on cuda (bf16 autocast, channels_last, DataLoader workers on
#      all cores but one), warm-started from the shipped model, for the time left
#      (--time-budget, cosine decay fitted to it);
#   3. evaluate best.pt and the shipped model on the same test split;
#   4. PAPER_MIN > 0: also train the `paper` preset for that many minutes (metrics only:
#      its weights are too large to come back).
# Results under $OUT (at most 8 files, each < 16 MB, as the device tool returns them):
#   fast.pt.part00, fast.pt.part01  the new weights (float16, compressed) in 15 MB pieces:
#                                   `cat fast.pt.part* > fast.pt`
#   log.csv, metrics.json, report.md  training log, `coopmap evaluate` of the new weights
#   metrics_shipped.json            the shipped model on the same test split
#   summary.txt                     timings, config, environment, the tables
#   run.log                         the whole console output
#
#   bash scripts/gpu_train.sh                    # on the GPU machine (OUT set by the tool)
#   OUT=/tmp/gpu_smoke bash scripts/gpu_train.sh --smoke   # CPU, tiny sizes, ~2-4 minutes
# Environment: OUT, BUDGET_S (510), NUM (20000), NUM_VAL (400), NUM_TEST (600), SEED (7100),
# TEST_SEED (915001), BATCH (64), WORKERS (nproc - 1), CONFIG (train YAML, default
# configs/train/cpu_rand2.yaml: the lead's recipe, with device/batch/workers overridden),
# SIM_CONFIG (configs/sim/randomised.yaml), LR (the config's), PAPER_MIN (0), DATA (reuse a
# generated dataset root instead of step 1).
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1 TQDM_DISABLE=1
T0=$(date +%s)
elapsed() { echo $(( $(date +%s) - T0 )); }

SMOKE=0
[ "${1:-}" = "--smoke" ] && SMOKE=1
OUT=${OUT:-/tmp/coopmap_gpu_train}
mkdir -p "$OUT"
exec > >(tee "$OUT/run.log") 2>&1

CFGDIR=src/coopmap/configs
CONFIG=${CONFIG:-$CFGDIR/train/cpu_rand2.yaml}
[ -f "$CONFIG" ] || CONFIG=$CFGDIR/train/cpu_ship.yaml
SIM_CONFIG=${SIM_CONFIG:-$CFGDIR/sim/randomised.yaml}
[ -f "$SIM_CONFIG" ] || SIM_CONFIG=$CFGDIR/sim/default.yaml
if [ "$SMOKE" = 1 ]; then
    export OMP_NUM_THREADS=1  # one thread per process: 2 spin-waiting threads crawl on a busy CPU
    BUDGET_S=${BUDGET_S:-600} NUM=${NUM:-16} NUM_VAL=${NUM_VAL:-4} NUM_TEST=${NUM_TEST:-4}
    BATCH=${BATCH:-4} WORKERS=${WORKERS:-1} DEVICE=cpu MAX_ITERS="--max-iterations 2" THREADS=1
    GEN_WORKERS=${GEN_WORKERS:-2}
else
    BUDGET_S=${BUDGET_S:-510} NUM=${NUM:-20000} NUM_VAL=${NUM_VAL:-400} NUM_TEST=${NUM_TEST:-600}
    BATCH=${BATCH:-64} WORKERS=${WORKERS:-$(( $(nproc) - 1 ))} DEVICE=cuda MAX_ITERS="" THREADS=2
    GEN_WORKERS=${GEN_WORKERS:-$(nproc)}
fi
SEED=${SEED:-7100}
TEST_SEED=${TEST_SEED:-915001}
PAPER_MIN=${PAPER_MIN:-0}
WORK=${WORK:-/tmp/coopmap_gpu_work}
mkdir -p "$WORK"

# 0. environment --------------------------------------------------------------------------
if [ -x .venv/bin/python ] && .venv/bin/python -c "import coopmap, torch" 2>/dev/null; then
    PY=.venv/bin/python
else
    PY=python3
    export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
    if ! "$PY" -c "import pydantic, shapely, trimesh" 2>/dev/null; then
        ls .whl/*.whl >/dev/null 2>&1 || { echo "missing packages and no .whl/ (run scripts/gpu_wheels.sh, carry .whl)"; exit 3; }
        "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
            --target /tmp/coopmap_site .whl/*.whl
        export PYTHONPATH="/tmp/coopmap_site:$PYTHONPATH"
    fi
    if ! "$PY" -c "import open3d" 2>/dev/null; then
        export PYTHONPATH="$PWD/scripts/o3d_embree:$PYTHONPATH"
    fi
fi
coopmap() { "$PY" -m coopmap "$@"; }
"$PY" - "$DEVICE" <<'EOF'
import sys
import open3d, torch
import coopmap
print(f"python {sys.version.split()[0]}, torch {torch.__version__}, open3d {open3d.__version__}, "
      f"cuda {torch.cuda.is_available()}")
assert sys.argv[1] == "cpu" or torch.cuda.is_available(), "no CUDA device: this run needs a GPU"
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    print(f"cuda:0 {p.name}, {p.total_memory / 2**30:.0f} GiB")
EOF
echo "[$(elapsed) s] environment ready ($PY), config $CONFIG, sim $SIM_CONFIG"

# 1. data ---------------------------------------------------------------------------------
if [ -z "${DATA:-}" ]; then
    DATA=$WORK/data
    rm -rf "$DATA" "$WORK/test"
    coopmap generate --out "$DATA" --num "$NUM" --seed "$SEED" --split train \
        --config "$SIM_CONFIG" --workers "$GEN_WORKERS" | tail -3
    echo "[$(elapsed) s] generated $NUM training scans"
    coopmap generate --out "$DATA" --num "$NUM_VAL" --seed "$SEED" --split val \
        --config "$SIM_CONFIG" --workers "$GEN_WORKERS" | tail -1
    coopmap generate --out "$WORK/test" --num "$NUM_TEST" --seed "$TEST_SEED" --split test \
        --config "$SIM_CONFIG" --workers "$GEN_WORKERS" | tail -1
fi
TEST=${TEST:-$WORK/test/test}
GEN_S=$(elapsed)
echo "[$GEN_S s] data ready: $DATA, test $TEST"

# 2. train fast ---------------------------------------------------------------------------
RESERVE_S=$(( SMOKE == 1 ? 0 : 75 + PAPER_MIN * 60 ))  # evaluation, weights, optional paper
TRAIN_MIN=$("$PY" -c "print(max(0.5, ($BUDGET_S - $(elapsed) - $RESERVE_S) / 60))")
"$PY" - "$CONFIG" "$WORK/train_fast.yaml" "$DEVICE" "$BATCH" "$WORKERS" "$THREADS" "${LR:-}" <<'EOF'
import sys
import yaml
from coopmap.train import load_train_config
src, dst, device, batch, workers, threads, lr = sys.argv[1:]
cfg = load_train_config(src).model_dump(mode="json")
cfg.update(device=device, amp=True, channels_last=True, tensorboard=False, epochs=60,
           val_every=1, fit_epochs_to_budget=True, log_every=10, threads=int(threads))
cfg["data"].update(batch_size=int(batch), effective_batch=max(int(batch), cfg["data"]["effective_batch"]),
                   workers=int(workers), prefetch_factor=4, max_val_samples=400)
if lr:
    cfg["optim"]["lr"] = float(lr)
open(dst, "w").write(yaml.safe_dump(cfg, sort_keys=False))
EOF
echo "[$(elapsed) s] training fast for $TRAIN_MIN min (batch $BATCH, $WORKERS workers, $DEVICE)"
rm -rf "$WORK/run_fast"
# shellcheck disable=SC2086
coopmap train --data "$DATA" --out "$WORK/run_fast" --config "$WORK/train_fast.yaml" \
    --time-budget "$TRAIN_MIN" $MAX_ITERS | tee "$WORK/train_fast.txt" | tail -25
TRAIN_S=$(( $(elapsed) - GEN_S ))
echo "[$(elapsed) s] trained fast ($TRAIN_S s)"

# 3. evaluate the new and the shipped weights on the same fresh test split -----------------
coopmap evaluate --data "$TEST" --weights "$WORK/run_fast/best.pt" --out "$WORK/eval_fast" \
    --device "$DEVICE" | tail -25
coopmap evaluate --data "$TEST" --out "$WORK/eval_shipped" --device "$DEVICE" | tail -3
echo "[$(elapsed) s] evaluated"

"$PY" - "$WORK/run_fast/best.pt" "$WORK/fast.pt" <<'EOF'
import sys
from coopmap.model import load_checkpoint, save_checkpoint
model, meta = load_checkpoint(sys.argv[1])
save_checkpoint(sys.argv[2], model, half=True, compress=True, **meta)
EOF
split -b 15m -d "$WORK/fast.pt" "$OUT/fast.pt.part"
cp "$WORK/run_fast/log.csv" "$OUT/log.csv"
cp "$WORK/eval_fast/metrics.json" "$OUT/metrics.json"
cp "$WORK/eval_fast/report.md" "$OUT/report.md"
cp "$WORK/eval_shipped/metrics.json" "$OUT/metrics_shipped.json"

# 4. optional: the paper preset ------------------------------------------------------------
if [ "$PAPER_MIN" != 0 ]; then
    "$PY" -c "
import yaml; c = yaml.safe_load(open('$WORK/train_fast.yaml'))
c.update(preset='paper', init_weights=None); c['data'].update(batch_size=32, effective_batch=64)
open('$WORK/train_paper.yaml', 'w').write(yaml.safe_dump(c, sort_keys=False))"
    coopmap train --data "$DATA" --out "$WORK/run_paper" --config "$WORK/train_paper.yaml" \
        --time-budget "$PAPER_MIN" | tail -25
    coopmap evaluate --data "$TEST" --weights "$WORK/run_paper/best.pt" \
        --out "$WORK/eval_paper" --device "$DEVICE" | tail -25
fi

# summary -----------------------------------------------------------------------------------
"$PY" - "$WORK" "$OUT/summary.txt" "$GEN_S" "$TRAIN_S" "$(elapsed)" "$NUM" <<'EOF'
import csv, json, sys
from pathlib import Path
work, dst, gen_s, train_s, total_s, num = Path(sys.argv[1]), Path(sys.argv[2]), *sys.argv[3:]
lines = [f"generation {gen_s} s ({num} training scans), training {train_s} s, total {total_s} s"]
rows = list(csv.DictReader((work / "run_fast" / "log.csv").open()))
train = [r for r in rows if r["phase"] == "train"]
if train:
    sps = [float(r["samples_per_s"]) for r in train[1:]] or [float(train[-1]["samples_per_s"])]
    lines.append(f"fast: {len(train)} logged steps, epoch {train[-1]['epoch']}, iterations "
                 f"{train[-1]['iteration']}, samples/s (mean after the first row) "
                 f"{sum(sps) / len(sps):.0f}, peak memory {train[-1]['peak_mem_mb']} MiB")
for name in ("fast", "shipped", "paper"):
    p = work / f"eval_{name}" / "metrics.json"
    if p.is_file():
        m = json.loads(p.read_text())
        std = m["detection"]["standard"]
        fused = m.get("segmentation_fused") or {}
        lines.append(f"{name}: mAP@0.5 {std['map@0.5']:.3f}, mAP@0.5:0.95 {std['map@0.5:0.95']:.3f}, "
                     f"seg mIoU {m['segmentation']['miou_without_background']:.3f}, fused "
                     f"{fused.get('miou_without_background', float('nan')):.3f}, samples {m['samples']}")
lines += ["", "train config:", (work / "train_fast.yaml").read_text()]
dst.write_text("\n".join(lines) + "\n")
print("\n".join(lines[:6]))
EOF
echo "[$(elapsed) s] done; files in $OUT:"
ls -la "$OUT"
