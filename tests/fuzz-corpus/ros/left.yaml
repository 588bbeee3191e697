image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [601.234, 0.000000, 318.765, 0.000000, 600.987, 241.123, 0.000000, 0.000000, 1.000000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.112345, 0.043210, 0.000123, -0.000456, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0.000000, -0.008727, 0.000000, 1.000000, 0.000000, 0.008727, 0.000000, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590.000000, 0.000000, 320.000000, 0.000000, 0.000000, 590.000000, 240.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000]
