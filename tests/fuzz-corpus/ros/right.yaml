image_width: 640
image_height: 480
camera_name: narrow_stereo/right
camera_matrix:
  rows: 3
  cols: 3
  data: [603.456, 0.000000, 321.234, 0.000000, 602.789, 238.456, 0.000000, 0.000000, 1.000000]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [-0.101, 0.035, 0.0001, 0.0002, -0.004, 0.001, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0.000000, 0.008727, 0.000000, 1.000000, 0.000000, -0.008727, 0.000000, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590.000000, 0.000000, 320.000000, -105.020000, 0.000000, 590.000000, 240.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000]
