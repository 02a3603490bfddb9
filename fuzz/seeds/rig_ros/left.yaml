image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [812.3, 0, 331.2, 0, 810.9, 244.9, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [-0.21, 0.083, 0, 0, 0, 0, 0, 0.031]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.996254550973, -0.0310254606354, -0.080711154483, 0.0305698903082, 0.9995089922, -0.00687432305353, 0.0808848037159, 0.00438124448775, 0.996713827146]
projection_matrix:
  rows: 3
  cols: 4
  data: [808.05, 0, 372.746822357, 0, 0, 808.05, 241.481134415, 0, 0, 0, 1, 0]
