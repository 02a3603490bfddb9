# The left camera's pose in the robot's frame: p_robot = R p_camera + translation_m
translation_m: [0.379, 0.035, -0.325]
rotation:
  matrix: [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
