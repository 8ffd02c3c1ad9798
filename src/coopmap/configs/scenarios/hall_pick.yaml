# An order-picking zone, written in session 17 by a helper who had not read the map builder
# and run once as the untuned check of the defaults (the eleventh scenario; nothing in the
# map builder was chosen on it). The hall generator offers wall racks and, in halls 24 m
# wide or more, a free-standing double rack row; with hall seed 31 the double row stands at
# x -5.5..5.35, y -4.1..-1.8, the south wall rack at x -7.2..6.4, y -12..-10.75 and the north
# wall rack at x -7.7..5.9, y 10.75..12. The picking aisle A runs east-west between the
# double row and the south wall rack (y -10.75..-4.1); it meets the cross aisle B past the
# row's east end (x 5.35..11) at the junction round (8.2, -7.4); the north aisle N runs along
# the row's north face. A group of three walks east down aisle A and turns north into aisle
# B (t ~ 10-15 s), a Pioneer 3-DX (going north, at t ~ 6 s) and a Robotino (going east, at
# t ~ 10 s) cross the junction, a person pushes a cart east along aisle N and round the
# row's corner, a picker stands at the south rack, a person walks west down aisle A, stops
# for 4 s and walks on, a pallet jack is moved back and forth north of aisle N, three pallet
# boxes stand at the rack faces, a table and a chair stand in the south-east corner by the
# junction with a trash can beside them. Placements were checked for overlaps at every tick
# and for each object being seen (in some robot's 10 x 10 m view ahead) by the simulator
# alone. Map frame = hall frame; metres, seconds, degrees.
name: hall_pick
description: >-
  A 22 x 24 m order-picking hall with pillars, centred at the origin, with a free-standing
  double rack row in the middle; three RB-Kairos: one parked at the west end of the picking
  aisle looking east down it at (-6.6, -7.4, 0 deg), one driving east along the row's north
  face at y = 0.6 behind a person pushing a cart, one driving a circle of radius 1.6 m round
  the junction of the picking aisle and the cross aisle at (8.2, -7.4); three people walking
  east down the picking aisle together and turning north into the cross aisle, a person
  pushing a cart along the north aisle and round the corner, a picker standing at the south
  rack, a person walking, stopping for 4 s and walking on, a Pioneer 3-DX and a Robotino
  crossing the junction at different times, a pallet jack moved back and forth, three pallet
  boxes at the rack faces, a table, a chair and a trash can in the south-east corner.
duration: 20.0
rate_hz: 10.0
seed: 97
hall: {size_x: 22.0, size_y: 24.0, centre: [0.0, 0.0], seed: 31, pillars: true}
robots:
  - name: pick_a
    motion: {type: static, pose: [-6.6, -7.4, 0.0]}
  - name: pick_b
    motion:
      type: waypoints
      points: [[-8.0, 0.6], [3.5, 0.6]]
      speed: 0.6
      mode: once
  - name: pick_c
    motion:
      type: velocity
      pose: [8.478, -5.824, 170.0]
      commands:
        - {vx: 0.6, wz_deg: 21.49, duration: 30.0}   # a left circle of radius 1.6 m about (8.2, -7.4)
actors:
  # the group: two side by side with a third behind, turning left on concentric arcs round
  # (6.4, -6.0); the right one (outer) starts 0.8 m ahead, all three stop at t ~ 18.3 s
  - {name: group_left, class_name: person, variant: walk, shape: 2,
     motion: {type: waypoints, speed: 0.9, mode: once,
              points: [[-3.5, -7.0], [6.4, -7.0], [6.783, -6.924], [7.107, -6.707],
                       [7.324, -6.383], [7.4, -6.0], [7.4, -1.0]]}}
  - {name: group_right, class_name: person, variant: carry, shape: 5,
     motion: {type: waypoints, speed: 0.9, mode: once,
              points: [[-2.7, -7.8], [6.4, -7.8], [7.089, -7.663], [7.673, -7.273],
                       [8.063, -6.689], [8.2, -6.0], [8.2, -1.46]]}}
  - {name: group_back, class_name: person, variant: walk, shape: 7,
     motion: {type: waypoints, speed: 0.9, mode: once,
              points: [[-4.7, -7.4], [6.4, -7.4], [6.936, -7.293], [7.39, -6.99],
                       [7.693, -6.536], [7.8, -6.0], [7.8, -2.83]]}}
  # a person pushing a cart along the north aisle and round the row's corner: the cart runs
  # 1.3 m ahead of her on the same path (corner rounded, radius 1.5 m)
  - {name: pusher, class_name: person, variant: walk, shape: 1,
     motion: {type: waypoints, speed: 0.6, mode: once,
              points: [[-4.5, -0.7], [2.5, -0.7], [3.074, -0.586], [3.561, -0.261],
                       [3.886, 0.226], [4.0, 0.8], [4.0, 3.0]]}}
  - {name: cart, class_name: cart,
     motion: {type: waypoints, speed: 0.6, mode: once,
              points: [[-3.2, -0.7], [2.5, -0.7], [3.074, -0.586], [3.561, -0.261],
                       [3.886, 0.226], [4.0, 0.8], [4.0, 4.3]]}}
  - {name: picker, class_name: person, variant: stand, shape: 4,
     motion: {type: static, pose: [-1.5, -10.2, -90.0]}}
  - name: browser
    class_name: person
    variant: walk
    shape: 6
    motion:
      type: velocity
      pose: [4.5, -9.0, 180.0]
      repeat: false
      commands:
        - {vx: 0.8, duration: 4.0}
        - {vx: 0.0, duration: 4.0}
        - {vx: 0.8, duration: 12.0}
  - {name: p3dx, class_name: p3dx,
     motion: {type: waypoints, points: [[9.6, -9.9], [9.6, 1.0]], speed: 0.6, mode: once,
              start_delay: 2.0}}
  - {name: robotino, class_name: robotino,
     motion: {type: waypoints, points: [[3.0, -4.9], [10.2, -4.9]], speed: 0.5, mode: once}}
  - {name: pallet_jack, class_name: pallet_jack,
     motion: {type: waypoints, points: [[-3.5, 2.5], [2.0, 2.5]], speed: 0.45, mode: pingpong}}
  - {name: pallet_1, class_name: pallet_box, motion: {type: static, pose: [-3.6, -4.75, 0.0]}}
  - {name: pallet_2, class_name: pallet_box, motion: {type: static, pose: [-2.2, -4.75, 0.0]}}
  - {name: pallet_3, class_name: pallet_box, motion: {type: static, pose: [3.5, -10.15, 0.0]}}
  - {name: table, class_name: table, motion: {type: static, pose: [7.8, -11.35, 0.0]}}
  - {name: chair, class_name: chair, motion: {type: static, pose: [7.8, -10.35, -90.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [10.4, -11.4, 0.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
