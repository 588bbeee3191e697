//! `seadock sim-vehicle`: a simulated ArduSub vehicle in real time, to dock
//! with `seadock dock --mavlink` across processes without hardware.

use std::path::PathBuf;

use clap::Args;
use seadock_core::Error;
use seadock_core::camera::rig_to_toml;
use seadock_dock::DockError;
use seadock_dock::sim::StartPose;
use seadock_dock::sim_vehicle::{MavlinkVehicle, SimVehicleConfig, run_vehicle};
use seadock_io::ffmpeg::Encoder;
use seadock_io::mavlink_vehicle::VehicleEndpoint;
use seadock_sim::WaterConfig;

use super::args::positive;
use super::dock::stop_flag;
use super::errors::{CliError, Result};

/// Runs a simulated BlueROV2 in real time (the dock simulation's dynamics,
/// thrusters and sea) that answers on MAVLink as an ArduSub vehicle
/// (HEARTBEAT as a submarine, armed only by an arm command, ATTITUDE,
/// SYS_STATUS; MANUAL_CONTROL drives its thrusters, neutral after 1 s
/// without one) and streams its two cameras side by side as live MPEG-TS
/// H.264. Writes DIR/rig.toml (the cameras, for dock --calib) and
/// DIR/state.jsonl (its true state per frame, the contact, the outcome).
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SimVehicleArgs {
    /// The vehicle's MAVLink link (udpin:127.0.0.1:14550: listen there, as
    /// a BlueROV2's autopilot does)
    #[arg(long, value_name = "URL")]
    pub mavlink: String,

    /// Where the stereo stream goes: udp://HOST:PORT (MPEG-TS)
    #[arg(long, value_name = "URL")]
    pub video: String,

    /// Output directory (rig.toml, state.jsonl)
    #[arg(long, default_value = "sim-vehicle", value_name = "DIR")]
    pub out: PathBuf,

    /// Water: clear, a Jerlov type (1C, 3C, ...) or a turbidity (10ftu)
    #[arg(long, default_value = "clear", value_name = "W")]
    pub water: WaterConfig,

    /// Divide the paper's 640x480 images by this (2: 320x240 per camera)
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub image_scale: u32,

    /// Frames per second streamed
    #[arg(long, default_value_t = 30.0, value_parser = positive, allow_hyphen_values = true)]
    pub fps: f64,

    /// Wave height, mm
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pub wave_height_mm: f64,

    /// Wave period, s
    #[arg(long, default_value_t = 2.5, value_parser = positive, allow_hyphen_values = true, value_name = "S")]
    pub wave_period_s: f64,

    /// Current, mm/s
    #[arg(long, default_value_t = 0.0, value_name = "MM_S")]
    pub current_mm_s: f64,

    /// Start: distance in front of the marker, mm
    #[arg(long, default_value_t = 1000.0, value_name = "MM")]
    pub start_distance_mm: f64,

    /// Start: offset to the marker's starboard, mm
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pub start_lateral_mm: f64,

    /// Start: depth below the marker, mm
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pub start_depth_mm: f64,

    /// Start: heading from the docking axis, degrees
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    pub start_heading_deg: f64,

    /// Wall seconds before the vehicle stops
    #[arg(long, default_value_t = 120.0, value_parser = positive, allow_hyphen_values = true, value_name = "S")]
    pub duration_s: f64,

    /// Wall seconds it runs on after the rod entered the hole (or struck),
    /// unless it is disarmed sooner
    #[arg(long, default_value_t = 3.0, value_name = "S")]
    pub linger_s: f64,

    /// Seed of the cameras' noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The flag that sets each configuration field.
const FIELDS: &[(&str, &str)] = &[
    ("image_scale", "--image-scale"),
    ("waves.height_mm", "--wave-height-mm"),
    ("waves.period_s", "--wave-period-s"),
    ("current.speed_mm_s", "--current-mm-s"),
    ("fps", "--fps"),
    ("duration_s", "--duration-s"),
];

fn error(e: DockError) -> CliError {
    match e {
        DockError::Config(c) => match FIELDS.iter().find(|(f, _)| *f == c.field) {
            Some((_, flag)) => CliError::flag(*flag, c.message),
            None => CliError::Library(c.into()),
        },
        DockError::Link(e) => CliError::flag("--mavlink", e.to_string()),
        DockError::Video(e) => CliError::flag("--video", e.to_string()),
        DockError::Io { path, source } => CliError::Library(Error::io(path, source)),
        DockError::Core(e) => CliError::Library(e),
        other => CliError::flag("--out", other.to_string()),
    }
}

pub fn run(args: &SimVehicleArgs) -> Result<()> {
    let mut config = SimVehicleConfig {
        fps: args.fps,
        duration_s: args.duration_s,
        linger_s: args.linger_s.max(0.0),
        ..SimVehicleConfig::default()
    };
    let dock = &mut config.dock;
    dock.seed = args.seed;
    dock.scenario.water = args.water.clone();
    dock.scenario.sea.waves.height_mm = args.wave_height_mm;
    dock.scenario.sea.waves.period_s = args.wave_period_s;
    dock.scenario.sea.current.speed_mm_s = args.current_mm_s;
    dock.scenario.start = StartPose {
        distance_mm: args.start_distance_mm,
        lateral_mm: args.start_lateral_mm,
        depth_mm: args.start_depth_mm,
        heading_deg: args.start_heading_deg,
    };
    dock.estimator.image_scale = args.image_scale;
    dock.validate().map_err(|e| error(e.into()))?;
    if !args.video.starts_with("udp://") {
        return Err(CliError::flag("--video", "give a udp://HOST:PORT URL"));
    }
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let rig = config.dock.rig();
    let rig_path = args.out.join("rig.toml");
    std::fs::write(&rig_path, rig_to_toml(&rig, "sim-vehicle"))
        .map_err(|e| Error::io(&rig_path, e))?;
    let log_path = args.out.join("state.jsonl");
    let file = std::fs::File::create(&log_path).map_err(|e| Error::io(&log_path, e))?;
    let mut log = std::io::BufWriter::new(file);
    let endpoint = VehicleEndpoint::open(&args.mavlink, 1)
        .map_err(|e| CliError::flag("--mavlink", e.to_string()))?;
    let mut io = MavlinkVehicle(endpoint);
    let url = if args.video.contains('?') {
        args.video.clone()
    } else {
        // MPEG-TS in whole 188-byte packets per datagram, 7 a datagram.
        format!("{}?pkt_size=1316", args.video)
    };
    let size = (
        rig.camera(seadock_core::camera::Side::Left).width() * 2,
        rig.camera(seadock_core::camera::Side::Left).height(),
    );
    let mut stream = Encoder::stream(&url, size, args.fps)
        .map_err(|e| CliError::flag("--video", e.to_string()))?;
    let stop = stop_flag()?;
    let outcome = run_vehicle(&config, &mut io, &mut stream, &mut log, &stop).map_err(error)?;
    // The stream's end is the receiver's to notice; FFmpeg only flushes.
    let _ = stream.finish();
    let contact = match (outcome.docked, outcome.struck, outcome.contact_t_s) {
        (true, _, Some(t)) => format!(
            "docked at {t:.2} s (insertion error {:.1} mm)",
            outcome.insertion_error_mm.unwrap_or(f64::NAN)
        ),
        (_, true, Some(t)) => format!("struck the face at {t:.2} s"),
        _ => "not docked".to_string(),
    };
    eprintln!(
        "seadock: sim-vehicle: {contact}; {} frames ({} skipped), {} arm and {} disarm commands; {}",
        outcome.frames,
        outcome.skipped,
        outcome.arm_commands,
        outcome.disarm_commands,
        log_path.display()
    );
    Ok(())
}
