t: &t [0.1, -0.2, 0.3]
r: &r {rpy_deg: [10, -20, 30]}
translation_m: *t
rotation: *r
