# The second CPU retrain (issue 12): cpu_rand's recipe (warm start from the shipped model,
# Lovasz + class-balanced CE, batch 8, effective 16, 1 compute thread + 1 loader worker,
# bf16 autocast) with channels_last on the CPU (1.5x samples/s in bench_train) and the
# FPN segmentation head (model_overrides.seg_head: fpn; it starts fresh, the rest warm).
# On 8,000-12,000 randomised scans, niced, with a time budget the epochs are fitted to:
#   nice -n 19 coopmap train --data data/rand --out runs/rand2 --config cpu_rand2 --time-budget 110
preset: fast
epochs: 4
seed: 2
val_every: 1
device: cpu
amp: true
amp_cpu: true
channels_last: true
channels_last_cpu: true
threads: 1
time_budget_min: null
fit_epochs_to_budget: true
max_iterations: null
log_every: 5
tensorboard: true
loss_weights: null
seg_loss: lovasz+wce
init_weights: shipped
model_overrides:
  seg_head: fpn
augment:
  enabled: true
  flip_p: 0.5
  shift_rotate_p: 0.66
  max_shift_x: 1.3
  max_rotation: 0.5235987755982988  # pi / 6
optim:
  lr: 0.0005
  min_lr_factor: 0.1
  weight_decay: 0.0
  schedule: iteration
  grad_clip: 10.0
data:
  batch_size: 8
  effective_batch: 16
  workers: 1
  prefetch_factor: 4
  max_objects: 64
  ground_relative: false
  cache: none
  ignore_unlabelled_heat: true
  max_train_samples: null
  max_val_samples: 160
