//! `seadock track`: the marker through a stereo sequence, one JSON line (or
//! CSV row) per frame.

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::errors::{CliError, Result};
use clap::Args;
use seadock_core::Error;
use seadock_core::camera::Side;
use seadock_core::estimator::CONTROL_PERIOD;
use seadock_core::health::{CameraWatch, HealthConfig, HealthMonitor};
use seadock_core::report::summary::TrackTally;
use seadock_core::report::{EstimateRecord, FrameRecord, JsonLines, RecordSink, TruthRecord};
use seadock_core::sequence::{
    FrameSource, Frames, ImageSource, SequenceError, SourcedFrame, StereoSequence,
};
use seadock_lab::plot::{Thinned, track_png};
use seadock_sim::{Motion, RenderOptions, RenderedSequence, Renderer, SceneConfig, Trajectory};

use super::args::{BudgetArgs, RigArgs, SearchArgs, frames, positive};
use super::output::{LazyFileSink, RECORD_EXTENSIONS, check_file};
use super::progress::Progress;
use super::video::{self, CliSource, RunLog, VideoArgs};
use seadock_io::overlay::Caption;

/// Tracks the marker through a stereo sequence and prints one JSON object
/// per frame. Without --left/--right it tracks the built-in rendered approach
/// (800 → 400 mm with sway and yaw) and reports its errors against the truth.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct TrackArgs {
    /// Left images: a directory (sorted by file name) or a glob; or a video
    /// (file, rtsp:// or udp:// URL, .sdp, /dev/videoN)
    #[arg(long, value_name = "SRC", requires = "right")]
    pub left: Option<String>,

    /// Right images: a directory or a glob, as many as the left; or a video
    #[arg(long, value_name = "SRC", requires = "left")]
    pub right: Option<String>,

    #[command(flatten)]
    pub video: VideoArgs,

    #[command(flatten)]
    pub rig: RigArgs,

    #[command(flatten)]
    pub search: SearchArgs,

    #[command(flatten)]
    pub budget: BudgetArgs,

    /// Write the records to FILE (.jsonl or .csv) instead of stdout
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Frame rate of the sequence, frames per second (gives t_s)
    #[arg(long, default_value_t = 30.0, value_parser = positive, allow_hyphen_values = true)]
    pub fps: f64,

    /// Frames of the built-in approach (not with --left/--right, whose
    /// images say how many), at most 1000000
    #[arg(long, default_value_t = 90, value_name = "N", value_parser = frames, conflicts_with = "left")]
    pub frames: usize,

    /// Draw the track (x, y, z, yaw, fitness against time) into this PNG
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

pub fn run(args: &TrackArgs) -> Result<()> {
    let (rig, marker) = args.rig.load()?;
    let budget = args.budget.budget(CONTROL_PERIOD.as_secs_f64() * 1000.0)?;
    // Output paths are checked before any work, and a file is created only
    // with its first record.
    if let Some(path) = &args.plot {
        check_file("--plot", path, &["png"])?;
    }
    if let Some(path) = &args.out {
        check_file("--out", path, RECORD_EXTENSIONS)?;
    }
    // The frames borrow the sequence or the renderer they come from.
    let (sequence, renderer);
    let options = RenderOptions::default();
    let video_input = video::input(&args.video, args.left.as_deref(), args.right.as_deref())?;
    let mut frames: Box<dyn FrameSource<Error = CliError>> =
        match (&video_input, &args.left, &args.right) {
            (Some(input), _, _) => {
                let source = video::open(&args.video, input, &rig)?;
                Box::new(CliSource(source, |e| video::video_error(input, e)))
            }
            (None, Some(l), Some(r)) => {
                let (left, right) = (image_source("--left", l)?, image_source("--right", r)?);
                sequence = StereoSequence::new(&left, &right, args.fps)
                    .map_err(|e| sequence_error(e, l, r))?;
                Box::new(CliSource(
                    Frames::new(sequence.decode(&rig)),
                    CliError::from,
                ))
            }
            _ => {
                let frames = NonZeroUsize::new(args.frames)
                    .ok_or_else(|| CliError::flag("--frames", "must be at least 1"))?;
                // The approach lasts 3 s; longer runs replay its end.
                let approach = Motion::Trajectory {
                    trajectory: Trajectory::Approach,
                    frames: Some(frames),
                };
                let planned = approach
                    .frames(args.fps, args.search.seed, &rig, &marker)
                    .map_err(|e| CliError::flag("--fps", e.message))?;
                renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
                let rendered = RenderedSequence::new(&renderer, planned, options, args.search.seed);
                Box::new(CliSource(
                    Frames::new(rendered.map(Ok::<_, Error>)),
                    CliError::from,
                ))
            }
        };
    let mut log = RunLog::open(&args.video, &rig, &marker, args.fps)?;
    let mut sink: Box<dyn RecordSink> = match &args.out {
        Some(path) => Box::new(LazyFileSink::new(path)),
        None => Box::new(JsonLines::new(std::io::stdout().lock(), "<stdout>")),
    };
    let mut estimator = args.search.pose_method(rig.clone(), marker.clone())?;
    let method = args.search.method.recorded(estimator.as_ref());
    let progress = Progress::new("tracking", "frames", frames.remaining().unwrap_or(0) as u64);
    // Each record says whether a consumer may act on its pose, as the dock
    // loop's controller is told.
    let mut health = HealthMonitor::new(HealthConfig::default());
    let mut cameras = CameraWatch::new();
    // Memory does not grow with the run: the summary is tallied and the
    // figure drawn from a thinned trace.
    let mut tally = TrackTally::new();
    let mut trace = args.plot.as_ref().map(|_| Thinned::new(PLOT_POINTS));
    while let Some(sourced) = frames.next_frame() {
        let SourcedFrame { frame, timing } = sourced?;
        let truth = frame.truth.as_ref().map(|pose| {
            TruthRecord::at_pose(
                frame.index,
                frame.t_s,
                options.show_marker,
                &rig,
                &marker,
                pose,
            )
        });
        let estimate = estimator.track(&frame.left, &frame.right, budget)?;
        let pose_done = Instant::now();
        let estimate_record = EstimateRecord {
            method: method.clone(),
            ..EstimateRecord::from(&estimate)
        };
        let faults = cameras.check(&frame.left, &frame.right);
        let record =
            FrameRecord::tracked(frame.index, frame.t_s, estimate_record, faults, &mut health);
        sink.write(&record)?;
        let command = log.command(&frame, &estimate)?;
        let latency = match &timing {
            Some(timing) => {
                Some(log.latency(frame.index, record.t_s, timing, pose_done, command)?)
            }
            None => None,
        };
        let caption = Caption {
            health: record.health,
            camera_faults: record.camera_faults,
            dock: None,
        };
        log.overlay(&args.video, &frame, &estimate, &caption)?;
        log.mcap(&frame, &estimate, latency.as_ref(), frames.counters())?;
        tally.add(&record, truth.as_ref());
        if let Some(trace) = trace.as_mut() {
            trace.push((record, truth));
        }
        progress.inc();
    }
    progress.finish();
    log.finish(&args.video, frames.counters())?;
    if let (Some(path), Some(trace)) = (&args.plot, trace) {
        let (records, truths): (Vec<_>, Vec<_>) = trace.items().iter().cloned().unzip();
        let truths: Option<Vec<TruthRecord>> = truths.into_iter().collect();
        track_png(path, &records, truths.as_deref())
            .map_err(super::experiment::lab_error("--plot"))?;
    }
    eprintln!("seadock: {}", tally.summary());
    Ok(())
}

/// Frames the `--plot` figure is drawn from at most (a run longer than this
/// is thinned evenly): more than the figure has pixels across.
const PLOT_POINTS: usize = 4096;

/// One camera's images as `flag` gives them: a directory, or a glob that is
/// expanded here (the library takes the paths).
fn image_source(flag: &str, src: &str) -> Result<ImageSource> {
    let err = |message: String| CliError::flag(flag, message);
    if Path::new(src).is_dir() {
        Ok(ImageSource::Directory(src.into()))
    } else if src.contains(['*', '?', '[']) {
        let paths = glob::glob(src).map_err(|e| err(format!("{src}: bad glob: {e}")))?;
        Ok(ImageSource::Paths(paths.filter_map(|p| p.ok()).collect()))
    } else {
        Err(err(format!("{src}: no such directory, and not a glob")))
    }
}

/// A sequence error named by the flag of the side it is about, `left` and
/// `right` being what the flags said.
fn sequence_error(e: SequenceError, left: &str, right: &str) -> CliError {
    let flag = |side| match side {
        Side::Left => ("--left", left),
        Side::Right => ("--right", right),
    };
    let (name, message) = match e {
        SequenceError::ReadDir { side, source, .. } => {
            let (flag, src) = flag(side);
            (flag, format!("{src}: {source}"))
        }
        SequenceError::NoImages { side, .. } => {
            let (flag, src) = flag(side);
            (flag, format!("{src}: no PNG or JPEG images"))
        }
        SequenceError::CountMismatch { left, right } => {
            ("--right", format!("{right} images, but --left has {left}"))
        }
        SequenceError::Config(c) => ("--fps", c.message),
    };
    CliError::flag(name, message)
}
