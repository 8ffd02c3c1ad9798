# The paper's recipe (DESIGN.md §2 "Training"): Adam 1e-3, cosine decay to 1e-4 over
# 300 epochs, effective batch 64 by gradient accumulation, flip / shift / rotate
# augmentation of the points, best epoch by validation loss. For GPUs: bf16 autocast,
# channels_last; under torchrun batch_size is per GPU and accumulation adapts.
preset: paper
epochs: 300
seed: 0
val_every: 1
device: auto
amp: true
amp_cpu: false
channels_last: true
threads: null
time_budget_min: null
fit_epochs_to_budget: false
max_iterations: null
log_every: 10
tensorboard: true
loss_weights: null
model_overrides: {}
augment:
  enabled: true
  flip_p: 0.5
  shift_rotate_p: 0.66
  max_shift_x: 1.3
  max_rotation: 0.5235987755982988  # pi / 6
optim:
  lr: 0.001
  min_lr_factor: 0.1
  weight_decay: 0.0
  schedule: iteration
  grad_clip: 10.0
data:
  batch_size: 16
  effective_batch: 64
  workers: 8
  prefetch_factor: 2
  max_objects: 64
  ground_relative: false
  cache: none
  ignore_unlabelled_heat: true
  max_train_samples: null
  max_val_samples: null
