# coopmap generate --config randomised: the default dataset randomised for transfer to
# real robots (issue 13): sensor height 0.3-2.0 m (40 % near the paper's 0.5 m) and
# roll / pitch within +-5 deg (labels stay in the levelled frame; calib/NNNNNN.txt holds
# each scan's mount), three LiDAR ring patterns, mixed edge pixels, dark-surface misses,
# intensity calibration and intensity-less drivers, tall thin clutter that is no person,
# and groups of people walking close together.
scene:
  n_min_robots: 0
  n_max_robots: 4
  n_min_people: 0
  n_max_people: 4
  n_min_objects: 1
  n_max_objects: 8
  class_weights:
    lift: 1.0
  region: {min_x: -1.0, max_x: 12.0, min_y: -6.5, max_y: 6.5}
  n_min_clutter: 3
  n_max_clutter: 10
  clutter_region: {min_x: -3.0, max_x: 14.0, min_y: -8.0, max_y: 8.0}
  gap: 0.05
  placement_tries: 25
  sensor_height: 0.5
  ego_body: true
  hall:
    enabled: true
    size_x: [24.0, 44.0]
    size_y: [18.0, 32.0]
    layouts: 12
    wall_margin: 1.0
    min_free_fraction: 0.6
  mount:
    random: true
    height_range: [0.3, 2.0]
    nominal_range: [0.4, 0.7]
    nominal_p: 0.4
    max_tilt_deg: 5.0
  tall_clutter_p: 0.35
  group_p: 0.3
lidar: xt32
lidar_mix: {xt32: 0.6, vlp16: 0.2, os1_64: 0.2}
effects:
  edge_mix: 0.3
  edge_jump: 0.3
  dark_dropout: 0.5
  dark_level: 0.12
  intensity_gain: [0.7, 1.3]
  intensity_off_p: 0.15
geometry: {min_x: 0.0, max_x: 10.0, min_y: -5.0, max_y: 5.0, min_z: -0.5, max_z: 3.0, rows: 608, cols: 608}
min_cells: 15
