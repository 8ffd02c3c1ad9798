# The authors' network (DESIGN.md §2): ResNet-50 keypoint FPN + FCN segmentation,
# 608 x 608 BEV over x [0, 10) m, y [-5, 5) m; 45,212,563 trainable parameters.
backbone: resnet50
geometry:
  min_x: 0.0
  max_x: 10.0
  min_y: -5.0
  max_y: 5.0
  min_z: -0.5
  max_z: 3.0
  rows: 608
  cols: 608
down_ratio: 4
head_channels: 64
seg_dropout: 0.1
backbone_weights: null
canonical_symmetric_yaw: true
