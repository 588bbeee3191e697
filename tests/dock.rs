//! The closed docking loop end to end through the renderer and RM-GA: a
//! short docking succeeds, a hidden marker never moves the thrusters, the
//! same seed gives the same telemetry; and `seadock dock`'s files.

use std::path::Path;
use std::process::Command;

use seadock_dock::sim::{DockConfig, StartPose, run_config};
use seadock_dock::strategy::Stage;
use seadock_dock::telemetry::{Collect, TelemetryFiles};
use seadock_sim::WaterConfig;

/// Clear water, a small swell, the vehicle already 700 mm out with the
/// marker in view: servo, docking ramp and insertion in about 15 s.
fn short_docking() -> DockConfig {
    let mut c = DockConfig {
        seed: 3,
        timeout_s: 30.0,
        ..DockConfig::default()
    };
    c.scenario.water = WaterConfig::Clear(Default::default());
    c.scenario.sea.waves.height_mm = 20.0;
    c.scenario.start = StartPose {
        distance_mm: 700.0,
        lateral_mm: 40.0,
        depth_mm: -30.0,
        heading_deg: 4.0,
    };
    c
}

#[test]
fn a_short_docking_through_the_renderer_succeeds() {
    let config = short_docking();
    let mut sink = Collect::default();
    let outcome = run_config(&config, &mut sink, &mut |_| {}).unwrap();
    assert!(outcome.docked, "{outcome:?}");
    assert_eq!(outcome.stage, Stage::Complete);
    assert!(outcome.failure.is_none());
    let error = outcome.insertion_error_mm.unwrap();
    assert!(error < config.geometry.clearance_mm(), "{error}");
    let stages: Vec<Stage> = outcome.stage_times_s.iter().map(|s| s.0).collect();
    assert_eq!(
        stages,
        [
            Stage::Approach,
            Stage::Servo,
            Stage::Docking,
            Stage::Complete
        ]
    );
    // RM-GA's pose, not the truth, drove the vehicle: it was detected and close.
    let servo: Vec<_> = sink.rows.iter().filter(|r| r.stage != "approach").collect();
    assert!(servo.iter().filter(|r| r.detected).count() * 10 >= servo.len() * 9);
    let worst = servo
        .iter()
        .filter(|r| r.detected)
        .map(|r| (r.est_y_mm - r.true_y_mm).abs())
        .fold(0.0, f64::max);
    assert!(worst < 30.0, "y error up to {worst} mm");
}

#[test]
fn a_hidden_marker_never_leaves_neutral_thrust() {
    let mut config = short_docking();
    config.show_marker = false;
    config.pilot = false;
    config.timeout_s = 3.0;
    let mut sink = Collect::default();
    let outcome = run_config(&config, &mut sink, &mut |_| {}).unwrap();
    assert!(!outcome.docked);
    assert_eq!(outcome.failure.map(|f| f.name()), Some("timeout"));
    assert_eq!(outcome.stage, Stage::Approach);
    assert!(sink.rows.len() >= 90);
    for r in &sink.rows {
        assert!(!r.detected, "{r:?}");
        assert_eq!([r.v_surge, r.v_sway, r.v_heave, r.v_yaw], [2.5; 4], "{r:?}");
        assert_eq!(
            r.thrust_surge_n.abs() + r.thrust_sway_n.abs() + r.thrust_heave_n.abs(),
            0.0
        );
    }
}

fn telemetry(config: &DockConfig, dir: &Path) -> (String, String) {
    let mut files = TelemetryFiles::create(dir).unwrap();
    run_config(config, &mut files, &mut |_| {}).unwrap();
    files.finish().unwrap();
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    (read("telemetry.csv"), read("genes.csv"))
}

#[test]
fn the_same_seed_gives_the_same_telemetry() {
    let mut config = short_docking();
    config.timeout_s = 1.5;
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let first = telemetry(&config, a.path());
    assert_eq!(first, telemetry(&config, b.path()));
    assert!(first.0.lines().count() > 40 && first.1.lines().count() > 40 * 40);
    config.seed += 1;
    assert_ne!(first.0, telemetry(&config, c.path()).0);
}

fn seadock(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn seadock_dock_writes_its_files_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = seadock(&[
        "dock",
        "--sensor",
        "oracle",
        "--water",
        "clear",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "telemetry.csv",
        "telemetry.jsonl",
        "genes.csv",
        "report.md",
        "summary.json",
    ]
    .into_iter()
    .chain(seadock_dock::report::FIGURES)
    {
        assert!(out.join(f).is_file(), "{f}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["docked"].is_boolean() && summary["time_s"].is_f64());
    assert!(
        ["approach", "servo", "docking", "complete"].contains(&summary["stage"].as_str().unwrap())
    );
    assert!(summary["failure"].is_null() || summary["failure"].is_string());
    let jsonl = std::fs::read_to_string(out.join("telemetry.jsonl")).unwrap();
    let csv_rows = std::fs::read_to_string(out.join("telemetry.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(jsonl.lines().count() + 1, csv_rows);

    let campaign = dir.path().join("campaign");
    let c = campaign.to_str().unwrap();
    let o = seadock(&[
        "dock", "--runs", "4", "--sensor", "oracle", "--out", c, "--shard", "1/2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = seadock(&["dock", "--runs", "4", "--sensor", "oracle", "--out", c]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(campaign.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["runs"], 4);
    let docked = summary["docked"].as_u64().unwrap();
    assert_eq!(
        summary["success_rate"].as_f64().unwrap(),
        docked as f64 / 4.0
    );
    let rows = std::fs::read_to_string(campaign.join("runs.csv")).unwrap();
    assert_eq!(rows.lines().count(), 5);
}

#[test]
fn bad_dock_flags_are_one_line_and_exit_2() {
    for (args, flag) in [
        (&["dock", "--image-scale", "0"][..], "--image-scale"),
        (&["dock", "--generations", "0"][..], "--generations"),
        (&["dock", "--water", "murky"][..], "--water"),
        (&["dock", "--runs", "0"][..], "--runs"),
    ] {
        let o = seadock(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(flag), "{err}");
    }
}
