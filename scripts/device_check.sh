#!/usr/bin/env bash
# GPU check of the training path (issue 5), under 5 minutes on one H100 / H200:
#   1. a Python environment: .venv if present, else `make venv`, else the machine's python3
#      with src/ on PYTHONPATH (it must import torch, pydantic, open3d, ...);
#   2. a small generated dataset (or DATA=DIR to reuse one);
#   3. 200 iterations (forward/backward passes) of the `paper` preset with bf16 autocast,
#      channels_last, DataLoader workers, gradient accumulation to 64;
#   4. the same path under torchrun (DDP, NCCL) for 20 iterations on every visible GPU;
#   5. samples/s and peak GPU memory from the run tables, and a short CSV excerpt.
# Environment: OUT (results, default /tmp/coopmap_device_check), DATA, ITERS (200),
# BATCH (16 per GPU), WORKERS (8), NUM (samples to generate, 400), PRESET (paper), and
# DEVICE (cuda; `DEVICE=cpu PRESET=fast ITERS=2 NUM=12 BATCH=2` smoke-tests the script).
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1

OUT=${OUT:-/tmp/coopmap_device_check}
ITERS=${ITERS:-200}
BATCH=${BATCH:-16}
WORKERS=${WORKERS:-8}
NUM=${NUM:-400}
PRESET=${PRESET:-paper}
DEVICE=${DEVICE:-cuda}
mkdir -p "$OUT"

# 1. environment
if [ -x .venv/bin/python ] && .venv/bin/python -c "import coopmap, torch" 2>/dev/null; then
    PY=.venv/bin/python
elif make -s venv >/dev/null 2>&1 && .venv/bin/python -c "import coopmap, torch" 2>/dev/null; then
    PY=.venv/bin/python
else
    PY=python3
    export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
fi
echo "python: $PY"
"$PY" - "$DEVICE" <<'EOF'
import sys
import torch
print(f"torch {torch.__version__}, cuda available: {torch.cuda.is_available()}")
assert sys.argv[1] == "cpu" or torch.cuda.is_available(), "no CUDA device: this check needs a GPU"
for i in range(torch.cuda.device_count()):
    p = torch.cuda.get_device_properties(i)
    print(f"  cuda:{i} {p.name}, {p.total_memory / 2**30:.1f} GiB, bf16: {torch.cuda.is_bf16_supported()}")
EOF
NGPU=$("$PY" -c "import torch; print(max(1, torch.cuda.device_count()))")
coopmap() { "$PY" -m coopmap "$@"; }

# 2. data
if [ -z "${DATA:-}" ]; then
    DATA="$OUT/data"
    t0=$(date +%s)
    coopmap generate --out "$DATA" --num "$NUM" --seed 20261213 --workers "$(nproc)"
    echo "generated $NUM samples in $(( $(date +%s) - t0 )) s"
fi

# 3. one GPU, 200 iterations of the paper preset with AMP (bf16 autocast, channels_last)
t0=$(date +%s)
coopmap train --data "$DATA" --preset "$PRESET" --epochs 300 --out "$OUT/run_paper" \
    --device "$DEVICE" --max-iterations "$ITERS" --batch-size "$BATCH" --effective-batch 64 \
    --workers "$WORKERS" --val-every 5 2>&1 | tee "$OUT/train_paper.txt"
echo "single-GPU run: $(( $(date +%s) - t0 )) s wall"

# 4. DDP through torchrun on all visible GPUs (NCCL), a short run
t0=$(date +%s)
"$PY" -m torch.distributed.run --standalone --nproc-per-node "$NGPU" -m coopmap train \
    --data "$DATA" --preset "$PRESET" --epochs 300 --out "$OUT/run_ddp" --device "$DEVICE" \
    --max-iterations "$(( ITERS < 20 ? ITERS : 20 ))" --batch-size "$BATCH" --effective-batch 64 --workers 4 \
    2>&1 | tee "$OUT/train_ddp.txt"
echo "DDP run on $NGPU GPU(s): $(( $(date +%s) - t0 )) s wall"

# 5. summary
"$PY" - "$OUT" <<'EOF'
import csv, sys
from pathlib import Path

out = Path(sys.argv[1])
for run in ("run_paper", "run_ddp"):
    rows = list(csv.DictReader((out / run / "log.csv").open()))
    train = [r for r in rows if r["phase"] == "train"]
    sps = [float(r["samples_per_s"]) for r in train[1:]] or [float(train[-1]["samples_per_s"])]
    print(f"{run}: {len(train)} logged steps, last total loss {float(train[-1]['total']):.3f}, "
          f"samples/s (steady, mean of logged steps after the first) {sum(sps) / len(sps):.1f}, "
          f"peak memory (GPU on CUDA) {train[-1].get('peak_mem_mb', '?')} MiB")
EOF
