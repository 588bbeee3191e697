//! Bad input through the binary: exit status 2 and one line on stderr that
//! names the file or flag.

mod common;

use std::path::Path;

use common::*;

fn assert_refused(args: &[&str], needle: &str) {
    let out = seadock(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "seadock {args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "{stderr:?} should name {needle:?}");
    assert!(out.stdout.is_empty());
}

/// A valid rendered pair in `dir`.
fn pair(dir: &Path) -> (String, String) {
    let d = dir.to_str().unwrap();
    seadock_ok(&["render", "--out", d, "--pose", "600,0,0,0,0,10"]);
    (
        format!("{d}/left/000000.png"),
        format!("{d}/right/000000.png"),
    )
}

#[test]
fn bad_images_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = pair(dir.path());
    let missing = dir.path().join("missing.png");
    assert_refused(
        &["estimate", missing.to_str().unwrap(), &right],
        "missing.png",
    );
    let corrupt = dir.path().join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    assert_refused(
        &["estimate", &left, corrupt.to_str().unwrap()],
        "corrupt.png",
    );
    let small = dir.path().join("small.png");
    image::RgbImage::new(320, 240).save(&small).unwrap();
    assert_refused(&["estimate", small.to_str().unwrap(), &right], "320x240");
    let grey = dir.path().join("grey.png");
    image::open(&left).unwrap().to_luma8().save(&grey).unwrap();
    assert_refused(&["estimate", &left, grey.to_str().unwrap()], "grey.png");
    let grey_jpeg = dir.path().join("grey.jpg");
    image::open(&left)
        .unwrap()
        .to_luma8()
        .save(&grey_jpeg)
        .unwrap();
    assert_refused(
        &["estimate", grey_jpeg.to_str().unwrap(), &right],
        "greyscale",
    );
}

#[test]
fn bad_calibrations_and_markers_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = pair(dir.path());
    let p = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let calib = p(
        "stereo.yml",
        "%YAML:1.0\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 2. ]\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--calib", &calib],
        "stereo.yml",
    );
    let toml = p("rig.toml", "[left]\nimage_size = [640, 480]\n");
    assert_refused(&["estimate", &left, &right, "--calib", &toml], "rig.toml");
    assert_refused(
        &["estimate", &left, &right, "--calib", "/no/such/calib.yml"],
        "calib.yml",
    );
    let marker = p(
        "marker.toml",
        "name = \"m\"\n[[ball]]\nname = \"red\"\ncenter_mm = [0, 0]\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--marker", &marker],
        "marker.toml",
    );
    let one_ball = p(
        "one.toml",
        "name = \"m\"\n[[ball]]\nname = \"red\"\ncenter_mm = [0.0, 0.0, 0.0]\ndiameter_mm = 40.0\nhue_deg = 0.0\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--marker", &one_ball],
        "one.toml",
    );
    // A calibration whose image size differs from the images'.
    let hd = p(
        "hd.toml",
        "[left]\nimage_size = [1280, 720]\nfx = 900.0\nfy = 900.0\ncx = 639.5\ncy = 359.5\n[right]\nimage_size = [1280, 720]\nfx = 900.0\nfy = 900.0\ncx = 639.5\ncy = 359.5\n[extrinsics]\ntranslation_mm = [-178.0, 0.0, 0.0]\n",
    );
    assert_refused(&["estimate", &left, &right, "--calib", &hd], "000000.png");
}

#[test]
fn calibration_and_marker_errors_name_the_key_or_ball() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = pair(dir.path());
    let p = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let rig = p(
        "rig.toml",
        "[left]\nimage_size = [640, 480]\nfx = -600.0\nfy = 600.0\ncx = 319.5\ncy = 239.5\n[right]\nimage_size = [640, 480]\nfx = 600.0\nfy = 600.0\ncx = 319.5\ncy = 239.5\n[extrinsics]\ntranslation_mm = [-178.0, 0.0, 0.0]\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--calib", &rig],
        "rig.toml: [left]: focal lengths must be positive",
    );
    let ros = p(
        "left.yaml",
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]}\ndistortion_model: plumb_bob\nprojection_matrix: {rows: 3, cols: 4, data: [600, 0, 319.5, 0, 0, 600, 239.5, 0, 0, 0, 1, 0]}\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--calib", &ros],
        "left.yaml: a ROS camera_info file describes one camera",
    );
    // The number of files is the flag's business.
    assert_refused(
        &[
            "estimate", &left, &right, "--calib", &ros, "--calib", &ros, "--calib", &ros,
        ],
        "--calib: give one calibration file or two",
    );
    let marker = p(
        "marker.toml",
        "name = \"m\"\n[[ball]]\nname = \"red\"\ncenter_mm = [0.0, 0.0, 0.0]\ndiameter_mm = 40.0\nhue_deg = 0.0\n[[ball]]\nname = \"green\"\ncenter_mm = [0.0, 100.0, 0.0]\ndiameter_mm = 40.0\nhue_deg = 360.0\n",
    );
    assert_refused(
        &["estimate", &left, &right, "--marker", &marker],
        "marker.toml: ball \"green\": hue_deg must be in [0, 360)",
    );
}

#[test]
fn bad_flag_values_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (left, right) = pair(dir.path());
    let e = |extra: &[&str]| {
        let mut v = vec!["estimate", left.as_str(), right.as_str()];
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<String>>()
    };
    for (extra, flag) in [
        (vec!["--selection-rate", "nan"], "--selection-rate"),
        (vec!["--selection-rate", "1.5"], "--selection-rate"),
        (vec!["--mutation-rate", "-0.1"], "--mutation-rate"),
        (vec!["--population", "1"], "--population"),
        (vec!["--population", "forty"], "--population"),
        (vec!["--mutation-bits", "0"], "--mutation-bits"),
        (vec!["--x-range", "900,300"], "--x-range"),
        (vec!["--e3-range", "-1.5,0.5"], "--e3-range"),
        (vec!["--z-range", "inf,3"], "--z-range"),
        (vec!["--threshold", "nan"], "--threshold"),
        (vec!["--generations", "0"], "--generations"),
        (vec!["--budget-ms", "-5"], "--budget-ms"),
        (
            vec!["--generations", "10", "--budget-ms", "5"],
            "--generations",
        ),
    ] {
        let args = e(&extra);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_refused(&refs, flag);
    }
    assert_refused(&["estimate", &left], "RIGHT");
    assert_refused(&["render", "--out", "/tmp/x", "--pose", "1,2,3"], "--pose");
    assert_refused(&["render", "--out", "/tmp/x", "--noise", "nan"], "--noise");
    assert_refused(&["track", "--left", &left], "--right");
    assert_refused(
        &["track", "--left", "/no/such/dir", "--right", "/no/such/dir"],
        "--left",
    );
    assert_refused(
        &["track", "--frames", "3", "--out", "/tmp/track.txt"],
        "--out",
    );
    assert_refused(&["track", "--fps", "0"], "--fps");
}

#[test]
fn sequences_must_pair_up() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    seadock_ok(&[
        "render",
        "--out",
        d,
        "--trajectory",
        "approach",
        "--frames",
        "3",
    ]);
    std::fs::remove_file(dir.path().join("right/000002.png")).unwrap();
    let (l, r) = (format!("{d}/left"), format!("{d}/right"));
    assert_refused(&["track", "--left", &l, "--right", &r], "--right");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = empty.to_str().unwrap();
    assert_refused(&["track", "--left", e, "--right", e], "no PNG or JPEG");
}

#[test]
fn a_full_disk_is_one_line_and_a_closed_pipe_ends_quietly() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let commands: [Vec<&str>; 3] = [
        vec!["estimate", &l, &r, "--generations", "20"],
        vec!["generations", "--populations", "10", "--periods", "2"],
        vec!["track", "--frames", "2", "--generations", "20"],
    ];
    for args in &commands {
        if Path::new("/dev/full").exists() {
            let full = std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap();
            let out = Command::new(env!("CARGO_BIN_EXE_seadock"))
                .args(args)
                .stdout(full)
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(2),
                "{args:?} into /dev/full: {stderr}"
            );
            assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
            assert!(stderr.contains("<stdout>"), "{stderr}");
        }
        // A reader that goes away at once, as `| true` does.
        let mut child = Command::new(env!("CARGO_BIN_EXE_seadock"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{args:?} into a closed pipe: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
