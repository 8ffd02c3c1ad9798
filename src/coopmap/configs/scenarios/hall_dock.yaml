# A loading dock written after the map builder's defaults were set and run once to check them
# (the seventh scenario; nothing in the map builder was chosen on it): a pushed cart going
# round, a pallet jack back and forth, two people walking in line, robots driving through
# each other's views, pallets in a row. Map frame = hall frame; metres, seconds,
# degrees.
name: hall_dock
description: >-
  A 22 x 14 m hall with pillars, centred at the origin; three RB-Kairos: one standing at
  (-9, 0, 0 deg), one driving a rectangle forwards, one driving sideways along the dock at
  y = -4; a cart going round a loop and a pallet jack back and forth, two people walking one
  behind the other, a Pioneer 3-AT driving a loop, an RB-Kairos of another fleet driving
  along the dock, a standing Robotino and person, three pallet boxes in a row,
  a lift and a trash can.
duration: 20.0
rate_hz: 10.0
seed: 31
hall: {size_x: 22.0, size_y: 14.0, centre: [0.0, 0.0], seed: 17, pillars: true}
robots:
  - name: dock_a
    motion: {type: static, pose: [-9.0, 0.0, 0.0]}
  - name: dock_b
    motion:
      type: waypoints
      points: [[-4.0, 3.5], [4.0, 3.5], [4.0, 0.5], [-4.0, 0.5]]
      speed: 0.4
      mode: loop
  - name: dock_c
    motion:
      type: velocity
      pose: [6.0, -4.0, 90.0]
      commands:
        - {vy: 0.35, duration: 7.0}
        - {vy: -0.35, duration: 7.0}
actors:
  - {name: cart, class_name: cart,
     motion: {type: waypoints, points: [[-6.0, -1.5], [1.0, -1.5], [1.0, 2.0], [-6.0, 2.0]],
              speed: 0.6, mode: loop}}
  - {name: pallet_jack, class_name: pallet_jack,
     motion: {type: waypoints, points: [[7.5, 3.0], [7.5, -2.5]], speed: 0.5, mode: pingpong}}
  - {name: walker_front, class_name: person, variant: walk, shape: 2,
     motion: {type: waypoints, points: [[-5.8, 5.0], [7.2, 5.0]], speed: 1.0, mode: pingpong}}
  - {name: walker_back, class_name: person, variant: walk, shape: 5,
     motion: {type: waypoints, points: [[-7.0, 5.0], [6.0, 5.0]], speed: 1.0, mode: pingpong}}
  - {name: p3at, class_name: p3at,
     motion: {type: waypoints, points: [[2.5, -3.0], [5.0, -3.0], [5.0, -0.5], [2.5, -0.5]],
              speed: 0.4, mode: loop}}
  - {name: other_kairos, class_name: rbkairos,
     motion: {type: waypoints, points: [[-3.5, -4.6], [1.5, -4.6]], speed: 0.5, mode: pingpong}}
  - {name: robotino, class_name: robotino, motion: {type: static, pose: [-3.2, -3.2, 40.0]}}
  - {name: stander, class_name: person, variant: stand, shape: 4,
     motion: {type: static, pose: [2.0, 2.2, -60.0]}}
  - {name: pallet_1, class_name: pallet_box, motion: {type: static, pose: [-8.0, -3.0, 0.0]}}
  - {name: pallet_2, class_name: pallet_box, motion: {type: static, pose: [-6.7, -3.0, 0.0]}}
  - {name: pallet_3, class_name: pallet_box, motion: {type: static, pose: [-5.4, -3.0, 5.0]}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [9.2, -1.0, 0.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [-7.5, 3.0, 0.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
