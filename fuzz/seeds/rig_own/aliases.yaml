surfgrasp_rig: 1
cam: &cam {fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, image_size: [640, 480]}
left: *cam
right: *cam
extrinsics: {rotation: {quaternion_xyzw: [0, 0, 0, 1]}, translation_m: [-0.06, 0, 0]}
