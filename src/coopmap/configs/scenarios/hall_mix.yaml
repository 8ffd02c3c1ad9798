# Another hall nobody tuned for: other robots and objects, a turning Pioneer 3-AT.
# Map frame = hall frame; metres, seconds, angles in degrees.
name: hall_mix
description: >-
  A 22 x 14 m hall centred at (2, 1); three RB-Kairos at (-6.5, 1, 0 deg), (9.5, -3,
  160 deg) and (3, 6.5, -90 deg) driving sideways; a Pioneer 3-AT driving a slow
  circle, a youBot and a person carrying a box crossing the hall, a standing person, and
  a lift, a cart, a pallet jack, two pallet boxes and a chair standing.
duration: 20.0
rate_hz: 10.0
seed: 12
hall: {size_x: 22.0, size_y: 14.0, centre: [2.0, 1.0], seed: 9, pillars: false}
robots:
  - name: kairos_a
    motion:
      type: velocity
      pose: [-6.5, 1.0, 0.0]
      commands:
        - {vy: -0.45, duration: 5.0}
        - {vy: 0.45, duration: 5.0}
  - name: kairos_b
    motion:
      type: velocity
      pose: [9.5, -3.0, 160.0]
      commands:
        - {vy: 0.4, duration: 6.0}
        - {vy: -0.4, duration: 6.0}
  - name: kairos_c
    motion:
      type: velocity
      pose: [3.0, 6.5, -90.0]
      commands:
        - {vy: 0.3, duration: 7.0}
        - {vy: -0.3, duration: 7.0}
actors:
  - name: p3at
    class_name: p3at
    motion:
      type: velocity
      pose: [1.0, -0.5, 0.0]
      commands:
        - {vx: 0.3, wz_deg: 14.3, duration: 60.0}   # a left circle of radius 1.2 m about (1, 0.7)
  - {name: youbot, class_name: youbot, variant: arm_folded,
     motion: {type: waypoints, points: [[-3.0, -2.8], [6.0, -2.8]], speed: 0.45, mode: pingpong}}
  - {name: carrier, class_name: person, variant: carry, shape: 3,
     motion: {type: waypoints, points: [[5.0, 3.5], [-3.0, 3.5]], speed: 0.8, mode: pingpong}}
  - {name: stander, class_name: person, variant: stand, shape: 0,
     motion: {type: static, pose: [-1.5, 1.2, 30.0]}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [5.5, 1.0, 0.0]}}
  - {name: cart, class_name: cart, motion: {type: static, pose: [-3.5, -0.5, 100.0]}}
  - {name: pallet_jack, class_name: pallet_jack, motion: {type: static, pose: [7.0, -0.8, 75.0]}}
  - {name: pallet_box_1, class_name: pallet_box, motion: {type: static, pose: [-1.0, -4.6, 0.0]}}
  - {name: pallet_box_2, class_name: pallet_box, motion: {type: static, pose: [4.0, -4.8, 90.0]}}
  - {name: chair, class_name: chair, motion: {type: static, pose: [0.5, 4.8, 200.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
