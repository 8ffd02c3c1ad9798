# The twelfth CPU retrain (issue 12): the tenth retrain (cpu_rand10, shipped: mAP@0.5 0.873,
# cart AP@0.5 0.690, table 0.721) continued at half the learning rate (5e-5 -> 5e-6), no class
# weights (cpu_rand11's cart 2 / table 1.5 lifted neither), another seed: an annealing pass
# over the same randomised data. The warm start is a file on the development machine;
# without it use `init_weights: shipped`.
#   coopmap train --data data/rand --out runs/rand12 --config cpu_rand12 --time-budget 100
preset: fast
epochs: 4
seed: 12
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
  direction: 1.0
seg_loss: lovasz_img+wce
init_weights: runs/rand10/best.pt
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
  lr: 0.00005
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
