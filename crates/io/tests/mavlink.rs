//! The MAVLink link against a stand-in ArduSub vehicle written with pymavlink
//! (tests/py/ardusub_vehicle.py), on loopback: seadock's heartbeat as an
//! onboard controller that claims nothing armed, MANUAL_CONTROL at the
//! control rate with values in ArduSub's ranges, neutral within one period of
//! the marker being hidden, and no command once the vehicle's heartbeat has
//! stopped for longer than the timeout; the vehicle's heartbeat, attitude and
//! battery read back.
//!
//! Needs `python3` with `pymavlink`; without them the test fails when
//! `SEADOCK_REQUIRE_PYTHON` is set (as `.ci/run` sets it) and otherwise skips
//! with a printed reason.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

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

#[test]
fn an_ardusub_vehicle_gets_heartbeats_commands_neutral_when_hidden_and_silence_when_lost() {
    if !pymavlink_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seen.json");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/py/ardusub_vehicle.py"
    );
    let (duration, heartbeat_until) = (4.5, 3.0);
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
        let r = link
            .send_manual_control((!hidden).then_some(&volts))
            .unwrap();
        results.push((t, r));
        if (2.0..2.5).contains(&t) {
            state_seen = Some(link.vehicle());
        }
        tick += PERIOD;
        std::thread::sleep(tick.saturating_duration_since(Instant::now()));
    }
    drop(link);
    assert!(vehicle.wait().unwrap().success());
    let seen: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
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
