# Central map builder (coopmap.mapping.MappingConfig). Seconds, metres, radians.
# Paper thresholds (Appendix A; DESIGN.md §2)
min_confidence: 0.3          # detections below are dropped
double_detection_dt: 0.11    # same-class sightings this close in time may be doubles
double_new_fraction: 0.5     # ... when they add at most this fraction of new footprint
reid_timeout: 1.0            # unseen longer: lost, re-identified by class within a growing ray
reid_growth: 0.5             # m/s the ray of a lost instance grows at least (else at its last speed)
reid_max_gate: 4.0           # m, the largest re-identification radius
class_votes: 3               # repeated votes that flip an instance's class
class_switch_margin: 0.4     # a vote this much more confident flips it at once
class_mismatch_gate: 0.5     # another class matches only within this fraction of the ray
class_mismatch_cost: 0.5     # m added to the assignment cost of a class mismatch
flip_threshold: 2.356194490192345  # 3 pi / 4: a larger yaw jump is a 180-degree flip
flip_count: 5                # flips undone before a non-symmetric instance takes the new yaw
# Beyond the paper
coast_time: 1.0              # the Kalman filter predicts an unseen track this long, then holds it
lost_cost: 0.3               # m added to the assignment cost of a lost instance
min_hits: 3                  # sightings before a new instance is confirmed
keep_min_hits: 5             # a lost instance seen fewer times is deleted (false positive)
tentative_timeout: 0.5       # an unconfirmed instance unseen this long is deleted
paint_lost_speed: 0.1        # m/s: a lost instance last seen faster is not painted ...
lost_dynamic_max_age: 10.0   # ... and is deleted after this long unseen (null: never)
max_age: 120.0               # an instance unseen this long is deleted (null: never)
stale_after: 0.5             # a robot silent this long is "stale"
late_policy: drop            # a frame older than its robot's last processed one is dropped
dims_alpha: 0.2              # weight of a new detection in the w / l average
confidence_alpha: 0.3        # weight of a new detection in the confidence average
kalman:
  pos_sigma: 0.05            # m, detection x / y noise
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
  yaw_accel_noise: {person: 4.0, robot: 1.0, object: 0.001}   # rad^2/s^3
patch:                       # occupancy patches cropped from the segmentation
  size: 2.8                  # m, side of a patch (>= the largest object diagonal)
  margin: 0.1                # m, crop margin around the box
  decay: 0.7                 # evidence kept per observation (0.7: best paper1/paper2 map IoU)
  occupied_ratio: 0.4        # hits / observations to paint a cell
  min_observations: 0.9      # evidence needed before a cell counts
