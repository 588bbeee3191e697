//! `--method blob` through the binary: the same contract as RM-GA (JSON
//! fields, calibrations, `--marker`, bad input), with `"method": "blob"`
//! added to its records.

mod common;

use common::*;

/// A lens with moderate radial-tangential distortion and a slight toe-in,
/// laid out as OpenCV's `cv::FileStorage` writes a `stereoCalibrate` result.
const OPENCV: &str = "%YAML:1.0
---
image_width: 640
image_height: 480
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 610.5, 0., 322.1, 0., 609.8, 241.3, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.21, 0.07, 0.0011, -0.0007, -0.01 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 608.9, 0., 317.4, 0., 610.2, 238.6, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.20, 0.065, -0.0005, 0.0009, -0.009 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 0.9998477, 0., 0.0174524, 0., 1., 0., -0.0174524, 0., 0.9998477 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -165.0, 0.8, 2.1 ]
";

/// Another marker: 50 mm balls, farther apart than the built-in ones.
const MARKER: &str = r#"name = "four-ball"

[[ball]]
name = "red"
center_mm = [0.0, 0.0, -70.0]
diameter_mm = 50.0
hue_deg = 0.0

[[ball]]
name = "green"
center_mm = [0.0, -75.0, 35.0]
diameter_mm = 50.0
hue_deg = 120.0

[[ball]]
name = "blue"
center_mm = [-30.0, 70.0, 45.0]
diameter_mm = 50.0
hue_deg = 240.0
"#;

fn render(dir: &str, extra: &[&str]) -> (String, String) {
    let mut args = vec!["render", "--out", dir, "--pose", "580,-40,30,3,-5,14"];
    args.extend(extra);
    seadock_ok(&args);
    (
        format!("{dir}/left/000000.png"),
        format!("{dir}/right/000000.png"),
    )
}

#[test]
fn blob_estimates_a_rendered_pair_with_the_contract_fields() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let (l, r) = render(d, &[]);
    let e: serde_json::Value =
        serde_json::from_str(&seadock_ok(&["estimate", &l, &r, "--method", "blob"])).unwrap();
    assert_eq!(e["method"], "blob");
    assert_eq!(e["detected"], true, "{e}");
    let fitness = e["fitness"].as_f64().unwrap();
    assert!((0.2..=1.0).contains(&fitness), "{e}");
    assert_eq!(e["pose"]["position_mm"].as_array().unwrap().len(), 3);
    assert_eq!(e["pose"]["quaternion_wxyz"].as_array().unwrap().len(), 4);
    let names: Vec<&str> = e["balls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["red", "green", "blue"]);
    for field in ["generations", "evaluations", "elapsed_ms"] {
        assert!(e[field].is_number(), "{field} in {e}");
    }
    let error = worst_ball_error(&e, &truth(dir.path())[0]);
    assert!(error < 1.5, "worst-ball error {error:.2} mm");
    // RM-GA's records carry no method field: they are as they always were.
    let rmga: serde_json::Value =
        serde_json::from_str(&seadock_ok(&["estimate", &l, &r, "--generations", "50"])).unwrap();
    assert!(rmga.get("method").is_none(), "{rmga}");
}

#[test]
fn a_bad_method_exits_2_naming_the_flag() {
    let out = seadock(&["estimate", "a.png", "b.png", "--method", "sift"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains("--method"), "{stderr}");
    assert!(out.stdout.is_empty());
    let out = seadock(&["track", "--method", "", "--frames", "1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--method"));
}

#[test]
fn blob_reads_an_opencv_calibration_and_a_marker_file() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, marker) = (dir.path().join("stereo.yml"), dir.path().join("m.toml"));
    std::fs::write(&calib, OPENCV).unwrap();
    std::fs::write(&marker, MARKER).unwrap();
    let (calib, marker) = (calib.to_str().unwrap(), marker.to_str().unwrap());
    let out = dir.path().join("pair");
    let o = out.to_str().unwrap();
    let files = ["--calib", calib, "--marker", marker];
    let (l, r) = render(o, &files);
    let mut args = vec!["estimate", l.as_str(), r.as_str(), "--method", "blob"];
    args.extend(files);
    let e: serde_json::Value = serde_json::from_str(&seadock_ok(&args)).unwrap();
    assert_eq!(e["detected"], true, "{e}");
    let error = worst_ball_error(&e, &truth(&out)[0]);
    assert!(error < 2.0, "worst-ball error {error:.2} mm");
    // Without the marker file the balls are the wrong size and distance apart.
    let e: serde_json::Value = serde_json::from_str(&seadock_ok(&[
        "estimate", &l, &r, "--method", "blob", "--calib", calib,
    ]))
    .unwrap();
    assert_eq!(e["detected"], false, "{e}");
}

#[test]
fn blob_tracks_a_rendered_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    seadock_ok(&["render", "--out", d, "--frames", "12", "--seed", "3"]);
    let (left, right) = (format!("{d}/left"), format!("{d}/right"));
    let records = json_lines(&seadock_ok(&[
        "track", "--left", &left, "--right", &right, "--method", "blob",
    ]));
    let truth = truth(dir.path());
    assert_eq!(records.len(), 12);
    for (k, (e, t)) in records.iter().zip(&truth).enumerate() {
        assert_eq!(e["frame"], k);
        assert_eq!(e["method"], "blob");
        assert_eq!(e["detected"], true, "frame {k}: {e}");
        let error = worst_ball_error(e, t);
        assert!(error < 2.0, "frame {k}: worst-ball error {error:.2} mm");
    }
}
