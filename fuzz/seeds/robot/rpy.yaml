translation_m: [0.1, -0.2, 0.3]
rotation:
  rpy_deg: [10, -20, 30]
