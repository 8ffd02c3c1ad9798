# Hesai PandarXT-32 (the paper's simulated sensor, DESIGN.md §2): 32 rings at 1 deg
# spacing from -16 to +15 deg, 2000 firings per turn (0.18 deg), 0.01-30 m, 10 Hz.
name: xt32
channels: 32
vertical_min: -16.0
vertical_max: 15.0
azimuth_steps: 2000
min_range: 0.01
max_range: 30.0
range_noise_mean: 0.005
range_noise_std: 0.01
dropout: 0.0
rate_hz: 10.0
