//! `kill -9` at seeded random moments of `track` and `sweep`: what they leave
//! parses up to the last complete record, missing at most the record being
//! written, and an interrupted sweep resumes to the very trials an
//! uninterrupted one records.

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
