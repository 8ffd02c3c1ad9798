# The fifth CPU retrain (issue 12): a warm restart from the fourth retrain's candidate
# (runs/rand4/best.pt, cpu_rand4: val loss 1.732, not shipped: nominal mAP@0.5 0.8480 vs
# 0.8483) on the same 16,000 randomised scans, another seed (another order), half the
# learning rate (5e-5 -> 5e-6 cosine fitted to the budget). fp32: this machine (AMD EPYC,
# AVX2) emulates bf16. Otherwise cpu_rand4.
#   coopmap train --data data/rand --out runs/rand5 --config cpu_rand5 --time-budget 95
preset: fast
epochs: 4
seed: 5
val_every: 1
device: cpu
amp: true
amp_cpu: false
channels_last: true
channels_last_cpu: false
threads: 1
time_budget_min: null
fit_epochs_to_budget: true
max_iterations: null
log_every: 5
tensorboard: true
loss_weights: null
seg_loss: lovasz+wce
init_weights: runs/rand4/best.pt
model_overrides:
  seg_head: fpn
augment:
  enabled: true
  flip_p: 0.5
  shift_rotate_p: 0.66
  max_shift_x: 1.3
  max_rotation: 0.5235987755982988  # pi / 6
optim:
  lr: 0.00005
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
