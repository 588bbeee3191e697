//! Fuzzed parsers, as bounded property tests: every reader of outside input
//! (OpenCV FileStorage YAML, ROS camera_info, the rig and marker TOML,
//! PNG/JPEG images, the sweep's CSV files read by `--resume` and `merge`,
//! the MAVLink frames the vehicle sends the link)
//! is fed seeded mutations of a corpus of real files (`tests/fuzz-corpus/`)
//! and must return a `Result`, never panic, with every error on one line.
//!
//! Each parser gets `SEADOCK_FUZZ_CASES` inputs (default 20000, a second or
//! two in CI); `SEADOCK_FUZZ_SEED` moves the whole run to another stream.
//! A crashing input is written to `target/fuzz-crashes/` and named in the
//! failure.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use seadock_core::camera::parse_calibration;
use seadock_core::marker::MarkerModel;
use seadock_core::vision::decode_image;

/// Inputs per parser unless `SEADOCK_FUZZ_CASES` says otherwise.
const DEFAULT_CASES: u64 = 20_000;

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

/// The seed files of one parser: `files` of `tests/fuzz-corpus/kind`, or
/// all of them.
fn corpus(kind: &str, files: &[&str]) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz-corpus")
        .join(kind);
    let mut paths: Vec<PathBuf> = if files.is_empty() {
        std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect()
    } else {
        files.iter().map(|f| dir.join(f)).collect()
    };
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, bytes)
        })
        .collect()
}

/// The text of one seed file.
fn seed_text(kind: &str, file: &str) -> String {
    String::from_utf8(corpus(kind, &[file]).remove(0).1).unwrap()
}

/// Tokens that parsers of these formats treat specially.
const TOKENS: &[&[u8]] = &[
    b"nan",
    b"inf",
    b"-inf",
    b"-1",
    b"0",
    b"-0",
    b"1e308",
    b"1e-320",
    b"99999999999999999999",
    b"4294967296",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b":",
    b"=",
    b"\n",
    b"\r\n",
    b"\"",
    b"'",
    b"#",
    b"---",
    b"%YAML:1.0",
    b"!!opencv-matrix",
    b"rows: 3",
    b"cols: 4",
    b"data: [",
    b"[left]",
    b"[[ball]]",
    b"true",
    b"\x00",
    b"\xff",
    b"\xff\xd9",
    b"\xff\xda",
    b"IDAT",
    b"IEND",
    b";",
];

/// Seeded mutations of a corpus: bit flips, byte changes, insertions,
/// deletions, duplicated and spliced ranges, format tokens, truncation.
struct Mutator {
    rng: Pcg64Mcg,
}

impl Mutator {
    fn mutate(&mut self, seeds: &[&[u8]]) -> Vec<u8> {
        let rng = &mut self.rng;
        let mut data = seeds[rng.random_range(0..seeds.len())].to_vec();
        // Mostly one change, sometimes a few: most inputs stay close
        // enough to their seed to reach past the first syntax check.
        let changes = 1 + (0..5).take_while(|_| rng.random_bool(0.5)).count();
        for _ in 0..changes {
            let len = data.len();
            let at = if len == 0 {
                0
            } else {
                rng.random_range(0..=len)
            };
            match rng.random_range(0..8) {
                0 if len > 0 => {
                    let i = at.min(len - 1);
                    data[i] ^= 1 << rng.random_range(0..8);
                }
                1 if len > 0 => {
                    let i = at.min(len - 1);
                    data[i] = rng.random();
                }
                2 => {
                    let n = rng.random_range(1..=8);
                    let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                    data.splice(at..at, bytes);
                }
                3 if len > 0 => {
                    let end = (at + rng.random_range(1..=32)).min(len);
                    data.drain(at.min(end)..end);
                }
                4 if len > 0 => {
                    let from = rng.random_range(0..len);
                    let end = (from + rng.random_range(1..=64)).min(len);
                    let chunk = data[from..end].to_vec();
                    data.splice(at..at, chunk);
                }
                5 => {
                    let other = seeds[rng.random_range(0..seeds.len())];
                    let from = rng.random_range(0..=other.len());
                    data.truncate(at);
                    data.extend_from_slice(&other[from..]);
                }
                6 => {
                    let token = TOKENS[rng.random_range(0..TOKENS.len())];
                    if rng.random_bool(0.5) || len == 0 {
                        data.splice(at..at, token.iter().copied());
                    } else {
                        let end = (at + token.len()).min(len);
                        data.splice(at.min(end)..end, token.iter().copied());
                    }
                }
                _ => data.truncate(at),
            }
        }
        data
    }
}

/// Feeds `parse` the seeds themselves (which must succeed), then `cases`
/// mutations of them; `parse` returns its error's text, if any.
fn fuzz(name: &str, seeds: Vec<(PathBuf, Vec<u8>)>, parse: impl Fn(&[u8]) -> Result<(), String>) {
    let cases = env_u64("SEADOCK_FUZZ_CASES", DEFAULT_CASES);
    let seed = env_u64("SEADOCK_FUZZ_SEED", 0);
    for (path, bytes) in &seeds {
        if let Err(e) = parse(bytes) {
            panic!("{name}: the seed {} does not parse: {e}", path.display());
        }
    }
    let seeds: Vec<&[u8]> = seeds.iter().map(|(_, b)| b.as_slice()).collect();
    // One stream per parser, so that adding a parser changes no other's inputs.
    let stream = name
        .bytes()
        .fold(seed, |h, b| h.wrapping_mul(31).wrapping_add(b as u64));
    let mut mutator = Mutator {
        rng: Pcg64Mcg::seed_from_u64(stream),
    };
    let (mut errors, mut ok) = (0u64, 0u64);
    for case in 0..cases {
        let input = mutator.mutate(&seeds);
        match catch_unwind(AssertUnwindSafe(|| parse(&input))) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(message)) => {
                errors += 1;
                if message.contains('\n') {
                    panic!("{name}: case {case}: an error of more than one line: {message:?}");
                }
            }
            Err(_) => {
                let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
                std::fs::create_dir_all(&dir).unwrap();
                let file = dir.join(format!("{name}-{seed}-{case}.bin"));
                std::fs::write(&file, &input).unwrap();
                panic!("{name}: case {case} panicked; input in {}", file.display());
            }
        }
    }
    eprintln!("{name}: {cases} inputs, {ok} accepted, {errors} refused, no panic");
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn opencv_yaml() {
    let seeds = corpus("opencv", &["stereo.yml", "rodrigues.yml"]);
    fuzz("opencv", seeds, |b| {
        parse_calibration(&[(Path::new("stereo.yml"), &text(b))])
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn opencv_yaml_in_two_files() {
    // The extrinsics mutated, beside the intrinsics as they are.
    let intrinsics = seed_text("opencv", "intrinsics.yml");
    fuzz(
        "opencv-two-files",
        corpus("opencv", &["extrinsics.yml"]),
        |b| {
            let extrinsics = text(b);
            let files = [
                (Path::new("intrinsics.yml"), intrinsics.as_str()),
                (Path::new("extrinsics.yml"), extrinsics.as_str()),
            ];
            parse_calibration(&files)
                .map(drop)
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn ros_camera_info() {
    // Each camera's file mutated in turn, beside the other as it is.
    let left = seed_text("ros", "left.yaml");
    let right = seed_text("ros", "right.yaml");
    let pair = |l: &str, r: &str| {
        parse_calibration(&[(Path::new("left.yaml"), l), (Path::new("right.yaml"), r)])
            .map(drop)
            .map_err(|e| e.to_string())
    };
    fuzz("ros-right", corpus("ros", &["right.yaml"]), |b| {
        pair(&left, &text(b))
    });
    fuzz("ros-left", corpus("ros", &["left.yaml"]), |b| {
        pair(&text(b), &right)
    });
}

#[test]
fn rig_toml() {
    fuzz("rig", corpus("rig", &[]), |b| {
        parse_calibration(&[(Path::new("rig.toml"), &text(b))])
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn marker_toml() {
    fuzz("marker", corpus("marker", &[]), |b| {
        MarkerModel::from_toml(Path::new("marker.toml"), &text(b))
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn png_and_jpeg_images() {
    // Decoded as a camera of the seeds' size would: the size is checked on
    // the header before any pixel is decoded.
    fuzz("image", corpus("image", &[]), |b| {
        decode_image(b, Path::new("frame.png"), Some((32, 24)))
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn sweep_csv_files() {
    // Each file of a sweep directory, read as --resume and as merge read
    // them (alternately), the budget as --native-budget reads it.
    use seadock_lab::sweep::{parse_budget, parse_timings, parse_trials};
    let finished = std::cell::Cell::new(false);
    let flip = || {
        finished.set(!finished.get());
        finished.get()
    };
    let path = Path::new("trials.csv");
    fuzz("sweep-trials", corpus("sweep", &["trials.csv"]), |b| {
        parse_trials(path, b, flip())
            .map(drop)
            .map_err(|e| e.to_string())
    });
    let path = Path::new("timings.csv");
    fuzz("sweep-timings", corpus("sweep", &["timings.csv"]), |b| {
        parse_timings(path, b, flip())
            .map(drop)
            .map_err(|e| e.to_string())
    });
    let path = Path::new("budget.csv");
    fuzz("sweep-budget", corpus("sweep", &["budget.csv"]), |b| {
        parse_budget(path, b).map(drop).map_err(|e| e.to_string())
    });
}

/// What a vehicle sends the link, frame by frame: the seed
/// `tests/fuzz-corpus/mavlink/vehicle.bin` (`SEADOCK_BLESS=1` rewrites it).
/// An ArduSub heartbeat (armed, mode 19), its attitude and battery, a ground
/// station's heartbeat (mode 4, to be ignored), seadock's own heartbeat
/// echoed back (to be ignored), a MAVLink 1 frame and a frame with a broken
/// checksum, with line noise between frames.
fn vehicle_stream() -> Vec<u8> {
    use mavlink::ardupilotmega::{
        ATTITUDE_DATA, HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
        SYS_STATUS_DATA,
    };
    use mavlink::{MavHeader, write_v1_msg, write_v2_msg};
    let header = |system_id, component_id, sequence| MavHeader {
        system_id,
        component_id,
        sequence,
    };
    let heartbeat = |mavtype, autopilot, base_mode, custom_mode| {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype,
            autopilot,
            base_mode,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    };
    let vehicle = heartbeat(
        MavType::MAV_TYPE_SUBMARINE,
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        19,
    );
    let gcs = heartbeat(
        MavType::MAV_TYPE_GCS,
        MavAutopilot::MAV_AUTOPILOT_INVALID,
        MavModeFlag::empty(),
        4,
    );
    let attitude = MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: 123_456,
        roll: 0.05,
        pitch: -0.1,
        yaw: 1.5,
        rollspeed: 0.0,
        pitchspeed: 0.0,
        yawspeed: 0.01,
    });
    let battery = MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        voltage_battery: 15_800,
        ..Default::default()
    });
    let mut out = Vec::new();
    write_v2_msg(&mut out, header(1, 1, 0), &vehicle).unwrap();
    out.extend_from_slice(b"\x00\xfd\x55 noise");
    write_v2_msg(&mut out, header(1, 1, 1), &attitude).unwrap();
    write_v2_msg(&mut out, header(1, 1, 2), &battery).unwrap();
    write_v2_msg(&mut out, header(255, 190, 0), &gcs).unwrap();
    write_v2_msg(
        &mut out,
        header(1, 191, 7),
        &seadock_io::mavlink_link::heartbeat(),
    )
    .unwrap();
    write_v1_msg(&mut out, header(1, 1, 3), &vehicle).unwrap();
    let mut broken = Vec::new();
    write_v2_msg(&mut broken, header(1, 1, 4), &gcs).unwrap();
    let last = broken.len() - 1;
    broken[last] ^= 0xff;
    out.extend_from_slice(&broken);
    out
}

/// The vehicle's state after the link's reader has taken in every frame of
/// `bytes`, parsed as the link's MAVLink 2 connection parses them.
fn read_vehicle(bytes: &[u8]) -> seadock_io::mavlink_link::VehicleState {
    use mavlink::ardupilotmega::MavMessage;
    use mavlink::error::MessageReadError;
    use mavlink::{MavlinkVersion, peek_reader::PeekReader, read_versioned_msg};
    let mut reader = PeekReader::new(bytes);
    let mut vehicle = seadock_io::mavlink_link::VehicleState::default();
    let now = std::time::Instant::now();
    loop {
        match read_versioned_msg::<MavMessage, _>(&mut reader, MavlinkVersion::V2) {
            Ok((header, message)) => vehicle.observe((1, 191), &header, &message, now),
            Err(MessageReadError::Io(_)) => return vehicle,
            Err(_) => {}
        }
    }
}

#[test]
fn mavlink_vehicle_stream() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-corpus/mavlink/vehicle.bin");
    if std::env::var_os("SEADOCK_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, vehicle_stream()).unwrap();
    }
    let seeds = corpus("mavlink", &["vehicle.bin"]);
    assert_eq!(seeds[0].1, vehicle_stream(), "{} is stale", path.display());
    // The seed itself: the vehicle's heartbeat, attitude and battery taken
    // in; the ground station's heartbeat and seadock's own echo ignored.
    let v = read_vehicle(&seeds[0].1);
    assert!(v.last_heartbeat.is_some() && v.armed);
    assert_eq!(v.mode, 19);
    assert_eq!(v.attitude_rad, Some([0.05, -0.1, 1.5]));
    assert_eq!(v.battery_mv, Some(15_800));
    fuzz("mavlink", seeds, |b| {
        read_vehicle(b);
        Ok(())
    });
}
