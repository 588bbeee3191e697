//! The MAVLink link against a stand-in ArduSub vehicle written with pymavlink
//! (tests/py/ardusub_vehicle.py), on loopback: seadock's heartbeat as an
//! onboard controller that claims nothing armed, MANUAL_CONTROL at the
//! control rate with values in ArduSub's ranges, neutral within one period of
//! the marker being hidden, and no command once the vehicle's heartbeat has
//! stopped for longer than the timeout; the vehicle's heartbeat, attitude and
//! battery read back; no arm command unless the link is asked to arm, then
//! one, and a disarm when it closes; ODOMETRY of Σ_H in Σ_M as pymavlink
//! decodes it.
//!
//! Needs `python3` with `pymavlink`; without them the test fails when
//! `SEADOCK_REQUIRE_PYTHON` is set (as `.ci/run` sets it) and otherwise skips
//! with a printed reason.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nalgebra::{UnitQuaternion, Vector3};
use seadock_core::geometry::MarkerPose;
use seadock_io::mavlink_link::{Commanded, Link, LinkConfig, ManualControl, ThrusterVolts};

const PERIOD: Duration = Duration::from_millis(100);

fn pymavlink_here() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("SEADOCK_REQUIRE_PYTHON").is_none(),
            "python3 cannot import pymavlink, and SEADOCK_REQUIRE_PYTHON is set"
        );
        eprintln!("skipped: python3 cannot import pymavlink (pip install pymavlink)");
    }
    ok
}

/// The stand-in vehicle listening on a free loopback port for `duration`
/// seconds, its heartbeat stopping at `heartbeat_until`: the process, its
/// output file, the port (once it is ready).
fn stand_in(
    dir: &std::path::Path,
    duration: f64,
    heartbeat_until: f64,
) -> (std::process::Child, std::path::PathBuf, u16) {
    let out = dir.join("seen.json");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/py/ardusub_vehicle.py"
    );
    let mut vehicle = Command::new("python3")
        .arg(script)
        .arg(format!("udpin:127.0.0.1:{port}"))
        .args(["--duration", &duration.to_string()])
        .args(["--heartbeat-until", &heartbeat_until.to_string()])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut ready = String::new();
    BufReader::new(vehicle.stdout.take().unwrap())
        .read_line(&mut ready)
        .unwrap();
    assert_eq!(ready.trim(), "ready");
    (vehicle, out, port)
}

/// What the stand-in recorded.
fn seen(out: &std::path::Path) -> Vec<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

/// The marker 600 mm ahead, 50 mm to port, 20 mm below Σ_H's origin, turned
/// 10° about z_H.
fn marker() -> MarkerPose {
    MarkerPose::from_parts(
        Vector3::new(600.0, -50.0, 20.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 10f64.to_radians()),
    )
}

#[test]
fn an_ardusub_vehicle_gets_heartbeats_commands_neutral_when_hidden_and_silence_when_lost() {
    if !pymavlink_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (duration, heartbeat_until) = (4.5, 3.0);
    let (mut vehicle, out, port) = stand_in(dir.path(), duration, heartbeat_until);
    let start = Instant::now();
    let mut config = LinkConfig::new(format!("udpout:127.0.0.1:{port}"));
    config.heartbeat_period = Duration::from_millis(200);
    config.vehicle_timeout = Duration::from_millis(600);
    let link = Link::open(config, Box::new(std::io::sink())).unwrap();
    let volts = ThrusterVolts {
        surge: 3.5,
        sway: 2.0,
        heave: 3.0,
        yaw: 2.5,
    };
    let commanded = ManualControl::from_volts(&volts);
    assert_eq!(
        commanded,
        ManualControl {
            x: -400,
            y: 200,
            z: 600,
            r: 0
        }
    );
    let mut results = Vec::new();
    let mut state_seen = None;
    let mut tick = start;
    while start.elapsed().as_secs_f64() < duration - 0.3 {
        let t = start.elapsed().as_secs_f64();
        // Visible, then hidden for a second (a stale pose: neutral), then
        // visible again while the vehicle's heartbeat stops at 3 s.
        let hidden = (1.5..2.5).contains(&t);
        // Never armed: the link was not asked to.
        assert!(!link.arm_if_asked().unwrap());
        let r = link
            .send_manual_control((!hidden).then_some(&volts))
            .unwrap();
        if !hidden && matches!(r, Commanded::Sent(_)) {
            link.send_odometry(&marker(), (t * 1e6) as u64).unwrap();
        }
        results.push((t, r));
        if (2.0..2.5).contains(&t) {
            state_seen = Some(link.vehicle());
        }
        tick += PERIOD;
        std::thread::sleep(tick.saturating_duration_since(Instant::now()));
    }
    drop(link);
    assert!(vehicle.wait().unwrap().success());
    let seen = seen(&out);
    // Without --arm, not one command that arms or disarms.
    assert!(
        !seen.iter().any(|m| m["type"] == "COMMAND_LONG"),
        "an arm command without --arm"
    );
    // ODOMETRY as pymavlink decodes it: Σ_H in Σ_M (the inverse of the
    // marker's pose), metres, FRD frames, velocities and covariance unknown.
    let odometry: Vec<_> = seen.iter().filter(|m| m["type"] == "ODOMETRY").collect();
    assert!(odometry.len() >= 12, "{} ODOMETRY", odometry.len());
    let f = &odometry[0]["fields"];
    assert_eq!(
        (f["frame_id"].as_u64(), f["child_frame_id"].as_u64()),
        (Some(20), Some(12))
    );
    let inverse = marker().inverse();
    let (p, q) = (inverse.translation_mm() / 1000.0, inverse.rotation());
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    for (k, want) in ["x", "y", "z"].iter().zip([p.x, p.y, p.z]) {
        assert!((num(&f[*k]) - want).abs() < 1e-6, "{k}: {f}");
    }
    for (got, want) in f["q"].as_array().unwrap().iter().zip([q.w, q.i, q.j, q.k]) {
        assert!((num(got) - want).abs() < 1e-6, "q: {f}");
    }
    assert!(
        f["vx"].is_null() && f["pose_covariance"][0].is_null(),
        "{f}"
    );
    // The vehicle as the link read it: ArduSub's MANUAL mode, disarmed,
    // attitude and battery.
    let state = state_seen.expect("the loop ran past 2 s");
    assert_eq!((state.mode, state.armed), (19, false));
    assert_eq!(state.attitude_rad.map(|a| a[2]), Some(1.5));
    assert_eq!(state.battery_mv, Some(15800));
    // seadock's heartbeat: an onboard controller of system 1, component 191,
    // no autopilot, nothing armed.
    let beats: Vec<_> = seen.iter().filter(|m| m["type"] == "HEARTBEAT").collect();
    assert!(beats.len() >= 15, "{} heartbeats", beats.len());
    for b in &beats {
        let f = &b["fields"];
        assert_eq!(f["src"], serde_json::json!([1, 191]));
        assert_eq!(f["type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER");
        assert_eq!(f["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
        assert_eq!(f["base_mode"].as_u64().unwrap() & 128, 0, "armed flag");
    }
    let controls: Vec<(f64, [i64; 4])> = seen
        .iter()
        .filter(|m| m["type"] == "MANUAL_CONTROL")
        .map(|m| {
            let f = &m["fields"];
            assert_eq!(f["target"], 1);
            let axis = |k: &str| f[k].as_i64().unwrap();
            (
                m["t"].as_f64().unwrap(),
                [axis("x"), axis("y"), axis("z"), axis("r")],
            )
        })
        .collect();
    for (_, [x, y, z, r]) in &controls {
        assert!([x, y, r].iter().all(|v| (-1000..=1000).contains(*v)) && (0..=1000).contains(z));
    }
    // The control rate: 10 Hz while visible in the first 1.5 s.
    let first: Vec<_> = controls.iter().filter(|(t, _)| *t < 1.5).collect();
    assert!(first.len() >= 12, "{} commands in 1.5 s", first.len());
    assert!(first.iter().all(|(_, a)| *a == [-400, 200, 600, 0]));
    // Neutral within one period of the marker being hidden.
    let last_moving = first.last().unwrap().0;
    let (t_neutral, _) = controls
        .iter()
        .find(|(t, a)| *t > last_moving && *a == [0, 0, 500, 0])
        .expect("a neutral command");
    assert!(
        t_neutral - last_moving <= PERIOD.as_secs_f64() * 1.5,
        "{t_neutral} vs {last_moving}"
    );
    // Commanding again once the marker is back, then nothing once the
    // vehicle's heartbeat has been missing for longer than the timeout.
    assert!(
        controls
            .iter()
            .any(|(t, a)| (2.6..3.0).contains(t) && a[0] == -400)
    );
    let cutoff = heartbeat_until + 0.6 + 2.0 * PERIOD.as_secs_f64();
    let late: Vec<_> = controls.iter().filter(|(t, _)| *t > cutoff).collect();
    assert!(
        late.is_empty(),
        "commands after the heartbeat stopped: {late:?}"
    );
    assert!(matches!(results.last(), Some((_, Commanded::Stopped))));
}

#[test]
fn with_arm_the_vehicle_is_armed_once_its_heartbeat_is_seen_and_disarmed_at_the_end() {
    if !pymavlink_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (mut vehicle, out, port) = stand_in(dir.path(), 2.5, 2.5);
    let start = Instant::now();
    let mut config = LinkConfig::new(format!("udpout:127.0.0.1:{port}"));
    config.heartbeat_period = Duration::from_millis(200);
    config.arm = true;
    let link = Link::open(config, Box::new(std::io::sink())).unwrap();
    let (mut armed_at, mut tick) = (None, start);
    while start.elapsed().as_secs_f64() < 2.0 {
        link.arm_if_asked().unwrap();
        link.send_manual_control(None).unwrap();
        if armed_at.is_none() && link.vehicle().armed {
            armed_at = Some(start.elapsed().as_secs_f64());
        }
        tick += PERIOD;
        std::thread::sleep(tick.saturating_duration_since(Instant::now()));
    }
    // The vehicle's heartbeat says armed within a second of its first one.
    assert!(armed_at.is_some_and(|t| t < 1.5), "armed at {armed_at:?}");
    drop(link);
    assert!(vehicle.wait().unwrap().success());
    let seen = seen(&out);
    let commands: Vec<_> = seen
        .iter()
        .filter(|m| m["type"] == "COMMAND_LONG")
        .map(|m| &m["fields"])
        .collect();
    // One arm (400 = MAV_CMD_COMPONENT_ARM_DISARM, param1 1) to the
    // vehicle's autopilot, never repeated once armed, and one disarm when
    // the link closed.
    assert_eq!(commands.len(), 2, "{commands:?}");
    for (c, param1) in commands.iter().zip([1.0, 0.0]) {
        assert_eq!(c["command"], 400);
        assert_eq!(
            (c["target_system"].as_u64(), c["target_component"].as_u64()),
            (Some(1), Some(1))
        );
        assert_eq!(c["param1"].as_f64(), Some(param1));
    }
}
