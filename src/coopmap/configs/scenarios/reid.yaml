# Re-identification: a Pioneer 3-DX drives out of every robot's field of view (beyond
# x = 10.3 m, the far edge of both robots' 10 m BEV regions), stays out for about 5 s,
# turns round and comes back; it must keep its id. Metres, seconds, degrees.
name: reid
description: >-
  Two RB-Kairos looking down the hall from x = 0; a Pioneer 3-DX drives from (5, 0) to
  (12, 0) and back at 0.6 m/s (out of view from t ~ 9 s to t ~ 14 s); a person walks a
  loop in view; a chair and a cart stand.
duration: 20.0
rate_hz: 10.0
seed: 5
hall: {size_x: 20.0, size_y: 20.0, centre: [4.5, 0.0], seed: 3, pillars: false}
robots:
  - name: kairos_1
    motion: {type: static, pose: [0.0, 3.0, 0.0]}
  - name: kairos_2
    motion:
      type: velocity
      pose: [0.0, -3.0, 0.0]
      commands:
        - {vy: -0.3, duration: 5.0}
        - {vy: 0.3, duration: 5.0}
actors:
  - name: p3dx
    class_name: p3dx
    variant: laser
    motion:
      type: waypoints
      points: [[5.0, 0.0], [12.0, 0.0]]
      speed: 0.6
      mode: pingpong
  - name: person
    class_name: person
    variant: walk
    shape: 5
    motion:
      type: waypoints
      points: [[2.0, 1.5], [6.0, 1.5], [6.0, 3.5], [2.0, 3.5]]
      speed: 0.8
      mode: loop
  - {name: chair, class_name: chair, motion: {type: static, pose: [3.5, -2.0, 30.0]}}
  - {name: cart, class_name: cart, motion: {type: static, pose: [7.0, -3.0, -60.0]}}
evaluation: {warmup: 1.0, map_every: 2, gif_every: 5, match_distance: 1.0}
