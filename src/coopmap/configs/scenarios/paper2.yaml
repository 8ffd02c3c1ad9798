# Scenario 2 of the paper (DESIGN.md §2, Table 3): the same three RB-Kairos detection
# robots driving sideways, and nine standing objects of the classes scenario 1 lacks.
# Map frame = hall frame; metres, seconds, angles in degrees.
name: paper2
description: >-
  Three RB-Kairos at (0, 5, 0 deg), (3, -5, 120 deg), (9, 3, 210 deg) driving sideways at
  0.5 / 0.45 / 0.4 m/s around nine standing objects: a trash bin, a chair, a table, a
  trash can, a Pioneer 3-DX, a Robotino, a Pioneer 3-AT, a lift and a standing person.
duration: 25.0
rate_hz: 10.0
seed: 2
hall: {size_x: 20.0, size_y: 20.0, centre: [4.5, 0.0], seed: 3, pillars: false}
robots:
  - name: kairos_1
    motion:
      type: velocity
      pose: [0.0, 5.0, 0.0]
      commands:
        - {vy: -0.5, duration: 6.0}
        - {vy: 0.5, duration: 6.0}
  - name: kairos_2
    motion:
      type: velocity
      pose: [3.0, -5.0, 120.0]
      commands:
        - {vy: 0.45, duration: 5.0}
        - {vy: -0.45, duration: 5.0}
  - name: kairos_3
    motion:
      type: velocity
      pose: [9.0, 3.0, 210.0]
      commands:
        - {vy: 0.4, duration: 6.0}
        - {vy: -0.4, duration: 6.0}
actors:
  - {name: table, class_name: table, motion: {type: static, pose: [3.0, 2.8, 15.0]}}
  - {name: chair, class_name: chair, motion: {type: static, pose: [4.4, 3.7, -100.0]}}
  - {name: trash_bin, class_name: trash_bin, motion: {type: static, pose: [1.6, 0.8, 0.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [6.5, 3.0, 30.0]}}
  - {name: p3dx, class_name: p3dx, motion: {type: static, pose: [5.2, 0.8, 60.0]}}
  - {name: robotino, class_name: robotino, motion: {type: static, pose: [2.8, -1.0, 0.0]}}
  - {name: p3at, class_name: p3at, motion: {type: static, pose: [6.8, -1.2, -30.0]}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [4.5, -2.6, 90.0]}}
  - name: person
    class_name: person
    variant: stand
    shape: 3
    motion: {type: static, pose: [1.4, 3.3, -45.0]}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
