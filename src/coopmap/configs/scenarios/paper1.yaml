# Scenario 1 of the paper (DESIGN.md §2, Table 3): three RB-Kairos detection robots
# driving sideways, a walking person, a youBot on a slow turn, and three standing objects.
# Map frame = hall frame; metres, seconds, angles in degrees.
name: paper1
description: >-
  Three RB-Kairos at (0, 5, 0 deg), (3, -5, 120 deg), (9, 3, 210 deg) driving sideways
  (mecanum) at 0.5 / 0.45 / 0.4 m/s; a person walking a loop at 0.9 m/s; a youBot driving
  a slow left turn; a pallet box, a pallet jack and a cart standing.
duration: 25.0
rate_hz: 10.0
seed: 1
hall: {size_x: 20.0, size_y: 20.0, centre: [4.5, 0.0], seed: 3, pillars: false}
robots:
  - name: kairos_1
    motion:
      type: velocity
      pose: [0.0, 5.0, 0.0]
      commands:            # sideways (vy) back and forth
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
  - name: person
    class_name: person
    variant: walk
    shape: 0
    motion:
      type: waypoints
      points: [[1.2, 1.0], [6.5, 1.0], [6.5, 4.2], [1.2, 4.2]]
      speed: 0.9
      mode: loop
  - name: youbot
    class_name: youbot
    variant: arm_folded
    motion:
      type: velocity
      pose: [5.2, -0.5, 180.0]
      commands:
        - {vx: 0.25, wz_deg: 9.55, duration: 60.0}   # a left circle of radius 1.5 m about (5.2, -2)
  - name: pallet_box
    class_name: pallet_box
    motion: {type: static, pose: [3.8, 2.6, 20.0]}
  - name: pallet_jack
    class_name: pallet_jack
    motion: {type: static, pose: [8.0, -0.3, 0.0]}
  - name: cart
    class_name: cart
    motion: {type: static, pose: [1.5, -1.8, 45.0]}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
