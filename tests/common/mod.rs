//! Helpers shared by the integration tests: running the `seadock` binary and
//! reading what it writes.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs `seadock` with `args`.
pub fn seadock(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args(args)
        .output()
        .expect("the seadock binary runs")
}

/// Runs `seadock`, asserts success, returns stdout.
pub fn seadock_ok(args: &[&str]) -> String {
    let out = seadock(args);
    assert!(
        out.status.success(),
        "seadock {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Parses JSON lines.
pub fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("a JSON object per line"))
        .collect()
}

/// Renders the built-in 90-frame approach (seed 5) into `dir` and returns
/// its ground truth.
pub fn rendered_approach(dir: &Path) -> Vec<serde_json::Value> {
    let d = dir.to_str().expect("a UTF-8 temporary path");
    seadock_ok(&[
        "render",
        "--out",
        d,
        "--trajectory",
        "approach",
        "--seed",
        "5",
    ]);
    truth(dir)
}

/// Reads a `truth.jsonl` written by `seadock render`.
pub fn truth(dir: &Path) -> Vec<serde_json::Value> {
    json_lines(&std::fs::read_to_string(dir.join("truth.jsonl")).expect("truth.jsonl"))
}

/// The largest distance between the balls of an estimate and of the truth, mm.
pub fn worst_ball_error(estimate: &serde_json::Value, truth: &serde_json::Value) -> f64 {
    let balls = |v: &serde_json::Value| -> Vec<[f64; 3]> {
        v["balls"]
            .as_array()
            .expect("balls")
            .iter()
            .map(|b| {
                let c = b["center_mm"].as_array().expect("center_mm");
                [0, 1, 2].map(|i| c[i].as_f64().expect("number"))
            })
            .collect()
    };
    balls(estimate)
        .iter()
        .zip(balls(truth))
        .map(|(a, b)| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

/// The rotation angle between two `[w, x, y, z]` quaternions, degrees.
pub fn angle_deg(a: &serde_json::Value, b: &serde_json::Value) -> f64 {
    let q = |v: &serde_json::Value| -> [f64; 4] {
        let q = v["pose"]["quaternion_wxyz"].as_array().expect("quaternion");
        [0, 1, 2, 3].map(|i| q[i].as_f64().expect("number"))
    };
    let (p, r) = (q(a), q(b));
    let dot: f64 = (0..4).map(|i| p[i] * r[i]).sum::<f64>().abs().min(1.0);
    (2.0 * dot.acos()).to_degrees()
}

/// The `p`-quantile (0..=1) of `v`: the library's one definition.
pub fn quantile(v: &[f64], p: f64) -> f64 {
    seadock_core::stats::quantile(v, p).expect("values to summarise")
}
