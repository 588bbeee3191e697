//! `seadock track`: the marker through a stereo sequence, one JSON line (or
//! CSV row) per frame.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use seadock_core::camera::Side;
use seadock_core::estimator::{CONTROL_PERIOD, PoseEstimator};
use seadock_core::fitness::ball_centres_left;
use seadock_core::report::{
    EstimateRecord, FrameRecord, JsonLines, RecordSink, TruthRecord, file_sink,
};
use seadock_core::vision::load_image;
use seadock_core::{Error, Result};
use seadock_lab::plot::track_png;
use seadock_sim::{ClearWater, RenderOptions, Renderer, Station, Trajectory};

use super::args::{BudgetArgs, RigArgs, SearchArgs, positive};

/// Tracks the marker through a stereo sequence and prints one JSON object
/// per frame. Without --left/--right it tracks the built-in rendered approach
/// (800 → 400 mm with sway and yaw) and reports its errors against the truth.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct TrackArgs {
    /// Left images: a directory (sorted by file name) or a glob
    #[arg(long, value_name = "SRC", requires = "right")]
    pub left: Option<String>,

    /// Right images: a directory or a glob, as many as the left
    #[arg(long, value_name = "SRC", requires = "left")]
    pub right: Option<String>,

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

    /// Frames of the built-in approach
    #[arg(long, default_value_t = 90, value_name = "N")]
    pub frames: usize,

    /// Draw the track (x, y, z, yaw, fitness against time) into this PNG
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Where the frames come from.
enum Source {
    Files(Vec<(PathBuf, PathBuf)>),
    Rendered {
        renderer: Box<Renderer<ClearWater>>,
        frames: usize,
        seed: u64,
    },
}

impl Source {
    fn len(&self) -> usize {
        match self {
            Source::Files(pairs) => pairs.len(),
            Source::Rendered { frames, .. } => *frames,
        }
    }
}

pub fn run(args: &TrackArgs) -> Result<()> {
    let (rig, marker) = args.rig.load()?;
    let config = args.search.config()?;
    let budget = args.budget.budget(CONTROL_PERIOD.as_secs_f64() * 1000.0)?;
    if let Some(path) = &args.plot {
        check_png_path("--plot", path)?;
    }
    let source = match (&args.left, &args.right) {
        (Some(l), Some(r)) => Source::Files(pair_up(
            list_images("--left", l)?,
            list_images("--right", r)?,
        )?),
        _ => {
            if args.frames == 0 {
                return Err(Error::parameter("--frames", "must be at least 1"));
            }
            Source::Rendered {
                renderer: Box::new(Renderer::new(
                    rig.clone(),
                    marker.clone(),
                    Station::default(),
                    ClearWater::default(),
                )),
                frames: args.frames,
                seed: args.search.seed,
            }
        }
    };
    let mut sink: Box<dyn RecordSink> = match &args.out {
        Some(path) => file_sink(path)?,
        None => Box::new(JsonLines::new(std::io::stdout().lock(), "<stdout>")),
    };
    let size = |s: Side| Some((rig.camera(s).width(), rig.camera(s).height()));
    let mut estimator = PoseEstimator::new(rig.clone(), marker.clone(), config)?;
    let progress = ProgressBar::new(source.len() as u64).with_style(
        ProgressStyle::with_template(
            "{spinner} tracking [{bar:30}] {pos}/{len} frames, {per_sec}, eta {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut records = Vec::with_capacity(source.len());
    let mut truths = Vec::new();
    for frame in 0..source.len() {
        let t_s = frame as f64 / args.fps;
        let (left, right) = match &source {
            Source::Files(pairs) => {
                let (l, r) = &pairs[frame];
                (
                    load_image(l, size(Side::Left))?,
                    load_image(r, size(Side::Right))?,
                )
            }
            Source::Rendered { renderer, seed, .. } => {
                // The approach lasts 3 s; longer runs replay its end.
                let pose = Trajectory::Approach.pose_at(t_s);
                let pair = renderer.render(
                    &pose,
                    &RenderOptions::default(),
                    seed.wrapping_add(frame as u64),
                );
                let balls: Vec<_> = marker
                    .balls()
                    .iter()
                    .map(|b| b.name.clone())
                    .zip(ball_centres_left(&rig, &marker, &pose))
                    .collect();
                truths.push(TruthRecord::new(frame, t_s, true, &pose, &balls));
                (pair.left, pair.right)
            }
        };
        let estimate = estimator.track(&left, &right, budget)?;
        let record = FrameRecord {
            frame,
            t_s: (t_s * 1e6).round() / 1e6,
            estimate: EstimateRecord::from(&estimate),
        };
        sink.write(&record)?;
        records.push(record);
        progress.inc(1);
    }
    progress.finish_and_clear();
    let truth = (!truths.is_empty()).then_some(truths.as_slice());
    if let Some(path) = &args.plot {
        track_png(path, &records, truth).map_err(super::experiment::lab_error("--plot"))?;
    }
    eprintln!("{}", summary(&records, truth));
    Ok(())
}

fn check_png_path(flag: &str, path: &Path) -> Result<()> {
    let png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if png {
        Ok(())
    } else {
        Err(Error::parameter(
            flag,
            format!("{}: give a .png file", path.display()),
        ))
    }
}

/// The images of a directory (sorted by file name) or of a glob (sorted).
fn list_images(flag: &str, src: &str) -> Result<Vec<PathBuf>> {
    let err = |message: String| Error::Sequence {
        name: flag.to_string(),
        message,
    };
    let is_image = |p: &Path| {
        p.is_file()
            && p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ["png", "jpg", "jpeg"].contains(&e.to_ascii_lowercase().as_str()))
    };
    let dir = Path::new(src);
    let mut files: Vec<PathBuf> = if dir.is_dir() {
        std::fs::read_dir(dir)
            .map_err(|e| err(format!("{src}: {e}")))?
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|p| is_image(p))
            .collect()
    } else if src.contains(['*', '?', '[']) {
        glob::glob(src)
            .map_err(|e| err(format!("{src}: bad glob: {e}")))?
            .filter_map(|p| p.ok())
            .filter(|p| is_image(p))
            .collect()
    } else {
        return Err(err(format!("{src}: no such directory, and not a glob")));
    };
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()).then_with(|| a.cmp(b)));
    if files.is_empty() {
        return Err(err(format!("{src}: no PNG or JPEG images")));
    }
    Ok(files)
}

fn pair_up(left: Vec<PathBuf>, right: Vec<PathBuf>) -> Result<Vec<(PathBuf, PathBuf)>> {
    if left.len() != right.len() {
        return Err(Error::Sequence {
            name: "--right".into(),
            message: format!("{} images, but --left has {}", right.len(), left.len()),
        });
    }
    Ok(left.into_iter().zip(right).collect())
}

/// One paragraph on stderr: detection, fitness, generations and, against
/// the truth, the worst-ball error from frame 3 on.
fn summary(records: &[FrameRecord], truth: Option<&[TruthRecord]>) -> String {
    let n = records.len().max(1);
    let detected = records.iter().filter(|r| r.estimate.detected).count();
    let mut fitness: Vec<f64> = records.iter().map(|r| r.estimate.fitness).collect();
    let generations: u64 = records.iter().map(|r| r.estimate.generations).sum();
    let mut text = format!(
        "seadock: {} frames, detected in {detected} ({:.0} %), median fitness {:.3}, {:.0} generations per frame",
        records.len(),
        100.0 * detected as f64 / n as f64,
        median(&mut fitness),
        generations as f64 / n as f64
    );
    if let Some(truth) = truth {
        let mut errors: Vec<f64> = records
            .iter()
            .zip(truth)
            .skip(3)
            .map(|(r, t)| r.estimate.worst_ball_error_mm(t))
            .collect();
        if !errors.is_empty() {
            let max = errors.iter().cloned().fold(0.0, f64::max);
            text.push_str(&format!(
                "; worst-ball error from frame 3 on: median {:.2} mm, max {max:.2} mm",
                median(&mut errors)
            ));
        }
    }
    text
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}
