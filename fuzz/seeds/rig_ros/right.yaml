image_width: 640
image_height: 480
camera_name: narrow_stereo/right
camera_matrix:
  rows: 3
  cols: 3
  data: [806.1, 0, 309.7, 0, 805.2, 236.1, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [-0.19, 0.061, 0, 0, 0, 0, 0, 0.024]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999424905809, -0.0174463200515, -0.0290772000859, 0.017609860364, 0.999830471809, 0.0053777745669, 0.0289784483045, -0.00588672727328, 0.999562702373]
projection_matrix:
  rows: 3
  cols: 4
  data: [808.05, 0, 372.746822357, -97.2643511633, 0, 808.05, 241.481134415, 0, 0, 0, 1, 0]
