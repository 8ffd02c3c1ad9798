# The seventh CPU retrain (issue 12): a warm restart from the shipped model (the sixth
# retrain's best.pt) on 12,000 randomised scans (`coopmap generate --out data/rand --num
# 12000 --seed 0 --split train --config randomised`: the 9,000 the sixth retrain drew from
# plus 3,000 it never saw; 100 min at this CPU's fp32 pace, about 1.4 samples/s, reach
# about 8,400 of them), another seed (another order). Otherwise cpu_rand6: Adam 1e-4,
# cosine to 1e-5 fitted to the budget, fp32 (this AMD EPYC has AVX2 only and emulates
# bf16), 1 compute thread + 1 loader worker.
#   coopmap train --data data/rand --out runs/rand7 --config cpu_rand7 --time-budget 100
preset: fast
epochs: 4
seed: 7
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
  lr: 0.0001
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
