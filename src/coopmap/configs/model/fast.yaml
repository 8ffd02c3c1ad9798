# The CPU network: ResNet-18 at 320 x 320 over the same 10 x 10 m (0.03125 m per cell),
# outputs 80 x 80; detection heads of 32 channels (they are half the cost at 64) so that
# the whole detection step fits 100 ms on 2 CPU threads (onnxruntime backend). The
# segmentation head is the small one on the FPN's stride-4 features (seg_head: fpn, the
# shipped model's since the second CPU retrain; see models/README.md), not the authors'
# FCN-8s head (the paper preset keeps that one). `yaw_axis: true` adds the `axis` output
# (sin 2 yaw, cos 2 yaw; the shipped model's since the eighth CPU retrain): the box's axis
# modulo pi without the front / back ambiguity, the front from `direction`'s projection
# onto it (see ModelConfig).
backbone: resnet18
geometry:
  min_x: 0.0
  max_x: 10.0
  min_y: -5.0
  max_y: 5.0
  min_z: -0.5
  max_z: 3.0
  rows: 320
  cols: 320
down_ratio: 4
head_channels: 32
seg_head: fpn
seg_channels: 64
seg_dropout: 0.1
backbone_weights: null
canonical_symmetric_yaw: true
yaw_axis: true
