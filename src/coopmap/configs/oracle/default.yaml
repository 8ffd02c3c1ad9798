# The oracle detection source (coopmap.scenario.OracleConfig): ground truth of what each
# robot's LiDAR sees, degraded like a detector. Metres, radians.
sigma_xy: 0.05               # std of the centre error along x and y
sigma_yaw: 0.05              # std of the yaw error
sigma_dims: 0.0              # std of the width / length error
miss_rate: 0.05              # a visible body is not detected
false_positive_rate: 0.02    # false detections per true detection (>= 1 draw per frame)
confusion_rate: 0.0          # a detection gets a random other class
flip_rate: 0.0               # a detection's yaw is turned by pi
score_range: [0.6, 1.0]      # scores of true detections
false_positive_score_range: [0.3, 0.6]
seed: 0
