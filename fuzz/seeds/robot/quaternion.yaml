translation_m: [0.1, -0.2, 0.3]
rotation: {quaternion_xyzw: [0.0, 0.0, 0.7071068, 0.7071068]}
