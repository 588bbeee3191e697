//! Tracking acceptance: the rendered 90-frame approach (800 → 400 mm with sway
//! and yaw, 30 fps) read back from disk: worst-ball error ≤ 10 mm from frame
//! 3 on, median ≤ 3 mm; and the same seed and frames give the same output.

mod common;

use common::*;

fn strip_timing(records: &[serde_json::Value]) -> Vec<serde_json::Value> {
    records
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().unwrap().remove("elapsed_ms");
            r
        })
        .collect()
}

#[test]
fn the_rendered_approach_is_tracked_to_millimetres_and_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let truth = rendered_approach(dir.path());
    assert_eq!(truth.len(), 90);
    let (left, right) = (format!("{d}/left"), format!("{d}/right/*.png"));
    let args = [
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--generations",
        "1500",
        "--seed",
        "9",
    ];
    let records = json_lines(&seadock_ok(&args));
    assert_eq!(records.len(), 90);
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r["frame"], i);
        assert!((r["t_s"].as_f64().unwrap() - i as f64 / 30.0).abs() < 1e-6);
    }
    let errors: Vec<f64> = records
        .iter()
        .zip(&truth)
        .skip(3)
        .map(|(r, t)| worst_ball_error(r, t))
        .collect();
    let (median, max) = (quantile(&errors, 0.5), quantile(&errors, 1.0));
    eprintln!("worst-ball error from frame 3: median {median:.2} mm, max {max:.2} mm");
    assert!(max <= 10.0, "max worst-ball error {max:.2} mm");
    assert!(median <= 3.0, "median worst-ball error {median:.2} mm");
    // Deterministic: a second run with the same seed gives the same records.
    let again = json_lines(&seadock_ok(&args));
    assert_eq!(strip_timing(&records), strip_timing(&again));
}

#[test]
fn csv_output_and_plot_are_written_as_the_run_goes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("track.csv");
    let plot = dir.path().join("track.png");
    let (o, p) = (out.to_str().unwrap(), plot.to_str().unwrap());
    let stdout = seadock_ok(&[
        "track",
        "--frames",
        "6",
        "--generations",
        "300",
        "--out",
        o,
        "--plot",
        p,
    ]);
    assert!(stdout.is_empty(), "--out sends the records to the file");
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 7);
    assert!(lines[0].starts_with("frame,t_s,detected,fitness,x_mm"));
    let image = image::open(&plot).unwrap();
    assert!(image.width() > 1000);
}
