//! `seadock robustness --quick` through the binary: the table, its report and
//! its figure, one row per water × scene × method with the contract's
//! columns; the same seed gives the same table; bad waters are refused.

mod common;

use common::*;

#[test]
fn the_quick_robustness_run_writes_its_table_report_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let out = dir.path().join(name);
        seadock_ok(&["robustness", "--quick", "--out", out.to_str().unwrap()]);
        out
    };
    let (a, b) = (run("a"), run("b"));
    let csv = std::fs::read_to_string(a.join("robustness.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for column in [
        "water",
        "method",
        "frames",
        "detection_rate",
        "median_ball_error_mm",
        "p90_ball_error_mm",
        "false_detections",
    ] {
        assert!(header.contains(&column), "{column} in {header:?}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Three waters, plain scenes, two methods.
    assert_eq!(rows.len(), 6, "{csv}");
    let cell = |row: &[&str], column: &str| {
        let i = header.iter().position(|h| *h == column).unwrap();
        row[i].to_owned()
    };
    let clear_rmga = rows
        .iter()
        .find(|r| cell(r, "water") == "clear" && cell(r, "method") == "rmga")
        .unwrap();
    assert_eq!(cell(clear_rmga, "detection_rate"), "1.0000");
    assert!(
        cell(clear_rmga, "median_ball_error_mm")
            .parse::<f64>()
            .unwrap()
            < 3.0
    );
    assert!(rows.iter().all(|r| cell(r, "false_detections") == "0"));
    assert_eq!(
        csv,
        std::fs::read_to_string(b.join("robustness.csv")).unwrap()
    );
    let report = std::fs::read_to_string(a.join("robustness.md")).unwrap();
    assert!(report.contains("| 3C | plain | blob |"), "{report}");
    assert!(image::open(a.join("robustness.png")).is_ok());

    let out = seadock(&[
        "robustness",
        "--quick",
        "--waters",
        "clear,murky",
        "--out",
        "x",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--waters"));
}
