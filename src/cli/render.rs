//! `seadock render`: synthetic stereo pairs with ground truth.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::camera::rig_to_toml;
use seadock_core::fitness::ball_centres_left;
use seadock_core::geometry::MarkerPose;
use seadock_core::report::TruthRecord;
use seadock_core::{Error, Result};
use seadock_sim::{Keyframe, PoseSampler, RenderOptions, Renderer, SceneConfig, Trajectory};

use super::args::{RigArgs, non_negative, pose, positive};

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
    #[arg(long, value_name = "N")]
    pub random: Option<usize>,

    /// Frames of a trajectory [default: its duration × fps]
    #[arg(long, value_name = "N")]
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

    #[command(flatten)]
    pub rig: RigArgs,
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let (rig, marker) = args.rig.load()?;
    let poses = poses(args, &rig, &marker)?;
    for dir in ["left", "right"] {
        let d = args.out.join(dir);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    write_file(&args.out.join("rig.toml"), &rig_to_toml(&rig, "rendered"))?;
    write_file(&args.out.join("marker.toml"), &marker.to_toml())?;
    let truth_path = args.out.join("truth.jsonl");
    let mut truth = std::io::BufWriter::new(
        std::fs::File::create(&truth_path).map_err(|e| Error::io(&truth_path, e))?,
    );
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let options = RenderOptions {
        noise_sigma_dn: args.noise as f32,
        show_marker: !args.no_marker,
        ..RenderOptions::default()
    };
    let progress = ProgressBar::new(poses.len() as u64).with_style(
        ProgressStyle::with_template("{spinner} rendering [{bar:30}] {pos}/{len} pairs, eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    for (frame, (t_s, pose)) in poses.iter().enumerate() {
        let pair = renderer.render(pose, &options, args.seed.wrapping_add(frame as u64));
        for (dir, image) in [("left", &pair.left), ("right", &pair.right)] {
            let path = args.out.join(dir).join(format!("{frame:06}.png"));
            image
                .save(&path)
                .map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))?;
        }
        let balls: Vec<_> = marker
            .balls()
            .iter()
            .map(|b| b.name.clone())
            .zip(ball_centres_left(&rig, &marker, pose))
            .collect();
        let record = TruthRecord::new(frame, *t_s, !args.no_marker, pose, &balls);
        writeln!(
            truth,
            "{}",
            serde_json::to_string(&record).expect("records always serialise")
        )
        .and_then(|_| truth.flush())
        .map_err(|e| Error::io(&truth_path, e))?;
        progress.inc(1);
    }
    progress.finish_and_clear();
    let n = poses.len();
    let plural = if n == 1 { "" } else { "s" };
    eprintln!(
        "seadock: rendered {n} stereo pair{plural} into {}",
        args.out.display()
    );
    Ok(())
}

/// The time and pose of every frame to render.
fn poses(
    args: &RenderArgs,
    rig: &seadock_core::camera::StereoRig,
    marker: &seadock_core::marker::MarkerModel,
) -> Result<Vec<(f64, MarkerPose)>> {
    if let Some(k) = args.pose {
        return Ok(vec![(0.0, k.pose())]);
    }
    if let Some(n) = args.random {
        if n == 0 {
            return Err(Error::parameter("--random", "must be at least 1"));
        }
        let mut rng = Pcg64Mcg::seed_from_u64(args.seed);
        let sampler = PoseSampler::default();
        return Ok((0..n)
            .map(|i| (i as f64 / args.fps, sampler.sample(&mut rng, rig, marker)))
            .collect());
    }
    let trajectory = match args.trajectory.as_deref() {
        None | Some("approach") => Trajectory::Approach,
        Some(file) => Trajectory::load_csv(Path::new(file))?,
    };
    let frames = match args.frames {
        Some(0) => return Err(Error::parameter("--frames", "must be at least 1")),
        Some(n) => n,
        None => ((trajectory.duration_s() * args.fps).round() as usize).max(1),
    };
    let start = match &trajectory {
        Trajectory::Keyframes(keys) => keys[0].t_s,
        _ => 0.0,
    };
    Ok((0..frames)
        .map(|i| {
            let t = i as f64 / args.fps;
            (t, trajectory.pose_at(start + t))
        })
        .collect())
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}
