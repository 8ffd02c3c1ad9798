# A shift change at a workshop, written in session 16 by a helper who had not read the map
# builder and run once as the untuned check of the defaults (the ninth scenario; nothing in
# the map builder was chosen on it): after that session's robot-base fix (unscored robots
# only), before its edge change. Three people leaving side by side, one pushing past
# slowly, one standing at a table with two chairs, a pallet jack and a cart on the move, a
# Robotino and a youBot driving (the youBot a loop), a lift and a Pioneer 3-DX standing,
# two pallet boxes side by side and a trash can. Map frame = hall frame; metres, seconds,
# degrees.
name: hall_shift
description: >-
  A 20 x 18 m hall with pillars, centred at the origin; three RB-Kairos: one standing near
  the west wall at (-9, -0.5, 10 deg), one driving an L (east along y = -6.3, then north
  at x = 4.5), one driving slowly south-west from (8.5, 5.5, -140 deg) for 8 s and then
  stopping; three people walking side by side 0.8 m apart (one carrying), a person walking
  slowly past them, a person standing at a table with two chairs, a pallet jack and a cart
  going back and forth, a Robotino going back and forth, a youBot driving a loop, a standing
  lift and Pioneer 3-DX, two pallet boxes side by side and a trash can.
duration: 20.0
rate_hz: 10.0
seed: 61
hall: {size_x: 20.0, size_y: 18.0, centre: [0.0, 0.0], seed: 39, pillars: true}
robots:
  - name: shift_a
    motion: {type: static, pose: [-9.0, -0.5, 10.0]}
  - name: shift_b
    motion:
      type: waypoints
      points: [[-4.0, -6.3], [4.5, -6.3], [4.5, 3.0]]
      speed: 0.7
      mode: once
  - name: shift_c
    motion:
      type: velocity
      pose: [8.5, 5.5, -140.0]
      repeat: false
      commands:
        - {vx: 0.3, duration: 8.0}
        - {vx: 0.0, duration: 12.0}
actors:
  - {name: leaver_1, class_name: person, variant: walk, shape: 3,
     motion: {type: waypoints, points: [[0.5, 0.6], [-6.5, 0.6]], speed: 0.9, mode: pingpong}}
  - {name: leaver_2, class_name: person, variant: carry, shape: 0,
     motion: {type: waypoints, points: [[0.5, 1.4], [-6.5, 1.4]], speed: 0.9, mode: pingpong}}
  - {name: leaver_3, class_name: person, variant: walk, shape: 7,
     motion: {type: waypoints, points: [[0.5, 2.2], [-6.5, 2.2]], speed: 0.9, mode: pingpong}}
  - {name: passer, class_name: person, variant: walk, shape: 5,
     motion: {type: waypoints, points: [[-5.5, -1.2], [1.5, -1.2]], speed: 0.5, mode: pingpong}}
  - {name: stander, class_name: person, variant: stand, shape: 2,
     motion: {type: static, pose: [-5.0, -2.8, -90.0]}}
  - {name: table, class_name: table, motion: {type: static, pose: [-5.0, -3.8, 0.0]}}
  - {name: chair_1, class_name: chair, motion: {type: static, pose: [-6.5, -3.8, 0.0]}}
  - {name: chair_2, class_name: chair, motion: {type: static, pose: [-3.5, -3.8, 180.0]}}
  - {name: pallet_jack, class_name: pallet_jack,
     motion: {type: waypoints, points: [[7.0, -3.5], [7.0, 2.0]], speed: 0.5, mode: pingpong}}
  - {name: cart, class_name: cart,
     motion: {type: waypoints, points: [[-2.0, -2.7], [2.5, -2.7]], speed: 0.5, mode: pingpong}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [2.5, 4.5, 0.0]}}
  - {name: robotino, class_name: robotino,
     motion: {type: waypoints, points: [[2.5, -0.2], [2.5, 2.8]], speed: 0.4, mode: pingpong}}
  - {name: youbot, class_name: youbot,
     motion: {type: waypoints, points: [[-6.0, 3.5], [-3.0, 3.5], [-3.0, 4.7], [-6.0, 4.7]],
              speed: 0.35, mode: loop}}
  - {name: p3dx, class_name: p3dx, motion: {type: static, pose: [5.5, 5.5, -90.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [-7.2, 4.2, 0.0]}}
  - {name: pallet_1, class_name: pallet_box, motion: {type: static, pose: [6.8, -5.8, 90.0]}}
  - {name: pallet_2, class_name: pallet_box, motion: {type: static, pose: [8.1, -5.8, 90.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
