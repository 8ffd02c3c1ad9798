# A hall nobody tuned for: groups of walking people and two robots crossing.
# Map frame = hall frame; metres, seconds, angles in degrees.
name: hall_groups
description: >-
  An 18 x 16 m hall centred at the origin; three RB-Kairos at (-7.5, 0.5, 0 deg),
  (5, -6.3, 115 deg) and (7.5, 5, 205 deg), two of them driving sideways; three people
  walking side by side back and forth and a pair walking the other way; a Pioneer 3-DX
  and a Robotino crossing each other's path; a chair, a table, a trash bin, a pallet box
  and a trash can standing.
duration: 20.0
rate_hz: 10.0
seed: 11
hall: {size_x: 18.0, size_y: 16.0, centre: [0.0, 0.0], seed: 7, pillars: false}
robots:
  - name: kairos_a
    motion:
      type: velocity
      pose: [-7.5, 0.5, 0.0]
      commands:
        - {vy: 0.4, duration: 5.0}
        - {vy: -0.4, duration: 5.0}
  - name: kairos_b
    motion:
      type: velocity
      pose: [5.0, -6.3, 115.0]
      commands:
        - {vy: -0.35, duration: 6.0}
        - {vy: 0.35, duration: 6.0}
  - name: kairos_c
    motion: {type: static, pose: [7.5, 5.0, 205.0]}
actors:
  - {name: walker_1, class_name: person, variant: walk, shape: 1,
     motion: {type: waypoints, points: [[-4.0, 1.6], [4.0, 1.6]], speed: 0.9, mode: pingpong}}
  - {name: walker_2, class_name: person, variant: walk, shape: 4,
     motion: {type: waypoints, points: [[-4.0, 2.3], [4.0, 2.3]], speed: 0.9, mode: pingpong}}
  - {name: walker_3, class_name: person, variant: walk, shape: 6,
     motion: {type: waypoints, points: [[-4.0, 3.0], [4.0, 3.0]], speed: 0.9, mode: pingpong,
              start_delay: 0.6}}
  - {name: pair_1, class_name: person, variant: walk, shape: 2,
     motion: {type: waypoints, points: [[3.5, -0.2], [-3.5, -0.2]], speed: 1.1, mode: pingpong}}
  - {name: pair_2, class_name: person, variant: carry, shape: 7,
     motion: {type: waypoints, points: [[3.5, 0.5], [-3.5, 0.5]], speed: 1.1, mode: pingpong}}
  - {name: p3dx, class_name: p3dx,
     motion: {type: waypoints, points: [[-4.0, -2.6], [4.0, -2.6]], speed: 0.5, mode: pingpong}}
  - {name: robotino, class_name: robotino,
     motion: {type: waypoints, points: [[0.6, -4.6], [0.6, -1.2]], speed: 0.4, mode: pingpong}}
  - {name: chair, class_name: chair, motion: {type: static, pose: [-2.5, 5.0, 70.0]}}
  - {name: table, class_name: table, motion: {type: static, pose: [2.0, 5.2, -10.0]}}
  - {name: trash_bin, class_name: trash_bin, motion: {type: static, pose: [-5.6, -1.5, 0.0]}}
  - {name: pallet_box, class_name: pallet_box, motion: {type: static, pose: [4.6, -4.2, 35.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [-2.6, -1.5, 0.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
