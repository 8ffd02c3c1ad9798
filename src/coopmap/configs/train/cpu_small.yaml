# The fast preset on the 2-core development machine: a smaller effective batch (16)
# gives 4x more optimizer steps per wall-hour than the paper's 64; one loader worker
# encodes BEV images while the main process trains on ONE thread (measured on the shared
# machine: 2 threads were 3-7x slower under contention) with bf16 autocast (AMX: 2.6x
# faster than fp32 here). Set --epochs and --time-budget for the run;
# fit_epochs_to_budget ends the cosine decay with the budget.
preset: fast
epochs: 60
seed: 0
val_every: 2
device: cpu
amp: true
amp_cpu: true
channels_last: false
threads: 1
time_budget_min: null
fit_epochs_to_budget: true
max_iterations: null
log_every: 5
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
  batch_size: 8
  effective_batch: 16
  workers: 1
  prefetch_factor: 4
  max_objects: 64
  ground_relative: false
  cache: none
  ignore_unlabelled_heat: true
  max_train_samples: null
  max_val_samples: null
