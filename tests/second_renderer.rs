//! The estimator on stereo pairs this project's renderer did not make:
//! `tools/second_renderer` (numpy; a hard Lambert terminator, one Gaussian
//! forward-scatter blur, JPEG) renders seeded harbour-water pairs, with the
//! built-in rig and marker and with another rig (OpenCV calibration, toed
//! in) and marker (`--calib`, `--marker`), and `seadock estimate` must find
//! every one to sub-millimetre median; with a float and a pole in the
//! scene, every one to a millimetre's median; in turbid water most pairs
//! (on their faint maps), with either rig and marker; and no pair without
//! the marker. Needs python3 with numpy, scipy and pillow: skipped without
//! them unless `SEADOCK_REQUIRE_PYTHON` is set (as `.ci/run` sets it).

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// Renders `n` pairs of `water` with `seed` (and the renderer's `options`)
/// into `dir`, estimates each and returns per pair its worst-ball error,
/// mm, if it was detected (without the marker, `marker=absent`: its
/// fitness if it was, a false detection).
fn errors(dir: &Path, water: &str, n: usize, seed: u64, options: &[&str]) -> Vec<Option<f64>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/second_renderer/render.py");
    let out = Command::new("python3")
        .arg(&script)
        .args([
            water,
            &n.to_string(),
            &seed.to_string(),
            dir.to_str().unwrap(),
        ])
        .args(options)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let mut flags = Vec::new();
    for (file, flag) in [("rig.yml", "--calib"), ("marker.toml", "--marker")] {
        if dir.join(file).exists() {
            flags.extend([
                flag.to_string(),
                dir.join(file).to_str().unwrap().to_string(),
            ]);
        }
    }
    truth
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let pair = [
                dir.join(format!("{k}_left.jpg")),
                dir.join(format!("{k}_right.jpg")),
            ];
            let mut args = vec![
                "estimate",
                pair[0].to_str().unwrap(),
                pair[1].to_str().unwrap(),
            ];
            args.extend(flags.iter().map(String::as_str));
            let e: serde_json::Value = serde_json::from_str(&seadock_ok(&args)).unwrap();
            if e["detected"] != true {
                return None;
            }
            if t["balls_left_optical_mm"].is_null() {
                return e["fitness"].as_f64();
            }
            let truth = serde_json::json!({
                "balls": t["balls_left_optical_mm"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| serde_json::json!({"center_mm": c}))
                    .collect::<Vec<_>>()
            });
            Some(worst_ball_error(&e, &truth))
        })
        .collect()
}

#[test]
fn harbour_pairs_from_another_renderer_are_found_to_sub_millimetres() {
    if !(python_with("numpy") && python_with("scipy") && python_with("PIL")) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Measured medians 0.32 and 0.54 mm; with refined poses kept only
    // within 16 sample points of the search's best the first was 0.74 mm
    // (three pairs 3.9–11.5 mm off). One pair of the second set is a wrong
    // pose, 50 mm off: its green ball is classified on its lit half only.
    for (name, seed, options, most_mm) in [
        ("builtin", 3, &[][..], 0.6),
        (
            "other rig and marker",
            17,
            &["toe=3", "baseline=150", "marker=wide"][..],
            1.0,
        ),
    ] {
        let sub = dir.path().join(seed.to_string());
        let errors = errors(&sub, "harbour", 8, seed, options);
        assert!(errors.iter().all(Option::is_some), "{name}: {errors:.2?}");
        let errors: Vec<f64> = errors.into_iter().flatten().collect();
        let median = quantile(&errors, 0.5);
        eprintln!("second renderer, harbour, {name}: worst-ball errors {errors:.2?} mm");
        assert!(median <= most_mm, "{name}: median {median:.2} mm");
        let far = errors.iter().filter(|&&e| e > 5.0).count();
        assert!(far <= 1, "{name}: {far} pairs more than 5 mm off");
    }
}

#[test]
fn turbid_pairs_from_another_renderer_are_found_on_their_faint_maps_and_empty_ones_are_not() {
    if !(python_with("numpy") && python_with("scipy") && python_with("PIL")) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // c ≈ 4.5 m⁻¹ under a bright veil: the balls' corrected saturations
    // are 0.03–0.15, below the usual floor, and none of these pairs was
    // found before the faint maps. Measured: all 6, worst-ball errors
    // 0.8–11.5 mm (median 6.7); 5 of 6 at a median of 9.8 mm before the
    // shaded sides were completed. With another rig and marker: all 6,
    // within 1.2–5.6 mm (median 3.9), since the faint maps read stretched
    // colours; 5 of 6 before, one of them 48 mm off (1 of 6 before the
    // shaded sides).
    for (set, seed, options, least, most_mm, worst_mm) in [
        ("turbid", 4, &[][..], 5, 9.0, f64::INFINITY),
        (
            "turbid, another rig and marker",
            49,
            &["toe=3", "baseline=150", "marker=wide"][..],
            6,
            6.0,
            8.0,
        ),
    ] {
        let sub = dir.path().join(format!("turbid-{seed}"));
        let found = errors(&sub, "turbid", 6, seed, options);
        eprintln!("second renderer, {set}: worst-ball errors {found:.2?} mm");
        let detected: Vec<f64> = found.into_iter().flatten().collect();
        assert!(
            detected.len() >= least,
            "{set}: {} of 6 detected",
            detected.len()
        );
        let median = quantile(&detected, 0.5);
        assert!(median <= most_mm, "{set}: median {median:.2} mm");
        let worst = detected.iter().copied().fold(0.0, f64::max);
        assert!(worst <= worst_mm, "{set}: one {worst:.2} mm off");
    }
    for (water, seed) in [("turbid", 24), ("clear", 21)] {
        let sub = dir.path().join(format!("{water}-absent"));
        let false_fitness: Vec<f64> = errors(&sub, water, 6, seed, &["marker=absent"])
            .into_iter()
            .flatten()
            .collect();
        assert!(
            false_fitness.is_empty(),
            "{water} without the marker: false detections at F {false_fitness:?}"
        );
    }
}

#[test]
fn cluttered_pairs_from_another_renderer_are_found_despite_floats_and_poles() {
    if !(python_with("numpy") && python_with("scipy") && python_with("PIL")) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // A float in a ball's colour beside the marker in every pair, a pole in
    // front of a ball in most. Measured medians 0.86 and 0.62 mm; three
    // wrong poses (27 and 89 mm in clear water, 14 mm in coastal): a pole
    // across a ball in both images, whose visible halves differ by the
    // pole's parallax, so that the search fits the ball's depth to them.
    for (water, seed) in [("clear", 31), ("coastal", 32)] {
        let found = errors(&dir.path().join(water), water, 8, seed, &["clutter=1"]);
        eprintln!("second renderer, {water}, cluttered: worst-ball errors {found:.2?} mm");
        assert!(found.iter().all(Option::is_some), "{water}: {found:.2?}");
        let found: Vec<f64> = found.into_iter().flatten().collect();
        let median = quantile(&found, 0.5);
        assert!(median <= 1.0, "{water}: median {median:.2} mm");
        let far = found.iter().filter(|&&e| e > 5.0).count();
        assert!(far <= 2, "{water}: {far} pairs more than 5 mm off");
    }
}
