//! The parameter sweep through the binary: the quick sweep writes the whole
//! report; three shards merge into exactly the files one run writes; an
//! interrupted run resumed gives the same files as an uninterrupted one.

mod common;

use std::path::Path;

use common::*;

const FILES: [&str; 7] = [
    "sweep.toml",
    "budget.csv",
    "trials.csv",
    "combinations.csv",
    "table1.csv",
    "table2.csv",
    "report.md",
];

/// A small sweep: two populations, two of each rate, three trials, 0.5 s.
fn small(out: &Path, extra: &[&str]) -> std::process::Output {
    let o = out.to_str().unwrap();
    let mut args = vec![
        "sweep",
        "--out",
        o,
        "--populations",
        "10,40",
        "--selection-rates",
        "0.4,0.8",
        "--mutation-rates",
        "0.05,0.15",
        "--trials",
        "3",
        "--horizon-s",
        "0.5",
        "--seed",
        "11",
    ];
    args.extend_from_slice(extra);
    seadock(&args)
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

#[test]
fn the_quick_sweep_writes_the_full_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("quick");
    seadock_ok(&["sweep", "--quick", "--out", out.to_str().unwrap()]);
    for f in FILES.iter().chain(&[
        "timings.csv",
        "fig09_population_10.png",
        "fig13_population_80.png",
        "fig14_best.png",
    ]) {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let trials = read(&out, "trials.csv");
    assert_eq!(
        trials.lines().count(),
        1 + 60 * 2,
        "a header and 120 trials"
    );
    let table1 = read(&out, "table1.csv");
    assert_eq!(table1.lines().count(), 1 + 5, "a row per population");
    let report = read(&out, "report.md");
    assert!(
        report.contains("Table 1") && report.contains("0.125"),
        "the paper's figures stand beside ours"
    );
    // Starting again over a finished sweep needs --resume.
    let again = seadock(&["sweep", "--quick", "--out", out.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(2));
}

#[test]
fn three_shards_merge_into_what_one_run_writes() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert!(small(&whole, &[]).status.success());
    let mut shards = Vec::new();
    for k in 1..=3 {
        let shard = dir.path().join(format!("shard{k}"));
        let spec = format!("{k}/3");
        assert!(small(&shard, &["--shard", &spec]).status.success());
        let rows = read(&shard, "trials.csv").lines().count() - 1;
        assert!((7..=9).contains(&rows), "shard {k} ran {rows} of 24 trials");
        shards.push(shard.to_str().unwrap().to_string());
    }
    let merged = dir.path().join("merged");
    let mut args = vec!["sweep", "merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    seadock_ok(&args);
    // The CSVs are byte for byte the same (report.md also gives compute times).
    for f in FILES
        .into_iter()
        .filter(|f| f.ends_with(".csv") || f.ends_with(".toml"))
    {
        assert_eq!(read(&whole, f), read(&merged, f), "{f}");
    }
    // A missing shard is refused by name.
    let partial = dir.path().join("partial");
    let out = seadock(&[
        "sweep",
        "merge",
        &shards[0],
        &shards[1],
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing"));
}

#[test]
fn a_resumed_sweep_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert!(small(&whole, &[]).status.success());
    // Interrupt: keep the header and the first 10 trials, and tear the 11th.
    let cut = dir.path().join("cut");
    assert!(small(&cut, &[]).status.success());
    let trials = read(&cut, "trials.csv");
    let lines: Vec<&str> = trials.lines().collect();
    let mut torn = lines[..11].join("\n");
    torn.push('\n');
    torn.push_str(&lines[11][..lines[11].len() / 2]);
    std::fs::write(cut.join("trials.csv"), torn).unwrap();
    for f in ["combinations.csv", "table1.csv", "table2.csv", "report.md"] {
        std::fs::remove_file(cut.join(f)).unwrap();
    }
    assert!(small(&cut, &["--resume"]).status.success());
    for f in ["trials.csv", "combinations.csv", "table1.csv", "table2.csv"] {
        assert_eq!(read(&whole, f), read(&cut, f), "{f}");
    }
    // Resuming with other settings is refused.
    let other = small(&cut, &["--resume", "--budget", "native"]);
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("--resume"));
}

#[test]
fn bad_settings_and_files_are_refused_by_flag_or_path() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let budget = dir.path().join("bad-budget.csv");
    std::fs::write(&budget, "population,generations_per_frame\n10,many\n").unwrap();
    let short = dir.path().join("short-budget.csv");
    std::fs::write(&short, "population,generations_per_frame\n10,37\n").unwrap();
    let not_a_sweep = dir.path().join("not-a-sweep");
    std::fs::create_dir(&not_a_sweep).unwrap();
    let cases: [(Vec<&str>, &[&str]); 8] = [
        (vec!["sweep", "--out", o, "--trials", "0"], &["--trials"]),
        (
            vec!["sweep", "--out", o, "--populations", "10,1"],
            &["--populations"],
        ),
        (
            vec!["sweep", "--out", o, "--selection-rates", "0"],
            &["--selection-rates"],
        ),
        (
            vec!["sweep", "--out", o, "--mutation-rates", "1.5"],
            &["--mutation-rates"],
        ),
        (
            vec!["sweep", "--out", o, "--shard", "4/3"],
            &["--shard", "K/N"],
        ),
        (
            vec![
                "sweep",
                "--out",
                o,
                "--budget",
                "native",
                "--native-budget",
                budget.to_str().unwrap(),
            ],
            &["bad-budget.csv: line 2: "],
        ),
        (
            vec![
                "sweep",
                "--out",
                o,
                "--budget",
                "native",
                "--populations",
                "10,40",
                "--native-budget",
                short.to_str().unwrap(),
            ],
            &["--native-budget", "population 40"],
        ),
        (
            vec!["sweep", "merge", not_a_sweep.to_str().unwrap(), "--out", o],
            &["not-a-sweep", "sweep.toml"],
        ),
    ];
    for (args, expected) in cases {
        let run = seadock(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        for e in expected {
            assert!(stderr.contains(e), "{args:?}: {stderr}");
        }
    }
    assert!(!out.exists(), "nothing was written");
}
