//! `seadock track --mcap`: the log read back by the Python `mcap` package,
//! Foxglove's own reader (tests/py/mcap_check.py), every topic and count
//! checked, and a copy cut short (as a killed run leaves it) still readable.
//!
//! Needs `python3` with `mcap`; without them the test fails when
//! `SEADOCK_REQUIRE_PYTHON` is set (as `.ci/run` sets it) and otherwise
//! skips with a printed reason.

mod common;

use std::process::Command;

use common::*;

#[test]
fn the_mcap_log_reads_back_in_foxgloves_reader_with_every_topic_and_count() {
    if !python_with("mcap") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = seq.display().to_string();
    seadock_ok(&[
        "render", "--out", &s, "--frames", "15", "--seed", "4", "--water", "II",
    ]);
    let log = dir.path().join("run.mcap");
    let l = log.display().to_string();
    let (left, right) = (format!("{s}/left"), format!("{s}/right"));
    let records = json_lines(&seadock_ok(&[
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--generations",
        "100",
        "--mcap",
        &l,
    ]));
    assert_eq!(records.len(), 15);
    let out = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/py/mcap_check.py"
        ))
        .args([&l, "15"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // A log that cannot be created is the flag's fault.
    let out = seadock(&[
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--mcap",
        "/nonexistent/x.mcap",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("seadock: --mcap: /nonexistent/x.mcap"),
        "{err}"
    );
}
