//! `seadock dock --mavlink` against `seadock sim-vehicle`, two processes on
//! loopback, as on a vehicle: the simulated vehicle streams its rendered
//! cameras as live MPEG-TS H.264 over UDP and answers MAVLink as ArduSub;
//! the docking loop decodes the stream, estimates, and commands
//! MANUAL_CONTROL. The vehicle's own log (its true state) says whether the
//! rod went into the hole.
//!
//! And `seadock dock --mavlink` against a stand-in ArduSub vehicle written
//! with pymavlink (tests/py/ardusub_vehicle.py), fed a rendered video in
//! real time: seadock's heartbeat claims nothing armed, MANUAL_CONTROL comes
//! once per frame at 30 Hz in ArduSub's ranges, neutral from the first frame
//! without the marker, and none once the vehicle's heartbeat has stopped.
//!
//! These tests need the `ffmpeg` program. Without it they fail when
//! `SEADOCK_REQUIRE_FFMPEG` is set (as `.ci/run` sets it) and otherwise skip
//! with a printed reason.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{encode_side_by_side, ffmpeg, ffmpeg_here, free_port, python_with};

/// The two tests share two cores: one pair of processes at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A simulated vehicle writing to `out`, with `extra` flags: the process,
/// its MAVLink and video ports, once its rig file is written.
fn sim_vehicle(out: &Path, extra: &[&str]) -> (Child, u16, u16) {
    let (mavlink, video) = (free_port(), free_port());
    let child = Command::new(env!("CARGO_BIN_EXE_seadock"))
        .arg("sim-vehicle")
        .args(["--mavlink", &format!("udpin:127.0.0.1:{mavlink}")])
        .args(["--video", &format!("udp://127.0.0.1:{video}")])
        .arg("--out")
        .arg(out)
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rig = out.join("rig.toml");
    let start = Instant::now();
    while !rig.is_file() {
        assert!(start.elapsed() < Duration::from_secs(10), "no {rig:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    (child, mavlink, video)
}

/// `seadock dock` live against the vehicle on `mavlink`/`video`.
fn dock(dir: &Path, mavlink: u16, video: u16, rig: &Path, extra: &[&str]) -> Child {
    // The stream ends 2 s after its last packet (FFmpeg's read timeout).
    let url = format!("udp://127.0.0.1:{video}?timeout=2000000&overrun_nonfatal=1");
    Command::new(env!("CARGO_BIN_EXE_seadock"))
        .arg("dock")
        .args(["--mavlink", &format!("udpout:127.0.0.1:{mavlink}")])
        .args([
            "--stereo",
            &url,
            "--layout",
            "sbs",
            "--stream-clock",
            "sender",
        ])
        .arg("--calib")
        .arg(rig)
        .arg("--out")
        .arg(dir)
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `child` at most `limit`, killing it (and failing) beyond.
fn finish(mut child: Child, limit: Duration, what: &str) -> String {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what} still running after {limit:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{what}: {stderr}");
    stderr
}

/// The vehicle's log: its per-frame rows and its last line.
fn vehicle_log(out: &Path) -> (Vec<serde_json::Value>, serde_json::Value) {
    let text = std::fs::read_to_string(out.join("state.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let end = lines.last().cloned().expect("a log");
    assert_eq!(end["event"], "end", "{end}");
    let rows = lines
        .into_iter()
        .filter(|l| l.get("armed").is_some())
        .collect();
    (rows, end)
}

fn temp() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let (sv, dk) = (dir.path().join("vehicle"), dir.path().join("dock"));
    (dir, sv, dk)
}

#[test]
fn dock_over_mavlink_docks_the_simulated_vehicle_across_processes() {
    if !ffmpeg_here() {
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (dir, sv, dk) = temp();
    // 1 m out, off the docking line, turned, in small waves and a current.
    let (vehicle, mavlink, video) = sim_vehicle(
        &sv,
        &[
            "--start-lateral-mm",
            "50",
            "--start-depth-mm",
            "30",
            "--start-heading-deg",
            "4",
            "--wave-height-mm",
            "30",
            "--current-mm-s",
            "20",
            "--duration-s",
            "60",
        ],
    );
    let latency = dir.path().join("latency.csv");
    let lat = latency.display().to_string();
    let docking = dock(
        &dk,
        mavlink,
        video,
        &sv.join("rig.toml"),
        &[
            "--arm",
            "--odometry",
            "--latency",
            &lat,
            "--timeout-s",
            "55",
        ],
    );
    let dock_err = finish(docking, Duration::from_secs(70), "dock");
    let vehicle_err = finish(vehicle, Duration::from_secs(70), "sim-vehicle");
    let (rows, end) = vehicle_log(&sv);
    // The vehicle's own account: the rod entered the hole within the
    // clearance, within a minute of wall time; armed once, disarmed once.
    assert_eq!(end["docked"], true, "{end}\n{dock_err}\n{vehicle_err}");
    assert!(end["contact_t_s"].as_f64().unwrap() <= 60.0, "{end}");
    assert!(end["insertion_error_mm"].as_f64().unwrap() <= 60.0, "{end}");
    assert_eq!(
        (
            end["arm_commands"].as_u64(),
            end["disarm_commands"].as_u64()
        ),
        (Some(1), Some(1)),
        "{end}"
    );
    // Disarmed, the thrusters gave nothing whatever came.
    let before: Vec<_> = rows.iter().take_while(|r| r["armed"] == false).collect();
    assert!(
        before
            .iter()
            .all(|r| r["commanded"] == false
                && r["volts"] == serde_json::json!([2.5, 2.5, 2.5, 2.5]))
    );
    assert!(rows.iter().any(|r| r["commanded"] == true));
    // The docking loop's account agrees, and says so on one line.
    assert!(dock_err.contains("seadock: dock: docked at"), "{dock_err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dk.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["docked"], true);
    // The fields a simulated docking's summary has, as the contract names them.
    assert_eq!(summary["stage"], "complete");
    assert!(summary["time_s"].as_f64().unwrap() > 0.0 && summary["failure"].is_null());
    assert!(dk.join("telemetry.csv").is_file() && dk.join("genes.csv").is_file());
    // Every frame's capture time is the sender's: the whole latency from
    // the rendering to the command is measured, and it stays bounded.
    let csv = std::fs::read_to_string(&latency).unwrap();
    let mut totals: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let cols: Vec<&str> = l.split(',').collect();
            assert!(!cols[2].is_empty() && !cols[4].is_empty(), "{l}");
            cols[5].parse().unwrap()
        })
        .collect();
    assert!(totals.len() > 100, "{} frames", totals.len());
    totals.sort_by(f64::total_cmp);
    let p99 = totals[(totals.len() * 99).div_ceil(100) - 1];
    assert!(p99 < 500.0, "capture → command p99 {p99} ms");
    assert!(totals[0] > 0.0);
}

#[test]
fn without_arm_the_simulated_vehicle_is_commanded_but_never_armed_and_never_moves() {
    if !ffmpeg_here() {
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (_dir, sv, dk) = temp();
    let (vehicle, mavlink, video) = sim_vehicle(&sv, &["--duration-s", "7"]);
    let docking = dock(
        &dk,
        mavlink,
        video,
        &sv.join("rig.toml"),
        &["--timeout-s", "3"],
    );
    let dock_err = finish(docking, Duration::from_secs(20), "dock");
    finish(vehicle, Duration::from_secs(20), "sim-vehicle");
    let (rows, end) = vehicle_log(&sv);
    assert_eq!(
        (end["arm_commands"].as_u64(), end["docked"].as_bool()),
        (Some(0), Some(false)),
        "{end}"
    );
    assert!(
        rows.iter()
            .all(|r| r["armed"] == false && r["commanded"] == false),
        "armed or thrusting"
    );
    // Its surge and sway never changed (only its slight buoyancy lifts it).
    let x = |r: &serde_json::Value, k: usize| r["position_mm"][k].as_f64().unwrap();
    assert!(
        rows.iter()
            .all(|r| (x(r, 0) - x(&rows[0], 0)).abs() < 0.5
                && (x(r, 1) - x(&rows[0], 1)).abs() < 0.5)
    );
    // Yet the docking loop did servo and command it.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dk.join("summary.json")).unwrap()).unwrap();
    assert!(
        summary["commanded"].as_u64().unwrap() > 30,
        "{summary}\n{dock_err}"
    );
    assert_eq!(summary["end"], "timeout", "{summary}");
}

#[test]
fn a_live_docking_names_what_it_lacks_or_refuses_on_one_line() {
    let seadock = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_seadock"))
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
        assert_eq!(err.lines().count(), 1, "{err}");
        err
    };
    let link = ["dock", "--mavlink", "udpout:127.0.0.1:9"];
    assert!(seadock(&link).starts_with("seadock: --stereo: a live docking needs"));
    let stream = ["--stereo", "udp://127.0.0.1:9", "--layout", "sbs"];
    let mcap = seadock(&[&link[..], &stream, &["--mcap", "run.mcap"]].concat());
    assert!(
        mcap.starts_with("seadock: --mcap: not with a live docking"),
        "{mcap}"
    );
    // Arming needs a link; a simulated vehicle needs a UDP stream.
    assert!(seadock(&["dock", "--arm"]).contains("--mavlink"));
    let vehicle = seadock(&[
        "sim-vehicle",
        "--mavlink",
        "udpin:127.0.0.1:9",
        "--video",
        "x.ts",
    ]);
    assert!(vehicle.starts_with("seadock: --video:"), "{vehicle}");
}

#[test]
fn an_ardusub_stand_in_gets_the_docks_commands_at_the_frame_rate_neutral_when_hidden_none_when_lost()
 {
    if !ffmpeg_here() || !python_with("pymavlink") {
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    // The rendered approach, 40 frames with the marker and 30 without it,
    // as one side-by-side H.264 video (no B-frames, as a vehicle sends).
    let s = |p: PathBuf| p.display().to_string();
    for (name, extra) in [("seen", None), ("hidden", Some("--no-marker"))] {
        let mut args = vec!["render", "--frames", "70", "--seed", "3", "--out"];
        let out = s(d(name));
        args.push(&out);
        args.extend(extra);
        let status = Command::new(env!("CARGO_BIN_EXE_seadock"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
    }
    for side in ["left", "right"] {
        std::fs::create_dir_all(d("seq").join(side)).unwrap();
        for k in 0..70 {
            let from = if k < 40 { "seen" } else { "hidden" };
            let name = format!("{k:06}.png");
            std::fs::copy(
                d(from).join(side).join(&name),
                d("seq").join(side).join(&name),
            )
            .unwrap();
        }
    }
    let sbs = s(d("sbs.mp4"));
    let (lp, rp) = (s(d("seq/left/%06d.png")), s(d("seq/right/%06d.png")));
    encode_side_by_side(&lp, &rp, &sbs);
    // The stand-in vehicle: its heartbeat for 3.5 s of its clock, then none.
    let (mavlink, video) = (free_port(), free_port());
    let seen_path = d("seen.json");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/ardusub_vehicle.py");
    let mut vehicle = Command::new("python3")
        .arg(script)
        .arg(format!("udpin:127.0.0.1:{mavlink}"))
        .args(["--duration", "7.5", "--heartbeat-until", "3.5", "--out"])
        .arg(&seen_path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut ready = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(vehicle.stdout.take().unwrap()),
        &mut ready,
    )
    .unwrap();
    assert_eq!(ready.trim(), "ready");
    let url = format!("udp://127.0.0.1:{video}?timeout=1500000&overrun_nonfatal=1");
    let dock = Command::new(env!("CARGO_BIN_EXE_seadock"))
        .args(["dock", "--mavlink", &format!("udpout:127.0.0.1:{mavlink}")])
        .args([
            "--stereo",
            &url,
            "--layout",
            "sbs",
            "--vehicle-timeout-s",
            "1",
        ])
        .arg("--calib")
        .arg(d("seen/rig.toml"))
        .arg("--out")
        .arg(d("dock"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    // Twice the 70 frames in real time (4.7 s): seen, hidden, seen, hidden.
    ffmpeg(&[
        "-re",
        "-stream_loop",
        "1",
        "-i",
        &sbs,
        "-c",
        "copy",
        "-f",
        "mpegts",
        &format!("udp://127.0.0.1:{video}?pkt_size=1316"),
    ]);
    let stderr = finish(dock, Duration::from_secs(20), "dock");
    assert!(vehicle.wait().unwrap().success());
    let seen: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&seen_path).unwrap()).unwrap();
    let of = |kind: &str| -> Vec<&serde_json::Value> {
        seen.iter().filter(|m| m["type"] == kind).collect()
    };
    // seadock's heartbeat: an onboard controller, no autopilot, nothing
    // armed, about once a second.
    let beats = of("HEARTBEAT");
    assert!(beats.len() >= 4, "{} heartbeats", beats.len());
    for b in &beats {
        let f = &b["fields"];
        assert_eq!(
            (f["type"].as_u64(), f["autopilot"].as_u64()),
            (Some(18), Some(8)),
            "{f}"
        );
        assert_eq!(
            f["base_mode"].as_u64().unwrap() & 128,
            0,
            "claims armed: {f}"
        );
    }
    // MANUAL_CONTROL: one per frame while the vehicle's heartbeat is fresh,
    // in ArduSub's ranges, at the frames' rate.
    let commands = of("MANUAL_CONTROL");
    assert!(
        commands.len() >= 40,
        "{} commands; {stderr}",
        commands.len()
    );
    let value = |m: &serde_json::Value, k: &str| m["fields"][k].as_i64().unwrap();
    for m in &commands {
        for k in ["x", "y", "r"] {
            assert!((-1000..=1000).contains(&value(m, k)), "{m}");
        }
        assert!((0..=1000).contains(&value(m, "z")), "{m}");
    }
    let times: Vec<f64> = commands.iter().map(|m| m["t"].as_f64().unwrap()).collect();
    let mut gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    assert!(
        (0.020..=0.050).contains(&median),
        "median interval {median:.3} s"
    );
    // Nothing once the heartbeat has been gone for the 1 s timeout (and a
    // frame's slack), though the stream went on.
    let last = times.last().unwrap();
    assert!(*last < 3.5 + 1.0 + 0.3, "a command at {last:.2} s");
    // The n-th command is the n-th frame's (loopback keeps them in order):
    // with the dock's telemetry, servo commands while the marker is seen,
    // neutral from the first frame it is hidden.
    let telemetry = std::fs::read_to_string(d("dock/telemetry.csv")).unwrap();
    let mut rows = telemetry.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (detected, surge) = (col("detected"), col("v_surge"));
    let rows: Vec<Vec<&str>> = rows.map(|r| r.split(',').collect()).collect();
    let neutral = |m: &serde_json::Value| {
        [value(m, "x"), value(m, "y"), value(m, "z"), value(m, "r")] == [0, 0, 500, 0]
    };
    let hidden_at = rows
        .iter()
        .zip(rows.iter().skip(1))
        .position(|(a, b)| a[detected] == "true" && b[detected] == "false")
        .map(|k| k + 1)
        .unwrap_or_else(|| panic!("the marker never hid: {telemetry}"));
    assert!(
        hidden_at < commands.len(),
        "hidden at frame {hidden_at}, {} commands",
        commands.len()
    );
    assert!(
        commands[..hidden_at].iter().any(|m| !neutral(m)),
        "servo commands while the marker is seen"
    );
    eprintln!(
        "{} commands, median interval {median:.3} s, the last at {last:.2} s; hidden at frame {hidden_at}",
        commands.len()
    );
    assert!(
        neutral(commands[hidden_at]),
        "frame {hidden_at}: {}",
        commands[hidden_at]
    );
    assert_eq!(rows[hidden_at][surge], "2.5", "the telemetry agrees");
}
