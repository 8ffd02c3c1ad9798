# An aisle between rack rows and a break corner, written in session 15 before any map-builder
# change of that session and run once as the untuned check of the defaults (the eighth
# scenario): a carrying walker followed by a Pioneer 3-DX, a Robotino driving sideways,
# a youBot turning on the spot, a person crossing the aisle, chairs round a table.
# Map frame = hall frame; metres, seconds, degrees.
name: hall_aisle
description: >-
  A 24 x 16 m hall with pillars, centred at the origin; three RB-Kairos: one standing at
  (-10, -1, 0 deg), one driving up and down the aisle at y = 1.5, one turning slowly while
  driving a circle in the east half; a walker carrying a box along the aisle and a
  Pioneer 3-DX following her 1.8 m behind (both stop at its end), a person crossing the aisle back and forth, a
  Robotino driving sideways past the break corner, a youBot turning on the spot, a
  standing Pioneer 3-AT, a table with two chairs, a trash bin, a cart and a pallet jack
  parked, a pallet box.
duration: 20.0
rate_hz: 10.0
seed: 47
hall: {size_x: 24.0, size_y: 16.0, centre: [0.0, 0.0], seed: 23, pillars: true}
robots:
  - name: aisle_a
    motion: {type: static, pose: [-10.0, -1.0, 0.0]}
  - name: aisle_b
    motion:
      type: waypoints
      points: [[-6.0, 1.5], [6.0, 1.5]]
      speed: 0.5
      mode: pingpong
  - name: aisle_c
    motion:
      type: velocity
      pose: [5.0, -4.0, 90.0]
      commands:
        - {vx: 0.4, wz_deg: 12.0, duration: 30.0}
actors:
  - {name: carrier, class_name: person, variant: carry, shape: 1,
     motion: {type: waypoints, points: [[-7.2, -0.5], [8.0, -0.5]], speed: 0.9, mode: once}}
  - {name: follower, class_name: p3dx,
     motion: {type: waypoints, points: [[-9.0, -0.5], [6.6, -0.5]], speed: 0.9, mode: once}}
  - {name: crosser, class_name: person, variant: walk, shape: 6,
     motion: {type: waypoints, points: [[-2.0, -5.0], [-2.0, 4.0]], speed: 1.1, mode: pingpong}}
  - {name: robotino, class_name: robotino,
     motion: {type: waypoints, points: [[-7.0, -3.6], [-2.8, -3.6]], speed: 0.4, mode: pingpong,
              yaw_offset_deg: 90.0}}
  - {name: youbot, class_name: youbot,
     motion: {type: velocity, pose: [-4.5, 2.8, 0.0], commands: [{wz_deg: 20.0, duration: 30.0}]}}
  - {name: p3at, class_name: p3at, motion: {type: static, pose: [-6.5, 3.5, 135.0]}}
  - {name: table, class_name: table, variant: frame, motion: {type: static, pose: [-5.5, -2.4, 10.0]}}
  - {name: chair_1, class_name: chair, motion: {type: static, pose: [-5.3, -1.45, -80.0]}}
  - {name: chair_2, class_name: chair, motion: {type: static, pose: [-4.1, -2.5, 170.0]}}
  - {name: trash_bin, class_name: trash_bin, motion: {type: static, pose: [-8.0, -4.2, 0.0]}}
  - {name: cart, class_name: cart, motion: {type: static, pose: [2.5, 3.6, 0.0]}}
  - {name: pallet_jack, class_name: pallet_jack, motion: {type: static, pose: [4.0, 3.6, 180.0]}}
  - {name: pallet_box, class_name: pallet_box, motion: {type: static, pose: [8.0, -2.5, 90.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
