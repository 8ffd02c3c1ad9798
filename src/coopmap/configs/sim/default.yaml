# coopmap generate: the default synthetic dataset (GeneratorConfig, coopmap.sim.generate).
# Floor frame of the detection robot: x forward, y left, z up; the LiDAR 0.5 m above it.
scene:
  # caps like the authors' n_max_r / n_max_a / n_max_o, and minimum counts
  n_min_robots: 0
  n_max_robots: 4
  n_min_people: 0
  n_max_people: 4
  n_min_objects: 1
  n_max_objects: 8
  # relative weight of a class within its group (robot / person / object); 1 if absent
  class_weights:
    lift: 1.0
  region: {min_x: -1.0, max_x: 12.0, min_y: -6.5, max_y: 6.5}
  n_min_clutter: 2
  n_max_clutter: 8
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
lidar: xt32
geometry: {min_x: 0.0, max_x: 10.0, min_y: -5.0, max_y: 5.0, min_z: -0.5, max_z: 3.0, rows: 608, cols: 608}
min_cells: 15
