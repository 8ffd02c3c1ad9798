# A hall written after the map builder's defaults were set, run once to check them: robots crossing
# each other's paths, a group walking, pillars. Map frame = hall frame; metres, seconds, degrees.
name: hall_cross
description: >-
  A 20 x 12 m hall with pillars, centred at the origin; three RB-Kairos at (-8, -1, 10 deg),
  (6, 5, -120 deg, driving forwards and back) and (7, -4.5, 150 deg); a Pioneer 3-AT and a
  Pioneer 3-DX crossing each other's paths, two people walking side by side, a youBot
  driving along the back, a standing person, and a cart, a pallet jack, a pallet box, a trash
  can, a lift, a table, a chair and a trash bin standing.
duration: 20.0
rate_hz: 10.0
seed: 21
hall: {size_x: 20.0, size_y: 12.0, centre: [0.0, 0.0], seed: 13, pillars: true}
robots:
  - name: kairos_a
    motion: {type: static, pose: [-8.0, -1.0, 10.0]}
  - name: kairos_b
    motion:
      type: velocity
      pose: [6.0, 5.0, -120.0]
      commands:
        - {vx: 0.3, duration: 6.0}
        - {vx: -0.3, duration: 6.0}
  - name: kairos_c
    motion: {type: static, pose: [7.0, -4.5, 150.0]}
actors:
  - {name: p3at, class_name: p3at,
     motion: {type: waypoints, points: [[-5.0, -3.0], [5.0, -3.0]], speed: 0.6, mode: pingpong}}
  - {name: p3dx, class_name: p3dx,
     motion: {type: waypoints, points: [[0.5, -4.0], [0.5, 1.2]], speed: 0.4, mode: pingpong}}
  - {name: walker_1, class_name: person, variant: walk, shape: 5,
     motion: {type: waypoints, points: [[-6.0, 2.0], [5.0, 2.0]], speed: 1.0, mode: pingpong}}
  - {name: walker_2, class_name: person, variant: walk, shape: 0,
     motion: {type: waypoints, points: [[-6.0, 2.7], [5.0, 2.7]], speed: 1.0, mode: pingpong}}
  - {name: stander, class_name: person, variant: stand, shape: 6,
     motion: {type: static, pose: [3.0, -1.0, 120.0]}}
  - {name: youbot, class_name: youbot,
     motion: {type: waypoints, points: [[-6.5, 3.8], [-1.0, 3.8]], speed: 0.35, mode: pingpong}}
  - {name: cart, class_name: cart, motion: {type: static, pose: [-4.0, 0.5, 30.0]}}
  - {name: pallet_jack, class_name: pallet_jack, motion: {type: static, pose: [7.6, 2.4, 90.0]}}
  - {name: pallet_box, class_name: pallet_box, motion: {type: static, pose: [-6.0, -3.6, 15.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [1.5, 0.0, 0.0]}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [-2.5, 0.6, 45.0]}}
  - {name: table, class_name: table, motion: {type: static, pose: [6.0, 1.0, 80.0]}}
  - {name: chair, class_name: chair, motion: {type: static, pose: [-2.0, -2.0, -30.0]}}
  - {name: trash_bin, class_name: trash_bin, motion: {type: static, pose: [2.0, 4.0, 0.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
