//! `seadock render`: synthetic stereo pairs with ground truth.

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use clap::Args;
use seadock_core::Error;

use super::errors::{CliError, Result};
use seadock_sim::dataset::{DatasetError, write_dataset, write_random_dataset};
use seadock_sim::{
    Keyframe, Motion, PoseSampler, RenderOptions, RenderedSequence, Renderer, SceneConfig,
    SceneRandomizer, Trajectory, WaterConfig,
};

use super::args::{MAX_FRAMES, RigArgs, frames, non_negative, pose, positive};
use super::progress::Progress;

/// Renders stereo pairs of the docking station and marker, with ground truth.
///
/// Writes DIR/left/NNNNNN.png, DIR/right/NNNNNN.png, DIR/truth.jsonl (pose of
/// Σ_M in Σ_H and ball centres in the left camera frame, one line per frame),
/// and the rig and marker used as DIR/rig.toml and DIR/marker.toml.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct RenderArgs {
    /// Output directory
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// One pose: x,y,z in mm and roll,pitch,yaw in degrees (Σ_M in Σ_H)
    #[arg(long, value_parser = pose, value_name = "X,Y,Z,ROLL,PITCH,YAW", allow_hyphen_values = true, conflicts_with_all = ["trajectory", "random"])]
    pub pose: Option<Keyframe>,

    /// A scripted motion: "approach" (800 → 400 mm in 3 s) or a CSV of
    /// keyframes t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg [default: approach]
    #[arg(long, value_name = "approach|FILE", conflicts_with = "random")]
    pub trajectory: Option<String>,

    /// N independent random poses (350–800 mm, yaw ±25°, roll and pitch ±10°,
    /// all balls in view)
    #[arg(long, value_name = "N", value_parser = frames)]
    pub random: Option<usize>,

    /// Frames of a trajectory, at most 1000000 [default: its duration × fps]
    #[arg(long, value_name = "N", value_parser = frames)]
    pub frames: Option<usize>,

    /// Frames per second of a trajectory
    #[arg(long, default_value_t = 30.0, value_parser = positive, allow_hyphen_values = true)]
    pub fps: f64,

    /// Seed of the sensor noise and of random poses
    #[arg(long, default_value_t = 0)]
    pub seed: u64,

    /// Sensor noise, standard deviation in 8-bit levels
    #[arg(long, default_value_t = 2.0, value_parser = non_negative, value_name = "SIGMA", allow_hyphen_values = true)]
    pub noise: f64,

    /// Render the station without the marker (negative examples)
    #[arg(long)]
    pub no_marker: bool,

    /// The water: clear, a Jerlov type (I, IB, II, III, 1C, 3C, 5C, 7C, 9C)
    /// or a turbidity over 1C water (10ftu or ftu:10); overrides the scene's
    /// [default: clear]
    #[arg(long, value_name = "NAME", value_parser = water)]
    pub water: Option<WaterConfig>,

    /// A scene file (TOML: [station], [water], [lighting]; what it leaves out
    /// keeps its default), or "random": each frame in its own seeded random
    /// scene (panel, light, distractors, occluders, particles, sensor
    /// effects), recorded in truth.jsonl
    #[arg(long, value_name = "FILE.toml|random", value_parser = scene_flag)]
    pub scene: Option<SceneFlag>,

    #[command(flatten)]
    pub rig: RigArgs,
}

/// A `--water` name.
fn water(name: &str) -> std::result::Result<WaterConfig, String> {
    name.parse()
        .map_err(|e: seadock_sim::UnknownWater| e.to_string())
}

/// What `--scene` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SceneFlag {
    /// A scene file.
    File(PathBuf),
    /// A random scene per frame.
    Random,
}

fn scene_flag(value: &str) -> std::result::Result<SceneFlag, String> {
    Ok(match value {
        "random" => SceneFlag::Random,
        path => SceneFlag::File(path.into()),
    })
}

/// The scene the flags describe: the file's (or the default) with `--water`
/// over its water; random scenes vary it frame by frame.
fn scene(args: &RenderArgs) -> Result<SceneConfig> {
    let mut scene = match &args.scene {
        Some(SceneFlag::File(path)) => {
            SceneConfig::load(path).map_err(|e| CliError::flag("--scene", e.to_string()))?
        }
        Some(SceneFlag::Random) | None => SceneConfig::default(),
    };
    if let Some(water) = &args.water {
        scene.water = water.clone();
    }
    Ok(scene)
}

pub fn run(args: &RenderArgs) -> Result<()> {
    refuse_a_dataset(&args.out)?;
    let (rig, marker) = args.rig.load()?;
    let scene = scene(args)?;
    let frames = motion(args)?.frames(args.fps, args.seed, &rig, &marker)?;
    let n = frames.len();
    let renderer = Renderer::new(rig, marker, &scene);
    let options = RenderOptions {
        noise_sigma_dn: args.noise as f32,
        show_marker: !args.no_marker,
        ..RenderOptions::default()
    };
    let progress = Progress::new("rendering", "pairs", n as u64);
    match args.scene {
        Some(SceneFlag::Random) => {
            let randomizer = SceneRandomizer::new(scene);
            write_random_dataset(
                &args.out,
                &renderer,
                &randomizer,
                &frames,
                &options,
                args.seed,
                |_| progress.inc(),
            )
        }
        Some(SceneFlag::File(_)) | None => {
            let sequence = RenderedSequence::new(&renderer, frames, options, args.seed);
            write_dataset(&args.out, sequence, |_| progress.inc())
        }
    }
    .map_err(|e| dataset_error(&args.out, e))?;
    progress.finish();
    let plural = if n == 1 { "" } else { "s" };
    eprintln!(
        "seadock: rendered {n} stereo pair{plural} into {}",
        args.out.display()
    );
    Ok(())
}

/// Refuses to render into a directory that already holds a dataset: the new
/// frames would sit beside the old ones' stale images and truth, and
/// clearing them would delete the user's files. An empty or new directory,
/// or one with other files only, is taken.
fn refuse_a_dataset(out: &Path) -> Result<()> {
    let held = ["left", "right", "truth.jsonl"]
        .into_iter()
        .find(|name| out.join(name).exists());
    match held {
        Some(name) => Err(CliError::flag(
            "--out",
            format!(
                "{} already holds a dataset ({name}): choose a new directory, or remove the old one first",
                out.display()
            ),
        )),
        None => Ok(()),
    }
}

/// The motion the flags ask for.
fn motion(args: &RenderArgs) -> Result<Motion> {
    if let Some(k) = args.pose {
        return Ok(Motion::Trajectory {
            trajectory: Trajectory::Still(k),
            frames: None,
        });
    }
    if let Some(n) = args.random {
        let count =
            NonZeroUsize::new(n).ok_or_else(|| CliError::flag("--random", "must be at least 1"))?;
        return Ok(Motion::Random {
            count,
            sampler: PoseSampler::default(),
        });
    }
    let trajectory = match args.trajectory.as_deref() {
        None | Some("approach") => Trajectory::Approach,
        Some(file) => Trajectory::load_csv(Path::new(file))?,
    };
    // Without --frames the trajectory's duration at --fps says how many:
    // bounded as --frames is, before anything is planned.
    let implied = trajectory.duration_s() * args.fps;
    if args.frames.is_none() && implied.round() > MAX_FRAMES as f64 {
        return Err(CliError::flag(
            "--fps",
            format!(
                "{:.0} s of trajectory at {} fps is {implied:.0} frames, more than {MAX_FRAMES}: give --frames or a lower --fps",
                trajectory.duration_s(),
                args.fps
            ),
        ));
    }
    let frames = args.frames.and_then(NonZeroUsize::new);
    Ok(Motion::Trajectory { trajectory, frames })
}

/// A dataset in `dir` that could not be written, named by its file.
fn dataset_error(dir: &Path, e: DatasetError) -> Error {
    match e {
        DatasetError::Io { path, source } => Error::io(path, source),
        DatasetError::Image { path, message } => Error::io(path, std::io::Error::other(message)),
        other @ (DatasetError::NoTruth { .. } | DatasetError::Render { .. }) => {
            Error::io(dir, std::io::Error::other(other.to_string()))
        }
    }
}
