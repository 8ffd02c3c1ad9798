# Central map builder (coopmap.mapping.MappingConfig). Seconds, metres, radians.
# One set of defaults for every hall: nothing here is tuned per scenario.
# Paper thresholds (Appendix A; DESIGN.md §2)
min_confidence: 0.3          # detections below are dropped
double_detection_dt: 0.11    # sightings this close in time may be doubles
double_new_fraction: 0.5     # ... when they add at most this fraction of new footprint
reid_timeout: 1.0            # unseen longer: lost, re-identified by class within a growing ray
reid_growth: 0.5             # m/s the ray of a lost instance grows at least (else at its last speed)
reid_object_growth: 0.2      # ... once lost, for the 'object' group (furniture, bins, pallets, carts): moved only by someone
reid_max_gate: 4.0           # m, the largest re-identification radius
# Beyond the paper
coast_time: 1.0              # the Kalman filter predicts an unseen track this long, then holds it
heading_coast_time: 0.3      # ... and its heading turns at its yaw rate this long, then holds
edge_margin: 0.2             # a box reaching this close to its BEV region's border may be cut by it ...
edge_weight: 0.25            # ... and weighs this much in the estimates and class votes (1: full)
edge_sigma: 0.3              # m, its centre's std in the position filter (null: edge_weight alone) ...
edge_still_time: 2.0         # s, ... unless the instance moved this recently (a turn-around at the border)
tentative_timeout: 0.5       # an unconfirmed instance unseen this long is deleted
paint_lost_speed: 0.1        # m/s: a lost instance last seen faster is not painted ...
lost_dynamic_max_age: 10.0   # ... and is deleted after this long unseen (null: never)
max_age: 120.0               # an instance unseen this long is deleted (null: never)
drop_in_static: true         # detections centred in a wall or rack are false positives
dims_alpha: 0.2              # weight of a new detection in the w / l average
confidence_alpha: 0.3        # weight of a new detection in the confidence average
association:                 # class-agnostic gating: a class flip never opens a second instance
  gate_scale: 1.0            # gate = this x the larger ray (w + l) / 2
  class_cost: 0.3            # m added x (1 - posterior of the detection's class)
  lost_cost: 0.3             # m added for a lost instance
  unmatched_factor: 1.0      # a detection stays unmatched at this x its largest gated pair's cost at the gate ...
  unmatched_gate: pair       # ... the pair's gate, the larger of the two rays (instance: the instance's own)
  reid_min_probability: 0.2  # a lost instance is re-identified only by a class it holds this likely
  reid_after_birth: true     # a new instance that, once confirmed, is a lost one takes its id
  part_area_ratio: 0.35      # a box of another class, smaller than this x a standing instance and inside it,
  part_probability: 0.5      # ... (posterior below this) is a part: a sighting, not a measurement
existence:                   # log-odds: birth, support, free space, deletion
  hit: 1.0                   # per detection, x (score - score_floor) / (1 - score_floor)
  score_floor: 0.15          # a detection this doubtful adds no existence
  birth: -0.4                # added to a new instance's first hit
  confirm: 2.0               # confirmed (painted, published) from here
  cap: 4.0                   # largest log-odds
  delete: -1.0               # deleted here
  miss: 0.0                  # lost per robot that should see it, does not detect it, but segments it
  free: 0.8                  # lost per robot that should see it and segments its footprint empty
  support_cells: 3           # class-map cells with an object in the grown footprint that count as support
  support_margin: 0.2        # m, the footprint grown by this on every side for that test
  max_range: 8.0             # m, free-space evidence only this close to a sensor
  border: 0.3                # m the footprint must lie inside the BEV region
  max_speed: 0.3             # m/s: no free-space evidence for faster instances
  occlusion_step: 0.2        # m between the samples of the line-of-sight test
classes:
  memory: 4.0                # s, time constant of the score-weighted class votes
  switch_ratio: 1.3          # the class changes only when another vote reaches this x its own
yaw:
  flip_threshold: 2.356194490192345  # 3 pi / 4: a larger jump from the heading is a flip
  still_flip_threshold: 1.75 # ... for an instance slower than patch.follow_speed (turns slowly)
  direction_memory: 3.0      # s, time constant of the direction votes (flips)
  direction_cap: 4.0         # largest direction vote: a real turn-around wins in a few detections
  motion_classes: [person, p3dx, p3at]  # they walk / drive forwards: heading from velocity
  motion_speed: 0.2          # m/s from which the heading follows the motion
  motion_sigma: 0.08         # rad, std of the motion heading
  motion_vote: 2.0           # direction vote of the motion per update
  motion_gate: 3.0           # std: a motion heading further off the detections' axis lags a turn
  direction_confidence_power: 1.0  # a detection votes score x yaw_conf ** this (0: ignore yaw_conf)
  fix_swaps: true            # undo boxes turned by pi / 2 (w and l swapped)
  shape_elongation: 1.25     # a standing instance this elongated (patch and box) ...
  shape_sigma: 0.05          # ... takes its axis from its patch's shape (rad std)
  still_accel_noise: 0.01    # rad^2/s^3, heading q of an instance slower than patch.follow_speed
  moving_accel_noise: 1.0    # rad^2/s^3, heading q at least, of an instance faster (a pushed cart turns)
  turn_ratio: 0.8            # innovations' running mean / RMS from which a standing instance turns on the spot
  turn_alpha: 0.2            # weight of a new innovation in the turn test
  noise_alpha: 0.1           # weight of a new squared innovation in the learnt yaw noise
  still_histogram: true      # a standing instance's axis is the mode of its detections' headings
  histogram_min_mass: 5.0    # ... once they weigh this much (sum of score x direction confidence)
  travel_histogram: true     # a moving holonomic robot / cart: the mode relative to its travel
kalman:
  pos_sigma: 0.05            # m, detection x / y noise (divided by the score as a variance)
  robot_pos_sigma: 0.01      # m, a robot's own pose
  yaw_sigma: 0.08            # rad, detection yaw noise
  robot_yaw_sigma: 0.01
  init_vel_sigma: 1.0        # m/s, a new track's velocity uncertainty
  # position filter q (m^2/s^3) per class group adapts between these with the innovations:
  accel_noise: {person: 2.0, robot: 1.0, object: 0.1}          # manoeuvring
  accel_noise_min: {person: 0.003, robot: 0.003, object: 0.001} # constant velocity
  nis_low: 2.0               # averaged NIS at which q is the minimum (expected value: 2)
  nis_high: 8.0              # ... and the maximum
  nis_alpha: 0.2             # weight of a new NIS in the average
  nis_instant: 13.8          # an update's NIS above this (chi2, 2 dof, 0.1 %) sets q at once
  yaw_accel_noise: {person: 4.0, robot: 1.0, object: 0.001}   # rad^2/s^3
patch:                       # occupancy patches cropped from the segmentation
  size: 2.8                  # m, side of a patch (>= the largest object diagonal)
  margin: 0.1                # m, crop margin around the box
  decay: 0.7                 # evidence kept per observation
  occupied_ratio: 0.3        # hits / observations to paint a cell
  min_observations: 0.9      # evidence needed before a cell counts
  class_agnostic: true       # any object pixel is a hit (the class is the posterior's)
  follow_speed: 0.2          # m/s: only a faster instance's patch turns with its heading
  clip_to_box: true          # a patch paints only inside the filtered box
limits:                      # sanity limits on input: outside is dropped, counted, warned
  min_box_size: 0.02         # m, smallest w or l
  max_box_size: 4.0          # m, largest w or l
  max_distance: 30.0         # m from the sensor
  max_detections: 2000       # per frame (the most confident kept)
  max_image_side: 4096       # px of a class map
  max_robot_speed: 5.0       # m/s: a faster robot pose is a jump (its filter restarts)
  warn_period: 10.0          # s between two warnings of one kind
cycle:                       # when frames are fused (coopmap.mapping.cycle.CyclePolicy)
  slop: 0.05                 # s, pairing of a robot's detections and segmentation
  max_wait: 0.5              # s a silent robot may hold the fusion watermark back
  stale_after: 0.5           # s: a silent robot is "stale"
