%YAML:1.0
---
image_width: 640
image_height: 480
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 8e2, 0e0, 3.195e2, 0e0, 8e2, 2.395e2, 0e0, 0e0, 1e0 ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0e0, 0e0, 0e0, 0e0, 0e0 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 8e2, 0e0, 3.195e2, 0e0, 8e2, 2.395e2, 0e0, 0e0, 1e0 ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0e0, 0e0, 0e0, 0e0, 0e0 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1e0, 0e0, 0e0, 0e0, 1e0, 0e0, 0e0, 0e0, 1e0 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -6e-2, 0e0, 0e0 ]
