//! `kill -9` at seeded random moments of `track`, `sweep` and `dock`: what
//! they leave parses up to the last complete record, missing at most the
//! record being written, and an interrupted sweep or docking campaign
//! resumes to the very records an uninterrupted one writes.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use common::*;

/// Starts `seadock args`, kills it with SIGKILL `after` the moment `ready`
/// first holds (polled every 5 ms, for at most a minute); whether it had
/// finished by then.
fn kill_after(args: &[&str], ready: impl Fn() -> bool, after: Duration) -> bool {
    let mut child = Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..12_000 {
        if ready() || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(after);
    let finished = child.try_wait().unwrap().is_some();
    // Child::kill is SIGKILL on Unix: no handler, no flush, no cleanup.
    let _ = child.kill();
    child.wait().unwrap();
    finished
}

/// The complete lines of `text` and whether a torn one follows them.
fn complete_lines(text: &str) -> (Vec<&str>, bool) {
    let torn = !text.is_empty() && !text.ends_with('\n');
    let mut lines: Vec<&str> = text.split_terminator('\n').collect();
    if torn {
        lines.pop();
    }
    (lines, torn)
}

#[test]
fn a_killed_track_leaves_whole_records() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let mut records = 0;
    for (k, ext) in ["jsonl", "csv", "jsonl", "csv"].into_iter().enumerate() {
        let out = dir.path().join(format!("t{k}.{ext}"));
        let o = out.to_str().unwrap();
        let after = Duration::from_millis(rng.random_range(300..2500));
        kill_after(
            &["track", "--frames", "60", "--generations", "30", "--out", o],
            || true,
            after,
        );
        let Ok(text) = std::fs::read_to_string(&out) else {
            // Killed before its first record: no file, none truncated.
            continue;
        };
        let (lines, _torn) = complete_lines(&text);
        records += lines.len();
        if ext == "jsonl" {
            for (i, line) in lines.iter().enumerate() {
                let v: serde_json::Value = serde_json::from_str(line)
                    .unwrap_or_else(|e| panic!("{o}: line {}: {e}: {line}", i + 1));
                assert_eq!(v["frame"], i as u64, "{o}: frames in order, none lost");
            }
        } else if let Some((header, rows)) = lines.split_first() {
            let columns = header.split(',').count();
            for (i, row) in rows.iter().enumerate() {
                assert_eq!(row.split(',').count(), columns, "{o}: row {}", i + 1);
                assert_eq!(row.split(',').next(), Some(i.to_string().as_str()));
            }
        }
    }
    assert!(records > 0, "some run was killed after its first records");
}

fn sweep_args(out: &Path) -> Vec<String> {
    [
        "sweep",
        "--quick",
        "--out",
        out.to_str().unwrap(),
        "--populations",
        "10,20",
        "--selection-rates",
        "0.6",
        "--mutation-rates",
        "0.05,0.1",
        "--trials",
        "60",
        "--horizon-s",
        "0.3",
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn a_killed_sweep_parses_and_resumes_to_the_same_trials() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let args = sweep_args(&whole);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    seadock_ok(&refs);
    let expected = std::fs::read_to_string(whole.join("trials.csv")).unwrap();

    let mut rng = Pcg64Mcg::seed_from_u64(12);
    let mut partial = 0;
    for k in 0..3 {
        let out = dir.path().join(format!("killed{k}"));
        let args = sweep_args(&out);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        // The first at any moment of the run (perhaps before its first
        // trial); the others at a moment after a first trial is recorded,
        // among the trials running in parallel.
        let trials = out.join("trials.csv");
        let rows = || std::fs::read_to_string(&trials).is_ok_and(|t| t.lines().count() > 1);
        if k == 0 {
            kill_after(
                &refs,
                || true,
                Duration::from_millis(rng.random_range(100..3000)),
            );
        } else {
            kill_after(&refs, rows, Duration::from_millis(rng.random_range(0..300)));
        }
        // What is there reads as --resume reads it ...
        if out.join("trials.csv").exists() {
            let (trials, timings) = seadock_lab::sweep::read_sweep_records(&out, false)
                .unwrap_or_else(|e| panic!("killed sweep {k}: {e}"));
            assert!(trials.len() <= 240 && timings.len() <= 240);
            partial += usize::from(trials.len() < 240);
        }
        // ... and resuming (or starting afresh, when no trial was recorded)
        // ends with what an uninterrupted run records.
        let mut resume = refs.clone();
        resume.push("--resume");
        if !out.join("sweep.toml").exists() {
            resume.pop();
        }
        seadock_ok(&resume);
        assert_eq!(
            std::fs::read_to_string(out.join("trials.csv")).unwrap(),
            expected,
            "killed sweep {k}, resumed"
        );
    }
    assert!(
        partial > 0,
        "some sweep was killed part-way through its trials"
    );
}

/// The whole rows of a CSV file (header first), asserting that each has the
/// header's column count and that at most the last line is torn.
fn whole_csv_rows(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let (lines, _torn) = complete_lines(&text);
    if let Some((header, rows)) = lines.split_first() {
        let columns = header.split(',').count();
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(
                row.split(',').count(),
                columns,
                "{}: row {}",
                path.display(),
                i + 1
            );
        }
    }
    lines.into_iter().map(String::from).collect()
}

#[test]
fn a_killed_docking_leaves_whole_telemetry_rows() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(13);
    let mut periods = 0;
    for k in 0..3 {
        let out = dir.path().join(format!("dock{k}"));
        let o = out.to_str().unwrap();
        let telemetry = out.join("telemetry.csv");
        let rows = || whole_csv_rows(&telemetry).len() > 1;
        kill_after(
            &["dock", "--water", "clear", "--timeout-s", "8", "--out", o],
            rows,
            Duration::from_millis(rng.random_range(0..1500)),
        );
        let csv = whole_csv_rows(&telemetry);
        for (i, row) in csv.iter().skip(1).enumerate() {
            assert_eq!(row.split(',').next(), Some(i.to_string().as_str()), "{o}");
        }
        let jsonl = std::fs::read_to_string(out.join("telemetry.jsonl")).unwrap_or_default();
        let (lines, _) = complete_lines(&jsonl);
        for (i, line) in lines.iter().enumerate() {
            let v: serde_json::Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{o}: telemetry.jsonl line {}: {e}", i + 1));
            assert_eq!(v["period"], i as u64, "{o}: periods in order");
        }
        // The two logs of a period are written together: one may be a
        // period ahead of the other, never more.
        assert!(
            lines.len().abs_diff(csv.len().saturating_sub(1)) <= 1,
            "{o}"
        );
        whole_csv_rows(&out.join("genes.csv"));
        eprintln!("killed docking {k}: {} periods recorded", lines.len());
        periods += lines.len();
    }
    assert!(
        periods > 0,
        "some docking was killed after its first periods"
    );
}

#[test]
fn a_killed_docking_campaign_resumes_to_the_same_runs() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &Path| {
        [
            "dock", "--runs", "200", "--sensor", "oracle", "--seed", "5", "--out",
        ]
        .map(String::from)
        .into_iter()
        .chain([out.to_str().unwrap().to_string()])
        .collect::<Vec<_>>()
    };
    // Runs finish in parallel, in any order: compare the sorted rows.
    let sorted = |path: &Path| {
        let mut rows = whole_csv_rows(path);
        rows[1..].sort();
        rows
    };
    let whole = dir.path().join("whole");
    let a = args(&whole);
    seadock_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let expected = sorted(&whole.join("runs.csv"));
    assert_eq!(expected.len(), 201);

    let mut rng = Pcg64Mcg::seed_from_u64(14);
    let out = dir.path().join("killed");
    let a = args(&out);
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    let runs = out.join("runs.csv");
    let rows = || whole_csv_rows(&runs).len() > 1;
    let finished = kill_after(&refs, rows, Duration::from_millis(rng.random_range(0..400)));
    let partial = whole_csv_rows(&runs);
    eprintln!(
        "killed campaign: {} of 200 runs recorded",
        partial.len().saturating_sub(1)
    );
    assert!(!finished && partial.len() < 201, "killed mid-campaign");
    for row in &partial[1..] {
        assert!(
            expected.contains(row),
            "a killed run's row is one of the whole campaign's"
        );
    }
    seadock_ok(&refs);
    assert_eq!(sorted(&runs), expected, "resumed");
}
