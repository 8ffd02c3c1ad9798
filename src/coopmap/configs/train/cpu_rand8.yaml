# The eighth CPU retrain (issues 11 and 12): the shipped model (the seventh retrain) with
# a new output, the box axis modulo pi (`yaw_axis: true`, see ModelConfig): the yaw is the
# axis turned to the front that `direction` points to, and `direction` is trained with an
# L2 loss, so its projection onto the axis is a calibrated front / back margin. The
# seventh retrain found the L1 on (sin, cos) made confident, view-bound front / back
# guesses (scripts/direction_by_view.py). The axis head's 3x3 convs start from the
# direction head's, its 1x1 readout fresh, and the head learns at 10x the lr (`lr_factors`:
# at 1e-4 its output was still ~0 after 35 Adam steps); everything else is warm-started. Otherwise
# cpu_rand7 (12,000 randomised scans, Adam 1e-4 cosine to 1e-5 fitted to the budget,
# fp32, 1 compute thread + 1 loader worker), another seed.
#   coopmap train --data data/rand --out runs/rand8 --config cpu_rand8 --time-budget 100
preset: fast
epochs: 4
seed: 8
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
  yaw_axis: true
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
  lr_factors:
    det_head.heads.axis.: 10.0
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
