# The thirteenth CPU retrain (issue 12): the shipped tenth retrain (cpu_rand10: mAP@0.5 0.873,
# cart AP@0.5 0.690, table 0.721) continued on 12,000 new randomised scans (generation seed 13,
# never used before) with the tenth's learning rate (1e-4 -> 1e-5): the eleventh and twelfth
# restarts on the same 12,000 scans ended within 0.1 points of it, so this one asks whether
# new scenes lift the cart and the table where more passes over the old ones did not.
#   coopmap generate --out data/rand13 --num 12000 --seed 13 --split train --config randomised
#   coopmap generate --out data/rand13 --num 200 --seed 13 --split val --config randomised
#   coopmap train --data data/rand13 --out runs/rand13 --config cpu_rand13 --time-budget 95
preset: fast
epochs: 4
seed: 13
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
