//! `seadock dock`: one simulated sea docking (section 6) with its telemetry,
//! figures and report, or with `--runs N` a seeded Monte Carlo campaign, or
//! with `--mavlink URL` and a video source the docking of a real (or
//! `seadock sim-vehicle`'s) vehicle.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use seadock_core::Error;
use seadock_core::estimator::PoseEstimator;
use seadock_core::ga::RmGa;
use seadock_core::optim::SearchSpace;
use seadock_dock::DockError;
use seadock_dock::campaign::{Campaign, CampaignConfig, Ranges};
use seadock_dock::live::{LatencyCsv, LiveConfig, LiveLogs, MavlinkSink, run_live};
use seadock_dock::report;
use seadock_dock::sim::{CostByRange, DockConfig, RenderedSensor, SensorKind, run};
use seadock_dock::telemetry::TelemetryFiles;
use seadock_lab::sweep::Shard;
use seadock_sim::WaterConfig;

use seadock_io::mavlink_link::{Link, LinkConfig};
use seadock_io::overlay::{Overlay, OverlayWriter};

use super::args::{RigArgs, positive};
use super::errors::{CliError, Result};
use super::video::{self, VideoArgs};

/// How the loop measures the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SensorArg {
    /// Rendered stereo pairs and RM-GA (the system)
    Rendered,
    /// The true pose one frame late with 3 mm / 0.5° noise (controller and
    /// strategy alone)
    Oracle,
}

/// Simulates a docking at sea (section 6): rendered stereo pairs, RM-GA, the
/// proportional controller, four thrusters and a BlueROV2-class vehicle in
/// waves and current. Writes DIR/telemetry.csv, telemetry.jsonl, genes.csv,
/// the paper's figures, report.md and summary.json. With --runs N, a seeded
/// campaign: DIR/runs.csv (resumable, shardable) and DIR/summary.json. With
/// --mavlink URL and --stereo (or --left/--right videos), docks a vehicle:
/// MANUAL_CONTROL from the live video's poses, DIR/telemetry.*, genes.csv
/// and summary.json.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct DockArgs {
    /// Output directory
    #[arg(long, default_value = "dock", value_name = "DIR")]
    pub out: PathBuf,

    /// Seed of the GA and the sensor noise (campaign: of every run's conditions)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Run a campaign of N seeded runs instead of one docking
    #[arg(long, value_name = "N")]
    pub runs: Option<usize>,

    /// Run only share K of N of the campaign's runs (as the sweep)
    #[arg(long, value_name = "K/N", requires = "runs")]
    pub shard: Option<Shard>,

    /// Water: clear, a Jerlov type (1C, 3C, ...) or a turbidity (10ftu)
    #[arg(long, default_value = "10ftu", value_name = "W")]
    pub water: WaterConfig,

    /// Wave height, mm (one run; a campaign draws 20-100 mm)
    #[arg(long, default_value_t = 60.0, value_name = "MM")]
    pub wave_height_mm: f64,

    /// Wave period, s (one run)
    #[arg(long, default_value_t = 2.5, value_parser = positive, allow_hyphen_values = true, value_name = "S")]
    pub wave_period_s: f64,

    /// Current, mm/s (one run; a campaign draws 0-80 mm/s)
    #[arg(long, default_value_t = 40.0, value_name = "MM_S")]
    pub current_mm_s: f64,

    /// Campaign: the turbidity range runs draw from, FTU
    #[arg(long, value_delimiter = ',', default_values_t = [5.0, 15.0], value_name = "MIN,MAX")]
    pub ftu: Vec<f64>,

    /// RM-GA generations per 33 ms frame (the deterministic budget)
    #[arg(long, default_value_t = 12, value_name = "N")]
    pub generations: u64,

    /// Divide the paper's 640x480 images by this (2: 320x240)
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub image_scale: u32,

    /// Classify every frame whole, not only a window round the marker's
    /// last image after a detection
    #[arg(long)]
    pub no_tracking_window: bool,

    /// Simulated seconds before the docking fails as a timeout
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub timeout_s: f64,

    /// How the pose is measured
    #[arg(long, value_enum, default_value_t = SensorArg::Rendered)]
    pub sensor: SensorArg,

    /// Leave the marker out of the scene (the vehicle must never act)
    #[arg(long)]
    pub no_marker: bool,

    /// No scripted pilot: the vehicle waits, thrusters neutral, for the marker
    #[arg(long)]
    pub no_pilot: bool,

    /// Live: the left camera's video (file, rtsp:// or udp:// URL, .sdp,
    /// /dev/videoN)
    #[arg(long, value_name = "SRC", requires = "right")]
    pub left: Option<String>,

    /// Live: the right camera's video
    #[arg(long, value_name = "SRC", requires = "left")]
    pub right: Option<String>,

    #[command(flatten)]
    pub video: VideoArgs,

    #[command(flatten)]
    pub rig: RigArgs,

    /// Live, with --mavlink: arm the vehicle once its heartbeat is seen, and
    /// disarm it at the end; without --arm seadock never arms
    #[arg(long, requires = "mavlink")]
    pub arm: bool,

    /// Live, with --mavlink: also send the marker's relative pose as
    /// ODOMETRY and VISION_POSITION_ESTIMATE
    #[arg(long, requires = "mavlink")]
    pub odometry: bool,

    /// Live: stop commanding once the vehicle's heartbeat has been missing
    /// this long, s
    #[arg(long, default_value_t = 3.0, value_parser = positive, allow_hyphen_values = true, value_name = "S")]
    pub vehicle_timeout_s: f64,

    /// Live: act on each pose as measured, not extrapolated over the
    /// frame's latency (capture -> command)
    #[arg(long)]
    pub no_latency_compensation: bool,
}

/// The flag that sets each configuration field of the docking library.
const FIELDS: &[(&str, &str)] = &[
    ("generations", "--generations"),
    ("image_scale", "--image-scale"),
    ("timeout_s", "--timeout-s"),
    ("runs", "--runs"),
    ("waves.height_mm", "--wave-height-mm"),
    ("waves.period_s", "--wave-period-s"),
    ("current.speed_mm_s", "--current-mm-s"),
];

/// A docking error as the command line reports it.
fn dock_error(e: DockError) -> CliError {
    match e {
        DockError::Core(e) => CliError::Library(e),
        DockError::Config(c) => match FIELDS.iter().find(|(f, _)| *f == c.field) {
            Some((_, flag)) => CliError::flag(*flag, c.message),
            None => CliError::Library(c.into()),
        },
        DockError::Io { path, source } => CliError::Library(Error::io(path, source)),
        DockError::Lab(e) => CliError::flag("--out", e.to_string()),
        other => CliError::flag("--out", other.to_string()),
    }
}

impl DockArgs {
    fn config(&self) -> DockConfig {
        let mut c = DockConfig {
            seed: self.seed,
            show_marker: !self.no_marker,
            pilot: !self.no_pilot,
            timeout_s: self.timeout_s,
            ..DockConfig::default()
        };
        c.scenario.water = self.water.clone();
        c.scenario.sea.waves.height_mm = self.wave_height_mm;
        c.scenario.sea.waves.period_s = self.wave_period_s;
        c.scenario.sea.current.speed_mm_s = self.current_mm_s;
        c.estimator.generations = self.generations;
        c.estimator.image_scale = self.image_scale;
        c.estimator.tracking_window = !self.no_tracking_window;
        if self.sensor == SensorArg::Oracle {
            c.sensor = SensorKind::Oracle {
                sigma_mm: 3.0,
                sigma_deg: 0.5,
            };
        }
        c
    }
}

pub fn run_dock(args: &DockArgs) -> Result<()> {
    let config = args.config();
    config.validate().map_err(|e| dock_error(e.into()))?;
    if args.video.mavlink.is_some() || args.video.stereo.is_some() || args.left.is_some() {
        return live(args, &config);
    }
    match args.runs {
        Some(runs) => campaign(args, config, runs),
        None => single(args, &config),
    }
}

fn bar(len: u64, template: &str) -> ProgressBar {
    ProgressBar::new(len).with_style(
        ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    )
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| CliError::Library(Error::io(dir, e)))
}

fn single(args: &DockArgs, config: &DockConfig) -> Result<()> {
    create_dir(&args.out)?;
    let mut files = TelemetryFiles::create(&args.out).map_err(dock_error)?;
    let periods = (config.timeout_s / config.period_s).ceil() as u64;
    let progress = bar(
        periods,
        "{spinner} docking [{bar:30}] {pos}/{len} periods, {per_sec}, eta {eta}",
    );
    let start = Instant::now();
    let mut tick = |_t: f64| progress.inc(1);
    let (outcome, costs) = match config.sensor {
        SensorKind::Rendered => {
            let mut sensor = RenderedSensor::new(config).map_err(dock_error)?;
            let outcome = run(config, &mut sensor, &mut files, &mut tick).map_err(dock_error)?;
            (outcome, Some(sensor.costs))
        }
        SensorKind::Oracle { .. } => {
            let outcome =
                seadock_dock::sim::run_config(config, &mut files, &mut tick).map_err(dock_error)?;
            (outcome, None)
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    progress.finish_and_clear();
    files.finish().map_err(dock_error)?;
    let kept = &files.kept;
    report::figures(&args.out, &kept.rows, &kept.genes, &outcome).map_err(dock_error)?;
    let md = report::markdown(config, &kept.rows, &outcome);
    write(&args.out.join("report.md"), &md)?;
    let summary = serde_json::json!({
        "docked": outcome.docked,
        "time_s": outcome.time_s,
        "stage": outcome.stage.name(),
        "failure": outcome.failure.map(|f| f.name()),
        "insertion_error_mm": outcome.insertion_error_mm,
        "reacquisitions": outcome.reacquisitions,
        "periods": outcome.periods,
        "seed": config.seed,
        "stage_times_s": outcome.stage_times_s.iter()
            .map(|(s, t)| serde_json::json!({"stage": s.name(), "t_s": t}))
            .collect::<Vec<_>>(),
        "wall_s": wall_s,
        "render_wall_s": costs.as_ref().map(|c| c.total().render.as_secs_f64()),
        "estimate_wall_s": costs.as_ref().map(|c| c.total().estimate.as_secs_f64()),
        "cost_by_range": costs.as_ref().map(cost_by_range),
        "simulated_s_per_wall_s": outcome.time_s / wall_s.max(1e-9),
    });
    let text = serde_json::to_string_pretty(&summary).expect("a JSON value serialises");
    write(&args.out.join("summary.json"), &format!("{text}\n"))?;
    let verdict = if outcome.docked {
        format!("docked at {:.2} s", outcome.time_s)
    } else {
        format!(
            "not docked: {} at {:.2} s in stage {}",
            outcome.failure.map_or("ended", |f| f.name()),
            outcome.time_s,
            outcome.stage.name()
        )
    };
    eprintln!(
        "seadock: {verdict}; report in {}",
        args.out.join("report.md").display()
    );
    Ok(())
}

/// Each range band's periods and its wall time a period, ms: where a run's
/// time went (a period costs more near the station).
fn cost_by_range(costs: &CostByRange) -> serde_json::Value {
    let ms = |d: std::time::Duration, n: u64| d.as_secs_f64() * 1e3 / n.max(1) as f64;
    CostByRange::BANDS_MM
        .iter()
        .zip(&costs.bands)
        .map(|(&(lower, upper), band)| {
            serde_json::json!({
                "range_mm": [lower, if upper.is_finite() { Some(upper) } else { None }],
                "periods": band.periods,
                "render_ms_per_period": ms(band.render, band.periods),
                "estimate_ms_per_period": ms(band.estimate, band.periods),
            })
        })
        .collect()
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| CliError::Library(Error::io(path, e)))
}

fn campaign(args: &DockArgs, base: DockConfig, runs: usize) -> Result<()> {
    let ftu = match args.ftu[..] {
        [a, b] if a.is_finite() && b.is_finite() && 0.0 <= a && a <= b => [a, b],
        _ => return Err(CliError::flag("--ftu", "give MIN,MAX with 0 <= MIN <= MAX")),
    };
    let config = CampaignConfig {
        seed: args.seed,
        runs,
        ranges: Ranges {
            ftu,
            ..Ranges::default()
        },
        base,
    };
    let mut campaign = Campaign::open(config, &args.out).map_err(dock_error)?;
    let pending = campaign.pending(args.shard).len();
    let progress = bar(
        pending as u64,
        "{spinner} campaign [{bar:30}] {pos}/{len} runs, eta {eta} {msg}",
    );
    let summary = campaign
        .run(args.shard, &|row| {
            progress.inc(1);
            if !row.docked {
                progress.set_message(format!("run {} {}", row.run, row.failure));
            }
        })
        .map_err(dock_error)?;
    progress.finish_and_clear();
    eprintln!(
        "seadock: {} of {} runs docked ({:.1} %); {}",
        summary.docked,
        summary.runs,
        summary.success_rate * 100.0,
        args.out.join("summary.json").display()
    );
    Ok(())
}

/// A flag raised on Ctrl-C (SIGINT), for a live loop to end on.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let raised = Arc::clone(&stop);
    ctrlc::set_handler(move || raised.store(true, Ordering::Relaxed))
        .map_err(|e| CliError::flag("--mavlink", format!("cannot catch Ctrl-C: {e}")))?;
    Ok(stop)
}

/// The live docking: the video source, the estimator, the dock loop and
/// the MAVLink link.
fn live(args: &DockArgs, config: &DockConfig) -> Result<()> {
    let v = &args.video;
    for (flag, given) in [
        ("--runs", args.runs.is_some()),
        ("--mcap", v.mcap.is_some()),
    ] {
        if given {
            return Err(CliError::flag(flag, "not with a live docking (--mavlink)"));
        }
    }
    let url = v
        .mavlink
        .as_ref()
        .ok_or_else(|| CliError::flag("--mavlink", "a live docking needs --mavlink URL"))?;
    let input = video::input(v, args.left.as_deref(), args.right.as_deref())?.ok_or_else(|| {
        CliError::flag(
            "--stereo",
            "a live docking needs --stereo SRC --layout, or --left and --right videos",
        )
    })?;
    let (rig, marker) = args.rig.load()?;
    create_dir(&args.out)?;
    let mut files = TelemetryFiles::create(&args.out).map_err(dock_error)?;
    let mut latency = match &v.latency {
        Some(path) => {
            Some(LatencyCsv::create(path).map_err(|e| CliError::flag("--latency", e.to_string()))?)
        }
        None => None,
    };
    let solver = RmGa::new(config.estimator.ga, SearchSpace::default(), config.seed)?;
    let drawer = Overlay::new(rig.clone(), marker.clone());
    let mut estimator = PoseEstimator::new(
        rig.clone(),
        marker,
        config.estimator.estimator_config(),
        solver,
    )?;
    let mut link_config = LinkConfig::new(url);
    link_config.dry_run = v.dry_run;
    link_config.arm = args.arm;
    link_config.vehicle_timeout = Duration::from_secs_f64(args.vehicle_timeout_s);
    let link = Link::open(link_config, Box::new(std::io::stderr()))
        .map_err(|e| CliError::flag("--mavlink", e.to_string()))?;
    let mut sink = MavlinkSink {
        link,
        odometry: args.odometry,
    };
    let live_config = LiveConfig {
        gains: config.gains,
        strategy: config.strategy,
        health: config.health,
        geometry: config.geometry,
        generations: config.estimator.generations,
        compensate_latency: !args.no_latency_compensation,
        timeout_s: Some(config.timeout_s),
        ..LiveConfig::default()
    };
    let stop = stop_flag()?;
    let mut source = video::open(v, &input, &rig)?;
    let start = Instant::now();
    let mut overlay = if v.overlay.is_some() || v.overlay_dir.is_some() {
        Some(
            OverlayWriter::create(
                v.overlay.as_deref(),
                v.overlay_dir.as_deref(),
                drawer.size(),
                1.0 / config.period_s,
            )
            .map_err(|e| video::overlay_error(v, e))?,
        )
    } else {
        None
    };
    let logs = LiveLogs {
        telemetry: &mut files,
        latency: latency.as_mut(),
        overlay: overlay.as_mut().map(|w| (&drawer, w)),
    };
    let outcome = run_live(
        &live_config,
        &config.vehicle,
        config.thrusters,
        &mut estimator,
        &mut source,
        &mut sink,
        logs,
        &stop,
    )
    .map_err(|e| match e {
        DockError::Video(e) => video::video_error(&input, e),
        DockError::Link(e) => CliError::flag("--mavlink", e.to_string()),
        DockError::Overlay(e) => video::overlay_error(v, e),
        other => dock_error(other),
    })?;
    if let Some(writer) = overlay {
        writer.finish().map_err(|e| video::overlay_error(v, e))?;
    }
    files.finish().map_err(dock_error)?;
    let summary = serde_json::json!({
        "end": outcome.end.name(),
        "docked": outcome.end == seadock_dock::live::LiveEnd::Docked,
        "stage": outcome.stage.name(),
        // The contract's fields of a simulated docking's summary.
        "time_s": outcome.t_s,
        "failure": match outcome.end {
            seadock_dock::live::LiveEnd::Aborted(f) => Some(f.name()),
            _ => None,
        },
        "t_s": outcome.t_s,
        "frames": outcome.frames,
        "commanded": outcome.commanded,
        "dropped": outcome.counters.dropped,
        "stage_times_s": outcome.stage_times_s.iter()
            .map(|(s, t)| serde_json::json!({"stage": s.name(), "t_s": t}))
            .collect::<Vec<_>>(),
        "wall_s": start.elapsed().as_secs_f64(),
    });
    let text = serde_json::to_string_pretty(&summary).expect("a JSON value serialises");
    write(&args.out.join("summary.json"), &format!("{text}\n"))?;
    eprintln!("seadock: dock: {outcome}");
    Ok(())
}
