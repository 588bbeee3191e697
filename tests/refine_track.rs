//! The refined estimate through the binary: the rendered 90-frame approach
//! (800 → 400 mm with sway and yaw) tracked to a fraction of a millimetre
//! from the first frame, every frame with its uncertainty and its balls'
//! visibility; `--refine none` reports the search's pose without them.

mod common;

use common::*;

#[test]
fn the_approach_is_tracked_below_a_third_of_a_millimetre_from_the_first_frame() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let truth = rendered_approach(dir.path());
    let (left, right) = (format!("{d}/left"), format!("{d}/right"));
    let track = |refine: &str| {
        json_lines(&seadock_ok(&[
            "track",
            "--left",
            &left,
            "--right",
            &right,
            "--generations",
            "300",
            "--seed",
            "9",
            "--refine",
            refine,
        ]))
    };
    let records = track("edges");
    assert_eq!(records.len(), 90);
    let errors: Vec<f64> = records
        .iter()
        .zip(&truth)
        .map(|(r, t)| worst_ball_error(r, t))
        .collect();
    let (median, max) = (quantile(&errors, 0.5), quantile(&errors, 1.0));
    eprintln!("refined approach: worst-ball error median {median:.3} mm, max {max:.3} mm");
    assert!(median <= 0.3, "median {median:.3} mm");
    for r in &records {
        let sd = &r["uncertainty"]["position_sd_mm"];
        assert!(
            (0..3).all(|i| sd[i].as_f64().is_some_and(|v| v > 0.0 && v < 1.0)),
            "frame {}: {sd}",
            r["frame"]
        );
        let balls = r["balls"].as_array().unwrap();
        assert!(balls.iter().all(|b| b["visible"] == true), "{r}");
    }
    let plain = track("none");
    assert!(plain.iter().all(|r| r.get("uncertainty").is_none()));
    let plain_errors: Vec<f64> = plain
        .iter()
        .zip(&truth)
        .map(|(r, t)| worst_ball_error(r, t))
        .collect();
    let plain_median = quantile(&plain_errors, 0.5);
    eprintln!("unrefined approach: worst-ball error median {plain_median:.3} mm");
    assert!(plain_median > median, "the refinement is what gets there");
}

#[test]
fn the_blob_baseline_is_refined_too_and_a_bad_refine_value_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    seadock_ok(&["render", "--out", d, "--pose", "600,0,0,0,0,10"]);
    let (left, right) = (
        format!("{d}/left/000000.png"),
        format!("{d}/right/000000.png"),
    );
    let blob = |refine: &str| {
        json_lines(&seadock_ok(&[
            "estimate", &left, &right, "--method", "blob", "--refine", refine,
        ]))
        .remove(0)
    };
    let refined = blob("edges");
    assert_eq!(refined["method"], "blob");
    assert!(
        refined["uncertainty"]["orientation_sd_deg"][2]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(blob("none").get("uncertainty").is_none());
    let out = seadock(&["estimate", &left, &right, "--refine", "sharpest"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("--refine"), "{stderr}");
}
