surfgrasp_rig: 1
left:
  fx: 800.0
  fy: 800.0
  cx: 319.5
  cy: 239.5
  distortion: [0, 0, 0, 0, 0]
  image_size: [640, 480]
baseline_m: 0.06
robot:
  translation_m: [0.379, 0.035, -0.325]
  rotation: {matrix: [[0, 0, -1], [1, 0, 0], [0, -1, 0]]}
