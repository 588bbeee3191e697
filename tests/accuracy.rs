//! The accuracy acceptance test of the core issue, end to end through the
//! binary: 40 seeded random poses at 350–800 mm (yaw ±25°, roll and pitch
//! ±10°) rendered in clear water must all be detected with a median
//! worst-ball error ≤ 3 mm, a 90th percentile ≤ 8 mm and a median
//! orientation error ≤ 2°; 10 pairs without the marker must not be.

mod common;

use common::*;

#[test]
fn forty_random_poses_are_found_to_millimetres() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    seadock_ok(&["render", "--out", d, "--random", "40", "--seed", "2024"]);
    let truth = truth(dir.path());
    assert_eq!(truth.len(), 40);
    let (mut worst, mut angle) = (Vec::new(), Vec::new());
    for (i, t) in truth.iter().enumerate() {
        let left = format!("{d}/left/{i:06}.png");
        let right = format!("{d}/right/{i:06}.png");
        let seed = i.to_string();
        let out = seadock_ok(&[
            "estimate",
            &left,
            &right,
            "--generations",
            "400",
            "--seed",
            &seed,
        ]);
        let e: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(e["detected"], true, "pose {i} not detected: {e}");
        worst.push(worst_ball_error(&e, t));
        angle.push(angle_deg(&e, t));
    }
    let (median, p90, median_angle) = (
        quantile(&worst, 0.5),
        quantile(&worst, 0.9),
        quantile(&angle, 0.5),
    );
    eprintln!(
        "worst-ball error median {median:.2} mm, p90 {p90:.2} mm; orientation median {median_angle:.2}°"
    );
    assert!(median <= 3.0, "median worst-ball error {median:.2} mm");
    assert!(p90 <= 8.0, "90th percentile {p90:.2} mm");
    assert!(
        median_angle <= 2.0,
        "median orientation error {median_angle:.2}°"
    );
}

#[test]
fn pairs_without_the_marker_are_not_detected() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    seadock_ok(&[
        "render",
        "--out",
        d,
        "--random",
        "10",
        "--seed",
        "77",
        "--no-marker",
    ]);
    for i in 0..10 {
        let (left, right) = (
            format!("{d}/left/{i:06}.png"),
            format!("{d}/right/{i:06}.png"),
        );
        let out = seadock_ok(&[
            "estimate",
            &left,
            &right,
            "--generations",
            "400",
            "--seed",
            "1",
        ]);
        let e: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(
            e["detected"], false,
            "pair {i} without marker detected: {e}"
        );
        assert!(e["fitness"].as_f64().unwrap() < 0.2);
    }
}
