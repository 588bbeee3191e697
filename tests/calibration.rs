//! Each calibration format, end to end: a rig with lens distortion rendered
//! and estimated through the binary. The renderer casts rays through the
//! distorted lens, the estimator undoes the distortion, so the pose comes out
//! right only if both read the file the same, correct way.

mod common;

use common::*;

/// Laid out as OpenCV's `cv::FileStorage` writes a `stereoCalibrate` result.
const OPENCV: &str = "%YAML:1.0
---
image_width: 752
image_height: 480
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.2034567890123457e+02, 0., 3.7812345678901236e+02, 0.,
       6.1998765432109873e+02, 2.4276543210987654e+02, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.8123456789012345e-01, 9.8765432109876540e-02,
       1.2345678901234567e-03, -8.7654321098765432e-04,
       -1.5432109876543210e-02 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.1876543210987651e+02, 0., 3.7398765432109876e+02, 0.,
       6.1912345678901230e+02, 2.3834567890123456e+02, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.7654321098765432e-01, 9.1234567890123456e-02,
       -6.5432109876543210e-04, 1.1111111111111111e-03,
       -1.2345678901234567e-02 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9992384757819563e-01, 0., 1.2341218840003660e-02, 0., 1.,
       0., -1.2341218840003660e-02, 0., 9.9992384757819563e-01 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -1.7912345678901234e+02, 4.3210987654321098e-01,
       1.2345678901234567e+00 ]
";

const ROS_LEFT: &str = "image_width: 640
image_height: 480
camera_name: stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [605.12, 0, 322.45, 0, 604.87, 238.91, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [0.35, -0.12, 0.0008, -0.0005, 0.01, 0.62, -0.08, 0.03]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0, -0.008727, 0, 1, 0, 0.008727, 0, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590, 0, 320, 0, 0, 590, 240, 0, 0, 0, 1, 0]
";

const ROS_RIGHT: &str = "image_width: 640
image_height: 480
camera_name: stereo/right
camera_matrix:
  rows: 3
  cols: 3
  data: [603.98, 0, 317.62, 0, 604.11, 241.37, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [0.33, -0.10, -0.0004, 0.0007, 0.008, 0.60, -0.07, 0.028]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0, 0.008727, 0, 1, 0, -0.008727, 0, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590, 0, 320, -105.02, 0, 590, 240, 0, 0, 0, 1, 0]
";

/// seadock's own rig file: a fisheye lens and a head tilted 8° down.
const SEADOCK: &str = "name = \"fisheye-tilted\"
[left]
image_size = [800, 600]
fx = 420.0
fy = 420.0
cx = 401.3
cy = 297.8
distortion_model = \"equidistant\"
distortion = [0.08, -0.02, 0.004, -0.001]
[right]
image_size = [800, 600]
fx = 421.5
fy = 421.0
cx = 398.7
cy = 301.2
distortion_model = \"equidistant\"
distortion = [0.075, -0.018, 0.0035, -0.0009]
[extrinsics]
translation_mm = [-160.0, 0.0, 0.0]
[mount]
position_mm = [0.0, -80.0, 0.0]
rpy_deg = [0.0, -8.0, 0.0]
";

fn round_trip(files: &[(&str, &str)], pose: &str) {
    let dir = tempfile::tempdir().unwrap();
    let mut calib = Vec::new();
    for (name, text) in files {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        calib.push("--calib".to_string());
        calib.push(path.to_str().unwrap().to_string());
    }
    let calib: Vec<&str> = calib.iter().map(String::as_str).collect();
    let out = dir.path().join("pair");
    let o = out.to_str().unwrap();
    let mut render = vec!["render", "--out", o, "--pose", pose];
    render.extend(&calib);
    seadock_ok(&render);
    let (l, r) = (
        format!("{o}/left/000000.png"),
        format!("{o}/right/000000.png"),
    );
    let mut estimate = vec!["estimate", l.as_str(), r.as_str(), "--generations", "400"];
    estimate.extend(&calib);
    let e: serde_json::Value = serde_json::from_str(&seadock_ok(&estimate)).unwrap();
    let t = &truth(&out)[0];
    let error = worst_ball_error(&e, t);
    assert_eq!(e["detected"], true, "{files:?}: {e}");
    assert!(
        error < 4.0,
        "{:?}: worst-ball error {error:.2} mm",
        files.iter().map(|f| f.0).collect::<Vec<_>>()
    );
    // The rig file written beside the images describes the same rig.
    let rig = format!("{o}/rig.toml");
    let e2: serde_json::Value = serde_json::from_str(&seadock_ok(&[
        "estimate",
        &l,
        &r,
        "--generations",
        "400",
        "--calib",
        &rig,
    ]))
    .unwrap();
    assert!(worst_ball_error(&e2, t) < 4.0);
}

#[test]
fn opencv_filestorage_with_radial_tangential_distortion() {
    round_trip(&[("stereo.yml", OPENCV)], "520,-60,40,4,-6,18");
}

#[test]
fn ros_camera_info_pair_with_rational_polynomial_distortion() {
    round_trip(
        &[("left.yaml", ROS_LEFT), ("right.yaml", ROS_RIGHT)],
        "600,40,-30,-3,5,-12",
    );
}

#[test]
fn seadock_toml_with_fisheye_lenses_and_a_tilted_mount() {
    round_trip(&[("rig.toml", SEADOCK)], "450,20,90,2,3,10");
}
