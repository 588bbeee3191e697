//! `seadock track` on video made by FFmpeg from rendered frames: two files,
//! one side-by-side file, unpaired frames, bad sources, and a live UDP stream
//! FFmpeg sends in real time to 127.0.0.1.
//!
//! These tests need the `ffmpeg` program. Without it they fail when
//! `SEADOCK_REQUIRE_FFMPEG` is set (as `.ci/run` sets it) and otherwise skip
//! with a printed reason.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::*;

/// A rendered approach in random scenes (`seadock render`), `frames` long.
fn render(dir: &Path, frames: usize, seed: u64) {
    let out = dir.display().to_string();
    let (frames, seed) = (frames.to_string(), seed.to_string());
    seadock_ok(&[
        "render", "--out", &out, "--frames", &frames, "--seed", &seed, "--scene", "random",
    ]);
}

/// `dir/side/%06d.png` at 30 fps as a lossless RGB H.264 video, so that the
/// decoded frames are the PNGs' pixels exactly.
fn encode_lossless(dir: &Path, side: &str, out: &Path) {
    let pattern = dir.join(side).join("%06d.png").display().to_string();
    ffmpeg(&[
        "-framerate",
        "30",
        "-i",
        &pattern,
        "-c:v",
        "libx264rgb",
        "-qp",
        "0",
        "-bf",
        "0",
        &out.display().to_string(),
    ]);
}

fn positions(records: &[serde_json::Value]) -> Vec<[f64; 3]> {
    records
        .iter()
        .map(|r| {
            let p = r["pose"]["position_mm"].as_array().expect("position");
            [0, 1, 2].map(|i| p[i].as_f64().expect("number"))
        })
        .collect()
}

/// Each frame's position within 0.5 mm of the PNG run's, at the same times.
fn assert_same_track(video: &[serde_json::Value], png: &[serde_json::Value]) {
    assert_eq!(video.len(), png.len());
    for (i, (v, p)) in positions(video).iter().zip(positions(png)).enumerate() {
        let d = (0..3).map(|k| (v[k] - p[k]).powi(2)).sum::<f64>().sqrt();
        assert!(d <= 0.5, "frame {i}: video {v:?} vs PNG {p:?} ({d:.3} mm)");
        let (tv, tp) = (video[i]["t_s"].as_f64(), png[i]["t_s"].as_f64());
        assert!((tv.unwrap() - tp.unwrap()).abs() < 1e-3, "frame {i}: t_s");
        assert_eq!(video[i]["frame"], png[i]["frame"]);
    }
}

#[test]
fn videos_track_as_their_frames_do_as_two_files_and_side_by_side() {
    if !ffmpeg_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    render(&seq, 12, 5);
    let (l, r) = (dir.path().join("l.mp4"), dir.path().join("r.mp4"));
    encode_lossless(&seq, "left", &l);
    encode_lossless(&seq, "right", &r);
    let sbs = dir.path().join("sbs.mkv");
    let (lp, rp) = (
        seq.join("left/%06d.png").display().to_string(),
        seq.join("right/%06d.png").display().to_string(),
    );
    // Side by side, in another container and a lossless codec (FFV1).
    ffmpeg(&[
        "-framerate",
        "30",
        "-i",
        &lp,
        "-framerate",
        "30",
        "-i",
        &rp,
        "-filter_complex",
        "hstack",
        "-c:v",
        "ffv1",
        &sbs.display().to_string(),
    ]);
    let track = ["--generations", "300", "--seed", "2"];
    let dirs = [
        "track",
        "--left",
        &seq.join("left").display().to_string(),
        "--right",
        &seq.join("right").display().to_string(),
    ];
    let png = json_lines(&seadock_ok(&[&dirs[..], &track].concat()));
    let (ls, rs) = (l.display().to_string(), r.display().to_string());
    let latency = dir.path().join("latency.csv");
    let lat = latency.display().to_string();
    let overlay = dir.path().join("overlay.mp4");
    let ov = overlay.display().to_string();
    let pair = [
        "track",
        "--left",
        &ls,
        "--right",
        &rs,
        "--latency",
        &lat,
        "--overlay",
        &ov,
    ];
    let out = seadock(&[&pair[..], &track].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("12 pairs tracked, 0 left and 0 right frames unpaired, 0 dropped"),
        "{stderr}"
    );
    assert!(stderr.contains("decoded→pose"), "{stderr}");
    let video = json_lines(&String::from_utf8(out.stdout).unwrap());
    assert_same_track(&video, &png);
    // The overlay decodes, one frame per pair, both images side by side
    // under the banner.
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(&overlay)
        .output()
        .expect("ffprobe runs");
    assert_eq!(
        String::from_utf8_lossy(&probe.stdout).trim(),
        format!("1280,{},12", 480 + seadock_io::overlay::BANNER_PX)
    );
    // The latency CSV: a header and a row per frame, no capture time for a
    // recording.
    let csv = std::fs::read_to_string(&latency).unwrap();
    assert_eq!(csv.lines().count(), 13);
    assert!(csv.lines().nth(1).unwrap().starts_with("0,0,,"), "{csv}");
    let sbs = sbs.display().to_string();
    let packed = ["track", "--stereo", &sbs, "--layout", "sbs"];
    let video = json_lines(&seadock_ok(&[&packed[..], &track].concat()));
    assert_same_track(&video, &png);
    // Top-bottom is the other split: a side-by-side video read as top-bottom
    // has the wrong size, and says so.
    let out = seadock(&["track", "--stereo", &sbs, "--layout", "tb"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("seadock: --stereo:")
            && err.contains("1280x480")
            && err.contains("640x960"),
        "{err}"
    );
}

#[test]
fn frames_without_a_partner_are_counted_and_bad_sources_named() {
    if !ffmpeg_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    render(&seq, 8, 9);
    let (l, r) = (dir.path().join("l.mp4"), dir.path().join("r.mp4"));
    encode_lossless(&seq, "left", &l);
    // The right camera starts two frames late: its first frame has the left's
    // third timestamp.
    let rp = seq.join("right/%06d.png").display().to_string();
    ffmpeg(&[
        "-framerate",
        "30",
        "-start_number",
        "2",
        "-i",
        &rp,
        "-vf",
        "setpts=PTS+2/(30*TB)",
        "-c:v",
        "libx264rgb",
        "-qp",
        "0",
        "-bf",
        "0",
        &r.display().to_string(),
    ]);
    let (ls, rs) = (l.display().to_string(), r.display().to_string());
    let out = seadock(&[
        "track",
        "--left",
        &ls,
        "--right",
        &rs,
        "--generations",
        "50",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("6 pairs tracked, 2 left and 0 right frames unpaired"),
        "{stderr}"
    );
    let records = json_lines(&String::from_utf8(out.stdout).unwrap());
    assert_eq!(records.len(), 6);
    assert!((records[0]["t_s"].as_f64().unwrap() - 2.0 / 30.0).abs() < 1e-3);
    // A file that is not there, a file that is not a video, a small video.
    let out = seadock(&["track", "--left", "nothing.mp4", "--right", &rs]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim(),
        "seadock: --left: nothing.mp4: no such file, directory or glob"
    );
    let text = dir.path().join("notes.mp4");
    std::fs::write(&text, "not a video").unwrap();
    let out = seadock(&[
        "track",
        "--left",
        &ls,
        "--right",
        &text.display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("seadock: --right:") && err.contains("notes.mp4"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let small = dir.path().join("small.mp4");
    let lp = seq.join("left/%06d.png").display().to_string();
    ffmpeg(&[
        "-i",
        &lp,
        "-vf",
        "scale=320:240",
        &small.display().to_string(),
    ]);
    let out = seadock(&[
        "track",
        "--left",
        &small.display().to_string(),
        "--right",
        &rs,
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--left") && err.contains("320x240"), "{err}");
}

#[test]
fn a_live_udp_stream_is_tracked_newest_pair_first_with_drops_counted() {
    if !ffmpeg_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    render(&seq, 10, 11);
    let (lp, rp) = (
        seq.join("left/%06d.png").display().to_string(),
        seq.join("right/%06d.png").display().to_string(),
    );
    let sbs = dir.path().join("sbs.mp4");
    encode_side_by_side(&lp, &rp, &sbs.display().to_string());
    let port = free_port();
    // The stream ends 1.5 s after its last packet (FFmpeg's read timeout).
    let url = format!("udp://127.0.0.1:{port}?timeout=1500000&overrun_nonfatal=1");
    let latency = dir.path().join("latency.csv");
    // Slow tracking (many generations) against a 30 fps stream: frames
    // must be dropped for the latency to stay bounded.
    let tracker = Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args([
            "track",
            "--stereo",
            &url,
            "--layout",
            "sbs",
            "--generations",
            "1200",
        ])
        .args(["--latency", &latency.display().to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    // Nine loops of the ten frames, in real time (-re): 3 s.
    ffmpeg(&[
        "-re",
        "-stream_loop",
        "8",
        "-i",
        &sbs.display().to_string(),
        "-c",
        "copy",
        "-f",
        "mpegts",
        &format!("udp://127.0.0.1:{port}?pkt_size=1316"),
    ]);
    let out = tracker.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let records = json_lines(&String::from_utf8(out.stdout).unwrap());
    assert!(records.len() >= 5, "{} records; {stderr}", records.len());
    let line = stderr
        .lines()
        .find(|l| l.contains("pairs tracked"))
        .unwrap_or_else(|| panic!("{stderr}"));
    let count = |after: &str| -> u64 {
        line.split(after)
            .next()
            .unwrap()
            .split_whitespace()
            .last()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!(count(" pairs tracked") as usize, records.len());
    assert!(count(" dropped") > 0, "{line}");
    // Capture → decoded stays bounded: the newest pair is taken, never a
    // queue of old ones. The stream's last frames are left out: MPEG-TS
    // completes a frame's packet only when the next one starts, so the last
    // waits for the read timeout that ends the stream.
    let csv = std::fs::read_to_string(&latency).unwrap();
    let mut ages: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    assert_eq!(ages.len(), records.len());
    ages.truncate(ages.len() - 2);
    ages.sort_by(f64::total_cmp);
    let p99 = ages[(ages.len() * 99).div_ceil(100) - 1];
    assert!(p99 < 500.0, "capture → decoded p99 {p99} ms: {csv}");
    // Capture times: from the first frame, increasing.
    let times: Vec<f64> = records.iter().map(|r| r["t_s"].as_f64().unwrap()).collect();
    assert_eq!(times[0], 0.0);
    assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
    assert!(records.iter().filter(|r| r["detected"] == true).count() >= records.len() / 2);
}
