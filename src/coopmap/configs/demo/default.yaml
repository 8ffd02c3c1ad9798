# `coopmap demo` (issue 8): the whole system on scenario paper1 with the shipped model.
# Sized to finish within 3 minutes on a 2-core CPU once the venv exists.
scenario: paper1
duration: 10.0        # simulated seconds of the scenario (100 ticks at 10 Hz)
samples: 80           # fresh synthetic test scans for Table 1
test_seed: 2026
backend: onnx         # onnxruntime is about twice as fast as PyTorch on this CPU
threads: 2
score_threshold: 0.3  # the paper's
snapshot_time: null   # per-robot frames at the middle of the run
map_every: 1          # map messages in the bag every tick (10 Hz, like the map builder node)
points_every: 5       # clouds in the bag every 5th tick (2 Hz; ~1 MB each); all else at 10 Hz
real_scan: xt32_office.pcd
gif: true
