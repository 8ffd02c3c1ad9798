# Velodyne VLP-16 (Puck): 16 rings at 2 deg spacing from -15 to +15 deg, 1800 firings
# per turn at 10 Hz (0.2 deg), up to 100 m.
name: vlp16
channels: 16
vertical_min: -15.0
vertical_max: 15.0
azimuth_steps: 1800
min_range: 0.3
max_range: 100.0
range_noise_mean: 0.005
range_noise_std: 0.01
dropout: 0.0
rate_hz: 10.0
