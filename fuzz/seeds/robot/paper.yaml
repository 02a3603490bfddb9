robot:
  translation_m: [0.379, 0.035, -0.325]
  rotation: {rot_x_y_deg: [-90, 0]}
