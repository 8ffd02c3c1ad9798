# A charging and repair corner, written in session 16 by a helper who had not read the map
# builder and run once as the untuned check of the defaults (the tenth scenario; nothing in
# the map builder was chosen on it): a Pioneer 3-AT and a youBot driving in and parking, a
# Pioneer 3-DX going back and forth, two people walking towards each other and passing, a
# cart pushed slowly, a technician standing at a workbench with two chairs, a standing
# Robotino and lift, a parked pallet jack, a trash bin, a trash can and a pallet box.
# Map frame = hall frame; metres, seconds, degrees.
name: hall_charge
description: >-
  An 18 x 14 m hall with pillars, centred at the origin; three RB-Kairos: one parked at a
  charger by the west wall at (-8.3, -1.5, 5 deg), one driving a figure-eight loop round
  (4.2, 0.8) in the east half, one driving straight north across the hall at x = -1.8 for
  10 s and then reversing back; a Pioneer 3-AT and a youBot driving in from the east
  corners and parking, a Pioneer 3-DX going back and forth, two people walking towards
  each other on parallel paths and passing, a cart pushed slowly back and forth, a
  technician standing at a workbench with two chairs, a standing Robotino and lift, a
  parked pallet jack, a trash bin, a trash can and a pallet box.
duration: 20.0
rate_hz: 10.0
seed: 83
hall: {size_x: 18.0, size_y: 14.0, centre: [0.0, 0.0], seed: 63, pillars: true}
robots:
  - name: charge_a
    motion: {type: static, pose: [-8.3, -1.5, 5.0]}
  - name: charge_b
    motion:
      type: waypoints
      points: [[4.2, 0.8], [5.3, 1.84], [6.11, 1.84], [6.4, 0.8], [6.11, -0.24], [5.3, -0.24],
               [4.2, 0.8], [3.1, 1.84], [2.29, 1.84], [2.0, 0.8], [2.29, -0.24], [3.1, -0.24]]
      speed: 0.5
      mode: loop
  - name: charge_c
    motion:
      type: velocity
      pose: [-1.8, -4.6, 90.0]
      repeat: false
      commands:
        - {vx: 0.75, duration: 10.0}
        - {vx: -0.75, duration: 10.0}
actors:
  - {name: p3at, class_name: p3at,
     motion: {type: waypoints, points: [[7.8, -6.0], [7.8, -4.5], [5.0, -4.5]], speed: 0.5,
              mode: once}}
  - {name: youbot, class_name: youbot,
     motion: {type: waypoints, points: [[7.8, 6.0], [7.8, 4.6], [5.6, 4.6]], speed: 0.4,
              mode: once}}
  - {name: p3dx, class_name: p3dx,
     motion: {type: waypoints, points: [[0.8, 3.4], [4.4, 3.4]], speed: 0.4, mode: pingpong}}
  - {name: robotino, class_name: robotino, motion: {type: static, pose: [-5.0, 1.6, 30.0]}}
  - {name: technician, class_name: person, variant: stand, shape: 4,
     motion: {type: static, pose: [-6.0, -2.7, -90.0]}}
  - {name: workbench, class_name: table, variant: workbench,
     motion: {type: static, pose: [-6.0, -3.6, 0.0]}}
  - {name: chair_1, class_name: chair, motion: {type: static, pose: [-4.6, -3.6, 180.0]}}
  - {name: chair_2, class_name: chair, motion: {type: static, pose: [-6.0, -4.6, 90.0]}}
  - {name: walker_east, class_name: person, variant: walk, shape: 1,
     motion: {type: waypoints, points: [[-0.8, -2.5], [6.5, -2.5]], speed: 1.1, mode: pingpong}}
  - {name: walker_west, class_name: person, variant: walk, shape: 6,
     motion: {type: waypoints, points: [[6.5, -3.3], [-0.8, -3.3]], speed: 1.0, mode: pingpong}}
  - {name: cart, class_name: cart,
     motion: {type: waypoints, points: [[-6.2, 0.2], [-3.6, 0.2]], speed: 0.3, mode: pingpong}}
  - {name: pallet_jack, class_name: pallet_jack, motion: {type: static, pose: [7.6, 2.4, -90.0]}}
  - {name: lift, class_name: lift, motion: {type: static, pose: [-6.5, 2.5, 90.0]}}
  - {name: trash_bin, class_name: trash_bin, motion: {type: static, pose: [-4.2, -1.2, 0.0]}}
  - {name: trash_can, class_name: trash_can, motion: {type: static, pose: [1.2, -1.7, 0.0]}}
  - {name: pallet_box, class_name: pallet_box, motion: {type: static, pose: [-3.6, 3.6, 0.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
