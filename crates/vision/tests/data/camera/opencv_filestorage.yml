%YAML 1.2
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 293.35000000000002, 0., 319.63999999999999, 0., 293.31,
       239.63999999999999, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.0016440000000000001, 0.0035890000000000002,
       0.00063500000000000004, -0.00063500000000000004,
       0.010070000000000001 ]
avg_reprojection_error: 0.18340000000000001
