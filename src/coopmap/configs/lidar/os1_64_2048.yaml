# Ouster OS1-64: 64 rings evenly from -22.5 to +22.5 deg (45 deg field of view),
# the 2048 x 10 Hz mode (0.176 deg azimuth step), up to 120 m.
name: os1_64_2048
channels: 64
vertical_min: -22.5
vertical_max: 22.5
azimuth_steps: 2048
min_range: 0.3
max_range: 120.0
range_noise_mean: 0.005
range_noise_std: 0.01
dropout: 0.0
rate_hz: 10.0
