# The sixth CPU retrain (issue 12): a warm restart from the shipped model on the first
# 9,000 of the randomised scans (`coopmap generate --out data/rand --num 9000 --seed 0
# --split train --config randomised`: byte for byte the first 9,000 of the 16,000 the
# fourth retrain used; 95 min at this CPU's fp32 pace, about 1.3 samples/s, reach fewer
# than 8,000 of them), another seed (another order). The fourth and fifth retrains'
# weights were lost with their machine; this is cpu_rand4 again with seed 6: Adam 1e-4,
# cosine to 1e-5 fitted to the budget, fp32 (this AMD EPYC has AVX2 only and emulates
# bf16), 1 compute thread + 1 loader worker.
#   coopmap train --data data/rand --out runs/rand6 --config cpu_rand6 --time-budget 95
preset: fast
epochs: 4
seed: 6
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
