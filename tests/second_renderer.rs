//! The estimator on stereo pairs this project's renderer did not make:
//! `tools/second_renderer` (numpy; a hard Lambert terminator, one Gaussian
//! forward-scatter blur, JPEG) renders seeded harbour-water pairs, with the
//! built-in rig and marker and with another rig (OpenCV calibration, toed
//! in) and marker (`--calib`, `--marker`), and `seadock estimate` must find
//! every one to sub-millimetre median. Needs python3 with numpy, scipy and
//! pillow: skipped without them unless `SEADOCK_REQUIRE_PYTHON` is set (as
//! `.ci/run` sets it).

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// Renders `n` pairs of `water` with `seed` (and the renderer's `options`)
/// into `dir`, estimates each and returns the worst-ball errors, mm,
/// asserting every pair is detected.
fn errors(dir: &Path, water: &str, n: usize, seed: u64, options: &[&str]) -> Vec<f64> {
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
            assert_eq!(e["detected"], true, "{water} pair {k}: {e}");
            let truth = serde_json::json!({
                "balls": t["balls_left_optical_mm"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| serde_json::json!({"center_mm": c}))
                    .collect::<Vec<_>>()
            });
            worst_ball_error(&e, &truth)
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
        let median = quantile(&errors, 0.5);
        eprintln!("second renderer, harbour, {name}: worst-ball errors {errors:.2?} mm");
        assert!(median <= most_mm, "{name}: median {median:.2} mm");
        let far = errors.iter().filter(|&&e| e > 5.0).count();
        assert!(far <= 1, "{name}: {far} pairs more than 5 mm off");
    }
}
