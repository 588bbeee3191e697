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

/// Whether FFmpeg is here to run a test; panics if it must be (as `.ci/run`
/// says with `SEADOCK_REQUIRE_FFMPEG`), otherwise prints why it skips.
pub fn ffmpeg_here() -> bool {
    if seadock_io::ffmpeg::available() {
        return true;
    }
    assert!(
        std::env::var_os("SEADOCK_REQUIRE_FFMPEG").is_none(),
        "ffmpeg is not installed, and SEADOCK_REQUIRE_FFMPEG is set"
    );
    eprintln!("skipped: ffmpeg is not installed (SEADOCK_REQUIRE_FFMPEG makes this a failure)");
    false
}

/// Runs FFmpeg quietly with `args`, asserting success.
pub fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg runs");
    assert!(
        out.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Encodes the image sequences `left` and `right` (FFmpeg patterns such as
/// `dir/left/%06d.png`) side by side into `out` at 30 fps, as a vehicle's
/// camera sends it: H.264, no B-frames, a key frame every 10.
pub fn encode_side_by_side(left: &str, right: &str, out: &str) {
    ffmpeg(&[
        "-framerate",
        "30",
        "-i",
        left,
        "-framerate",
        "30",
        "-i",
        right,
        "-filter_complex",
        "hstack",
        "-c:v",
        "libx264",
        "-bf",
        "0",
        "-g",
        "10",
        "-pix_fmt",
        "yuv420p",
        out,
    ]);
}

/// Whether `python3` can import `module`; panics if it must (as `.ci/run`
/// says with `SEADOCK_REQUIRE_PYTHON`), otherwise prints why it skips.
pub fn python_with(module: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("SEADOCK_REQUIRE_PYTHON").is_none(),
            "python3 cannot import {module}, and SEADOCK_REQUIRE_PYTHON is set"
        );
        eprintln!("skipped: python3 cannot import {module} (pip install {module})");
    }
    ok
}

/// A UDP port free on loopback now.
pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .expect("a loopback socket")
        .local_addr()
        .expect("its address")
        .port()
}
