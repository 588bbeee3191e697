//! Issue 11 through the binary: corrupt input refused, resources bounded up
//! front, output files never lost, and the messages a new user met. Each
//! case is a regression test of one reported failure and its siblings.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// Asserts that `args` exit 2 with one stderr line containing `needle`.
fn refused(args: &[&str], needle: &str) {
    let out = seadock(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "seadock {args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "{stderr:?} should name {needle:?}");
}

/// A rendered pair in `dir/pair`, as PNG paths.
fn pair(dir: &Path) -> (String, String) {
    let d = dir.join("pair");
    let d = d.to_str().unwrap();
    seadock_ok(&["render", "--out", d, "--pose", "600,0,0,0,0,10"]);
    (
        format!("{d}/left/000000.png"),
        format!("{d}/right/000000.png"),
    )
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> String {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn truncated_images_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = pair(dir.path());
    let mut jpeg = Vec::new();
    image::open(&left)
        .unwrap()
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    let png = std::fs::read(&left).unwrap();
    let whole = write(dir.path(), "whole.jpg", &jpeg);
    seadock_ok(&["estimate", &whole, &right, "--generations", "2"]);
    for (name, bytes) in [
        ("cut2000.jpg", &jpeg[..2000]),
        ("half.jpg", &jpeg[..jpeg.len() / 2]),
        ("noend.jpg", &jpeg[..jpeg.len() - 2]),
        ("half.png", &png[..png.len() / 2]),
        ("cut100.png", &png[..100]),
    ] {
        let path = write(dir.path(), name, bytes);
        refused(&["estimate", &path, &right, "--generations", "2"], name);
    }
}

const CAMERA: &str = "image_size = [640, 480]\nfx = 600.0\nfy = 600.0\ncx = 319.5\ncy = 239.5\n";

fn rig_toml(translation: &str, extra_left: &str) -> String {
    format!(
        "[left]\n{CAMERA}{extra_left}[right]\n{CAMERA}[extrinsics]\ntranslation_mm = {translation}\n"
    )
}

#[test]
fn malformed_and_implausible_calibrations_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let d = dir.path();
    let est = |calib: &[&str], needle: &str| {
        let mut args = vec!["estimate", l.as_str(), r.as_str(), "--generations", "2"];
        for c in calib {
            args.extend(["--calib", c]);
        }
        refused(&args, needle);
    };
    // Arrays of the wrong length, in each place the rig file has one.
    let three = rig_toml("[-178.0, 0.0, 0.0]", "").replacen("[640, 480]", "[640, 480, 3]", 1);
    est(&[&write(d, "size3.toml", three)], "size3.toml: line 2");
    let t4 = rig_toml("[-178.0, 0.0, 0.0, 1.0]", "");
    est(&[&write(d, "t4.toml", t4)], "t4.toml");
    let rpy = rig_toml("[-178.0, 0.0, 0.0]", "")
        + "[mount]\nposition_mm = [0.0, 0.0, 0.0]\nrpy_deg = [0.0, 1.0]\n";
    est(&[&write(d, "rpy.toml", rpy)], "rpy.toml");
    // Units: a baseline in metres, a distortion coefficient of 10⁶.
    let metres = rig_toml("[-0.178, 0.0, 0.0]", "");
    est(&[&write(d, "metres.toml", metres)], "in metres");
    let huge = rig_toml(
        "[-178.0, 0.0, 0.0]",
        "distortion_model = \"opencv\"\ndistortion = [1e6, 0.0, 0.0, 0.0]\n",
    );
    est(
        &[&write(d, "huge.toml", huge)],
        "distortion coefficient 1e6",
    );
    // Two whole OpenCV calibrations: which one was meant cannot be told.
    let opencv = "%YAML:1.0\nimage_width: 640\nimage_height: 480\n\
        M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\n\
        M2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\n\
        R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n\
        T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -178., 0., 0. ]\n";
    let (a, b) = (write(d, "a.yml", opencv), write(d, "b.yml", opencv));
    seadock_ok(&["estimate", &l, &r, "--generations", "2", "--calib", &a]);
    est(&[&a, &b], "b.yml: ");
    // A TOML rig file with a syntax error is reported as TOML.
    est(
        &[&write(d, "syntax.toml", "[left\nfx = 1\n")],
        "malformed TOML",
    );
    // Binary junk is called what it is.
    let junk: Vec<u8> = (0..=255u8).rev().cycle().take(600).collect();
    est(&[&write(d, "junk.bin", &junk)], "not a text file");
    est(
        &[&write(d, "zeros.bin", [0u8; 500])],
        "zeros.bin: not a text file",
    );
    let marker = ["estimate", &l, &r, "--marker", &write(d, "m.bin", [0u8; 9])].map(String::from);
    refused(
        &marker.each_ref().map(String::as_str),
        "m.bin: not a text file",
    );
    // Formats are named as users know them.
    let ros = "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]}\ndistortion_model: plumb_bob\nprojection_matrix: {rows: 3, cols: 4, data: [600, 0, 319.5, 0, 0, 600, 239.5, 0, 0, 0, 1, 0]}\n";
    let left = write(d, "left.yaml", ros);
    let out = seadock(&["estimate", &l, &r, "--calib", &left, "--calib", &a]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("ROS camera_info + OpenCV FileStorage YAML") && !stderr.contains("[Ros"),
        "{stderr}"
    );
    // A right file whose Tx has the wrong sign is the right file's fault.
    let wrong = write(
        d,
        "right.yaml",
        ros.replace("319.5, 0, 0, 600", "319.5, 106.8, 0, 600"),
    );
    est(
        &[&left, &wrong],
        "right.yaml: projection_matrix: Tx is positive",
    );
}

#[test]
fn requests_that_cannot_be_met_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let out = dir.path().join("x");
    let o = out.to_str().unwrap();
    for (args, flag) in [
        (
            vec!["track", "--frames", "1000000000", "--out", "t.jsonl"],
            "--frames",
        ),
        (
            vec!["render", "--out", o, "--random", "1000000000"],
            "--random",
        ),
        (
            vec!["render", "--out", o, "--frames", "1000000000"],
            "--frames",
        ),
        (vec!["render", "--out", o, "--fps", "1e9"], "--fps"),
        (
            vec!["sweep", "--quick", "--out", o, "--horizon-s", "1e9"],
            "--horizon-s",
        ),
        (
            vec!["sweep", "--quick", "--out", o, "--trials", "100000000"],
            "--trials",
        ),
        (vec!["track", "--budget-ms", "1e12"], "--budget-ms"),
        (vec!["track", "--budget-ms", "1e300"], "--budget-ms"),
        (
            vec!["estimate", &l, &r, "--generations", "1000000000000"],
            "--generations",
        ),
        (vec!["generations", "--periods", "1000000000"], "--periods"),
        (vec!["generations", "--period-ms", "1e12"], "--period-ms"),
        (
            vec!["robustness", "--out", o, "--poses", "1000000000"],
            "--poses",
        ),
        (
            vec!["estimate", &l, &r, "--population", "1000000000000"],
            "--population",
        ),
        (
            vec!["estimate", &l, &r, "--x-range", "-1e300,1e300"],
            "--x-range",
        ),
        (
            vec![
                "estimate",
                &l,
                &r,
                "--e1-range",
                "0.9,1.0",
                "--e2-range",
                "0.9,1.0",
            ],
            "no unit quaternion",
        ),
    ] {
        refused(&args, flag);
    }
    assert!(!out.exists(), "nothing is written for a refused request");
    assert!(!Path::new("t.jsonl").exists());
}

#[test]
fn a_failed_run_leaves_the_users_files_as_they_were() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, right) = pair(d);
    // A sequence whose first left image is corrupt.
    let (left_dir, right_dir) = (d.join("bad/left"), d.join("bad/right"));
    std::fs::create_dir_all(&left_dir).unwrap();
    std::fs::create_dir_all(&right_dir).unwrap();
    std::fs::write(left_dir.join("000000.png"), b"\x89PNG\r\n\x1a\nbroken").unwrap();
    std::fs::copy(&right, right_dir.join("000000.png")).unwrap();
    let (ls, rs) = (left_dir.to_str().unwrap(), right_dir.to_str().unwrap());
    for name in ["kept.jsonl", "kept.csv"] {
        let kept = write(d, name, "the user's data\n");
        refused(
            &[
                "track",
                "--left",
                ls,
                "--right",
                rs,
                "--generations",
                "2",
                "--out",
                &kept,
            ],
            "000000.png",
        );
        assert_eq!(std::fs::read_to_string(&kept).unwrap(), "the user's data\n");
    }
    // Output paths are checked before any work, for every command that
    // takes one.
    let kept = write(d, "kept.jsonl", "the user's data\n");
    for (args, needle) in [
        (
            vec!["track", "--frames", "2", "--plot", "/no/such/dir/t.png"],
            "--plot",
        ),
        (vec!["track", "--frames", "2", "--plot", "t.txt"], "--plot"),
        (
            vec!["track", "--frames", "2", "--out", "/no/such/dir/t.jsonl"],
            "--out",
        ),
        (
            vec!["track", "--frames", "2", "--out", d.to_str().unwrap()],
            "--out",
        ),
        (
            vec!["generations", "--plot", "/no/such/dir/g.png"],
            "--plot",
        ),
        (
            vec!["track", "--frames", "2", "--out", &kept, "--plot", "t.txt"],
            "--plot",
        ),
    ] {
        refused(&args, needle);
    }
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "the user's data\n");
    // A dataset directory is not rendered over: its stale images would sit
    // beside the new ones.
    let again = d.join("pair");
    refused(
        &["render", "--out", again.to_str().unwrap(), "--frames", "2"],
        "already holds a dataset",
    );
}

/// A one-combination sweep of two trials into `dir`.
fn tiny_sweep(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        "--quick",
        "--out",
        dir.to_str().unwrap(),
        "--populations",
        "10",
        "--selection-rates",
        "0.6",
        "--mutation-rates",
        "0.1",
        "--horizon-s",
        "0.1",
    ];
    args.extend_from_slice(extra);
    seadock(&args)
}

#[test]
fn sweeps_count_each_trial_once_and_a_failed_start_does_not_block_the_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s");
    assert!(tiny_sweep(&s, &[]).status.success());
    let trials = s.join("trials.csv");
    let text = std::fs::read_to_string(&trials).unwrap();
    assert_eq!(text.lines().count(), 3);
    // A row duplicated by hand is counted once on resume.
    let row = text.lines().nth(1).unwrap();
    std::fs::write(&trials, format!("{text}{row}\n")).unwrap();
    assert!(tiny_sweep(&s, &["--resume"]).status.success());
    assert_eq!(std::fs::read_to_string(&trials).unwrap(), text);

    // A directory holding only the manifest of a run that stopped before its
    // first trial takes a fresh run, with other settings too.
    let failed = dir.path().join("failed");
    std::fs::create_dir(&failed).unwrap();
    std::fs::copy(s.join("sweep.toml"), failed.join("sweep.toml")).unwrap();
    let out = tiny_sweep(&failed, &["--seed", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // merge: a torn or garbage row is an error naming the file, and --out
    // may be neither a shard nor another sweep.
    let (s1, s2) = (s.to_str().unwrap(), failed.to_str().unwrap());
    let merged = dir.path().join("m");
    let m = merged.to_str().unwrap();
    refused(&["sweep", "merge", s1, "--out", s1], "is one of the shards");
    let not_sweep = dir.path().to_str().unwrap();
    refused(&["sweep", "merge", not_sweep, "--out", m], "holds no sweep");
    refused(
        &["sweep", "merge", "/no/such/shard", "--out", m],
        "/no/such/shard: is not a directory",
    );
    refused(
        &["sweep", "merge", s1, "--out", s2],
        "already holds a sweep",
    );
    std::fs::write(&trials, format!("{text}garbage")).unwrap();
    refused(&["sweep", "merge", s1, "--out", m], "trials.csv: line 4");
    std::fs::write(&trials, format!("{text}garbage,row\n")).unwrap();
    refused(&["sweep", "merge", s1, "--out", m], "trials.csv: line 4");
    assert!(!merged.join("trials.csv").exists());
}

#[test]
fn usage_defaults_and_conflicts_read_as_typed() {
    let out = seadock(&[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr.contains("Usage: seadock <COMMAND>") && stderr.contains("track"),
        "{stderr}"
    );
    let help = seadock_ok(&["generations", "--help"]);
    assert!(
        help.contains("[default: 10,20,40,60,80,100,160,240,320,400,500]"),
        "{help}"
    );
    refused(
        &["track", "--left", "a", "--right", "b", "--frames", "3"],
        "--frames",
    );
}

#[test]
fn progress_is_written_as_lines_when_stderr_is_a_log() {
    let out = Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args(["track", "--frames", "3", "--generations", "5"])
        .env("SEADOCK_PROGRESS_S", "0")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| l.contains("tracking")).collect();
    assert_eq!(lines.len(), 3, "{stderr}");
    assert!(
        lines[2].starts_with("seadock: tracking 3/3 frames, "),
        "{stderr}"
    );
    // The rate is rounded to a tenth.
    let rate = lines[2].split(", ").nth(1).unwrap();
    let number = rate.split(' ').next().unwrap();
    assert_eq!(number.split('.').nth(1).map(str::len), Some(1), "{rate}");
    // Without the variable, lines come every 10 s: none in a short run.
    let out = seadock(&["track", "--frames", "2", "--generations", "5"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("tracking"), "{stderr}");
}
