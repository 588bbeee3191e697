//! Outputs that must not change unless a change says why: `render`,
//! `estimate` and `track` with generation budgets, and `sweep --quick`, run
//! through the binary and compared with the files in `tests/golden/`.
//! `estimate` and `track` run with the paper's colour model
//! (`--colour windows`), whose outputs are pinned since before the workspace
//! split, and `estimate` once more with the default colour model.
//!
//! Wall-clock fields (`elapsed_ms`, the sweep's `timings.csv` and the timing
//! column of its report) are left out; images are compared by a hash of their
//! decoded pixels, so that a new PNG encoder does not count as a change.
//! `SEADOCK_BLESS=1 cargo test --release --test golden` rewrites the files
//! after an intended change; the commit that does so says why.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use common::*;

/// FNV-1a over an image's size and RGB pixels.
fn pixel_hash(path: &Path) -> String {
    let img = image::open(path).expect("a rendered image").to_rgb8();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let size = [img.width().to_le_bytes(), img.height().to_le_bytes()].concat();
    for &b in size.iter().chain(img.as_raw()) {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A rendered dataset as text: its text files and a hash per image.
fn dataset(dir: &Path) -> String {
    let mut out = String::new();
    for name in ["truth.jsonl", "rig.toml", "marker.toml"] {
        let text = std::fs::read_to_string(dir.join(name)).expect(name);
        writeln!(out, "== {name}\n{text}").unwrap();
    }
    for side in ["left", "right"] {
        let mut files: Vec<_> = std::fs::read_dir(dir.join(side))
            .expect("image directory")
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        for f in files {
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            writeln!(out, "{side}/{name} {}", pixel_hash(&f)).unwrap();
        }
    }
    out
}

/// JSON records without their wall-clock field.
fn without_timing_json(text: &str) -> String {
    json_lines(text)
        .into_iter()
        .map(|mut r| {
            r.as_object_mut().unwrap().remove("elapsed_ms");
            r.to_string() + "\n"
        })
        .collect()
}

/// CSV rows without their `elapsed_ms` column (found by the header; the
/// records' optional columns follow it).
fn without_elapsed_column(text: &str) -> String {
    let column = text
        .lines()
        .next()
        .and_then(|h| h.split(',').position(|c| c == "elapsed_ms"));
    text.lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let kept: Vec<&str> = cells
                .iter()
                .enumerate()
                .filter(|&(i, _)| Some(i) != column)
                .map(|(_, c)| *c)
                .collect();
            kept.join(",") + "\n"
        })
        .collect()
}

/// The sweep report without its wall-clock figures: the total compute time
/// and the last column of the table of every combination.
fn without_compute_time(report: &str) -> String {
    let mut out = String::new();
    let mut in_every = false;
    for line in report.lines() {
        in_every |= line.starts_with("## Every combination");
        let line = match line.find("Compute time of all trials:") {
            Some(at) => line[..at].to_owned(),
            None if in_every && line.starts_with('|') => {
                let cells: Vec<&str> = line.trim_end_matches('|').split('|').collect();
                cells[..cells.len() - 1].join("|")
            }
            None => line.to_owned(),
        };
        out += &line;
        out.push('\n');
    }
    out
}

/// Checks `actual` against `tests/golden/NAME`, or writes it there when blessing.
fn check(name: &str, actual: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("SEADOCK_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("{path:?}"));
    assert!(
        expected == actual,
        "{name} changed:\n--- expected\n{expected}\n--- actual\n{actual}"
    );
}

#[test]
fn render_estimate_and_track_outputs_are_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let d = |sub: &str| dir.path().join(sub).to_str().unwrap().to_owned();
    let (pair, seq, rnd, empty) = (d("pair"), d("seq"), d("rnd"), d("empty"));
    seadock_ok(&["render", "--out", &pair, "--pose", "550,-40,30,4,6,-15"]);
    seadock_ok(&["render", "--out", &seq, "--frames", "8", "--seed", "3"]);
    seadock_ok(&["render", "--out", &rnd, "--random", "3", "--seed", "5"]);
    seadock_ok(&[
        "render",
        "--out",
        &empty,
        "--pose",
        "600,0,0,0,0,0",
        "--no-marker",
    ]);
    for (name, sub) in [
        ("pair", &pair),
        ("seq", &seq),
        ("rnd", &rnd),
        ("empty", &empty),
    ] {
        check(&format!("render_{name}.txt"), &dataset(Path::new(sub)));
    }

    let image = |set: &str, side: &str| format!("{set}/{side}/000000.png");
    let (l, r) = (image(&pair, "left"), image(&pair, "right"));
    let estimates: [(&str, Vec<&str>); 5] = [
        (
            "estimate_relative_colour.jsonl",
            vec!["--generations", "400"],
        ),
        ("estimate_default.jsonl", vec!["--generations", "400"]),
        (
            "estimate_no_seeding.jsonl",
            vec!["--generations", "300", "--no-seeding", "--seed", "9"],
        ),
        (
            "estimate_no_coarse_binary.jsonl",
            vec![
                "--generations",
                "300",
                "--no-coarse-to-fine",
                "--coding",
                "binary",
            ],
        ),
        ("estimate_no_marker.jsonl", vec!["--generations", "200"]),
    ];
    for (name, flags) in estimates {
        let (l, r) = if name.contains("no_marker") {
            (image(&empty, "left"), image(&empty, "right"))
        } else {
            (l.clone(), r.clone())
        };
        let mut args = vec!["estimate", l.as_str(), r.as_str()];
        args.extend(flags);
        if name != "estimate_relative_colour.jsonl" {
            args.extend(["--colour", "windows"]);
        }
        check(name, &without_timing_json(&seadock_ok(&args)));
    }

    let (left, right) = (format!("{seq}/left"), format!("{seq}/right"));
    let track = seadock_ok(&[
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--generations",
        "150",
        "--colour",
        "windows",
    ]);
    check("track.jsonl", &without_timing_json(&track));
    let csv = d("track.csv");
    seadock_ok(&[
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--generations",
        "150",
        "--no-seeding",
        "--colour",
        "windows",
        "--out",
        &csv,
    ]);
    check(
        "track_no_seeding.csv",
        &without_elapsed_column(&std::fs::read_to_string(&csv).unwrap()),
    );
}

#[test]
fn the_quick_sweep_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    seadock_ok(&["sweep", "--quick", "--out", out.to_str().unwrap()]);
    for name in [
        "sweep.toml",
        "budget.csv",
        "trials.csv",
        "combinations.csv",
        "table1.csv",
        "table2.csv",
    ] {
        let text = std::fs::read_to_string(out.join(name)).expect(name);
        check(&format!("sweep_{name}"), &text);
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    check("sweep_report.md", &without_compute_time(&report));
}
