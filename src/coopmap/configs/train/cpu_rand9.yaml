# The ninth CPU retrain (issues 11 and 12): the shipped model (the eighth retrain) with
# the segmentation loss of the paper's own metric. The metric scores a class in every
# sample where it is labelled *or* predicted, and on the fresh test split 75 of 276
# (sample, class) pairs of the shipped head were predicted-only (median 6 cells): they
# cost the per-sample mIoU 0.686 -> 0.488. The batch-wide Lovasz barely sees them (one
# spurious pixel: 0.003 vs 0.17 per image), so `lovasz_img+wce` takes the Lovasz per image
# over the labelled and predicted classes. `direction` weighs 2 (the front, paper2's flips;
# the axis is learnt apart now). Otherwise cpu_rand8 (12,000 randomised scans, Adam 1e-4
# cosine to 1e-5 fitted to the budget, fp32, 1 compute thread + 1 loader worker, the
# axis head no longer at 10x), another seed.
#   coopmap train --data data/rand --out runs/rand9 --config cpu_rand9 --time-budget 100
preset: fast
epochs: 4
seed: 9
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
loss_weights:
  direction: 2.0
seg_loss: lovasz_img+wce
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
  lr_factors: {}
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
