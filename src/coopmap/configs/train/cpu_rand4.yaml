# The fourth CPU retrain (issue 12): a warm restart from the shipped model (the cpu_rand3
# result, FPN segmentation head included) on 16,000 randomised scans (data/rand grown from
# 12,000 with `coopmap generate --out data/rand --num 16000 --seed 0 --split train --config
# randomised`; the first 12,000 are the third retrain's, byte for byte), another seed.
# This machine (AMD EPYC, AVX2, no AMX / AVX512-BF16) emulates bf16, about 60x slower, so
# fp32 (1.3 samples/s here against 10.6 bf16 on the AMX machine of the third retrain):
# a short run, hence a gentler cosine, 1e-4 -> 1e-5. Otherwise cpu_rand3: Lovasz +
# class-balanced CE, batch 8, effective 16, 1 compute thread + 1 loader worker.
#   coopmap train --data data/rand --out runs/rand4 --config cpu_rand4 --time-budget 115
preset: fast
epochs: 4
seed: 4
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
