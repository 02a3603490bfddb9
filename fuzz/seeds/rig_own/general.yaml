surfgrasp_rig: 1
left: {fx: 812.5, fy: 810.0, cx: 320.2, cy: 241.0, skew: 0.1, distortion: [-0.1, 0.02, 0.001, -0.0005, 0.0, 0.01, 0.0, 0.0], image_size: [640, 480]}
right: {fx: 805.0, fy: 806.0, cx: 318.0, cy: 238.0, distortion: [-0.09, 0.01, 0, 0, 0], image_size: [640, 480]}
extrinsics:
  rotation: {rpy_deg: [0.5, -1.0, 0.2]}
  translation_m: [-0.06, 0.001, 0.0005]
