# Ouster OS1-64: 64 rings evenly from -22.5 to +22.5 deg (45 deg field of view),
# 1024 firings per turn at 10 Hz (the 2048 mode halves the azimuth step), up to 120 m.
name: os1_64
channels: 64
vertical_min: -22.5
vertical_max: 22.5
azimuth_steps: 1024
min_range: 0.3
max_range: 120.0
range_noise_mean: 0.005
range_noise_std: 0.01
dropout: 0.0
rate_hz: 10.0
