//! Arguments shared by several commands, and the value parsers that turn bad
//! flag values into one-line errors naming the flag.

use std::path::PathBuf;
use std::time::Duration;

use super::errors::Result;
use clap::{Args, ValueEnum};
use seadock_core::acquisition::AcquisitionConfig;
use seadock_core::baseline::{BlobConfig, BlobEstimator};
use seadock_core::camera::{StereoRig, load_calibration};
use seadock_core::estimator::{DETECTION_THRESHOLD, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, GeneCoding, RmGa};
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, Interval, SearchSpace};
use seadock_core::refine::RefineMethod;
use seadock_core::vision::ColourModel;
use seadock_sim::Keyframe;

/// The rig and the marker.
#[derive(Debug, Args)]
pub struct RigArgs {
    /// Stereo calibration: once (OpenCV FileStorage or seadock TOML) or twice
    /// (ROS camera_info left then right, or OpenCV intrinsics then extrinsics);
    /// default: the paper's 640×480 rig, 178 mm baseline
    #[arg(long, value_name = "FILE")]
    pub calib: Vec<PathBuf>,

    /// Marker TOML; default: the built-in red/green/blue 40 mm marker
    #[arg(long, value_name = "FILE")]
    pub marker: Option<PathBuf>,
}

impl RigArgs {
    /// Loads the rig and the marker.
    pub fn load(&self) -> Result<(StereoRig, MarkerModel)> {
        let rig = if self.calib.is_empty() {
            StereoRig::paper()
        } else {
            load_calibration(&self.calib)?
        };
        let marker = match &self.marker {
            Some(path) => MarkerModel::load(path)?,
            None => MarkerModel::default(),
        };
        Ok((rig, marker))
    }
}

/// How pixels are told to show a ball's colour.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Colour {
    /// The marker's hue windows on each pixel's colour relative to the local
    /// background: any water (default)
    Relative,
    /// The marker's hue windows on each pixel's own colour: clear water, as
    /// the paper
    Windows,
}

/// How genes are coded.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Coding {
    /// Reflected Gray code (default)
    Gray,
    /// Plain binary
    Binary,
}

/// Which estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// The paper's RM-GA on Eq. (1) (default)
    Rmga,
    /// The classical baseline: colour blobs, stereo triangulation, rigid fit
    Blob,
}

/// Which refinement runs after the estimator (`--refine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Refine {
    /// None: the search's (or the blob fit's) pose is reported
    None,
    /// Every ball's sub-pixel silhouette edges in both images, fitted over
    /// the pose, with its uncertainty (default)
    Edges,
}

impl Refine {
    /// The library's refinement method.
    pub fn method(self) -> RefineMethod {
        match self {
            Refine::None => RefineMethod::None,
            Refine::Edges => RefineMethod::Edges,
        }
    }
}

impl Method {
    /// The `"method"` field of its records: absent for the default, so that
    /// RM-GA's records stay as they always were.
    pub fn recorded(self, method: &dyn PoseMethod) -> Option<String> {
        (self != Method::Rmga).then(|| method.name().to_string())
    }
}

/// The method, RM-GA's parameters, search space and seeding.
#[derive(Debug, Args)]
pub struct SearchArgs {
    /// The estimator: RM-GA, or the blob baseline (which ignores the GA's
    /// flags and the budget)
    #[arg(long, value_enum, default_value_t = Method::Rmga)]
    pub method: Method,

    /// The refinement after the estimator: sub-pixel silhouette edges, or
    /// none
    #[arg(long, value_enum, default_value_t = Refine::Edges)]
    pub refine: Refine,

    /// Seed of every random stream (GA, rendered noise)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,

    /// Chromosomes in the population (Table 2: 40)
    #[arg(long, default_value_t = GaParams::default().population, value_name = "N")]
    pub population: usize,

    /// Share of the ranked population selected to reproduce (Table 2: 0.6)
    #[arg(long, default_value_t = GaParams::default().selection_rate, value_parser = unit_open, value_name = "RATE")]
    pub selection_rate: f64,

    /// Share of chromosomes whose bits are changed each generation (Table 2: 0.1)
    #[arg(long, default_value_t = GaParams::default().mutation_rate, value_parser = unit_closed, value_name = "RATE")]
    pub mutation_rate: f64,

    /// Bits flipped in a mutated chromosome
    #[arg(long, default_value_t = GaParams::default().mutation_bits, value_name = "N")]
    pub mutation_bits: u32,

    /// How the 12 bits of a gene code its value
    #[arg(long, value_enum, default_value_t = Coding::Gray)]
    pub coding: Coding,

    /// Search interval of x_H, mm
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().x_mm), value_name = "LO,HI")]
    pub x_range: Range,

    /// Search interval of y_H, mm
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().y_mm), value_name = "LO,HI")]
    pub y_range: Range,

    /// Search interval of z_H, mm
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().z_mm), value_name = "LO,HI")]
    pub z_range: Range,

    /// Search interval of ε1
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().e1), value_name = "LO,HI")]
    pub e1_range: Range,

    /// Search interval of ε2
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().e2), value_name = "LO,HI")]
    pub e2_range: Range,

    /// Search interval of ε3
    #[arg(long, allow_hyphen_values = true, default_value_t = Range(SearchSpace::default().e3), value_name = "LO,HI")]
    pub e3_range: Range,

    /// Fitness at and above which the marker counts as detected
    #[arg(long, allow_hyphen_values = true, default_value_t = DETECTION_THRESHOLD, value_parser = finite, value_name = "F")]
    pub threshold: f64,

    /// How pixels are told to show a ball's colour
    #[arg(long, value_enum, default_value_t = Colour::Relative)]
    pub colour: Colour,

    /// Search with RM-GA alone, as the paper: no blob-triangulated candidate
    /// joins the population
    #[arg(long)]
    pub no_seeding: bool,

    /// Search on Eq. (1) alone from the start, as the paper, instead of
    /// acquiring the marker on coarser scales first
    #[arg(long)]
    pub no_coarse_to_fine: bool,
}

impl SearchArgs {
    /// The estimator `--method` names, for `rig` and `marker`.
    pub fn pose_method(&self, rig: StereoRig, marker: MarkerModel) -> Result<Box<dyn PoseMethod>> {
        Ok(match self.method {
            Method::Rmga => Box::new(self.estimator(rig, marker)?),
            Method::Blob => {
                let config = BlobConfig {
                    threshold: self.threshold,
                    colour: self.colour_model(),
                    refine: self.refine.method(),
                    ..BlobConfig::default()
                };
                Box::new(BlobEstimator::new(rig, marker, config)?)
            }
        })
    }

    /// The colour model `--colour` names.
    fn colour_model(&self) -> ColourModel {
        match self.colour {
            Colour::Relative => ColourModel::RelativeToBackground,
            Colour::Windows => ColourModel::HueWindows,
        }
    }

    /// The RM-GA estimator these flags describe, for `rig` and `marker`.
    pub fn estimator(&self, rig: StereoRig, marker: MarkerModel) -> Result<PoseEstimator> {
        for (flag, range) in [
            ("--x-range", self.x_range),
            ("--y-range", self.y_range),
            ("--z-range", self.z_range),
        ] {
            if range.0.lo.abs() > MAX_RANGE_MM || range.0.hi.abs() > MAX_RANGE_MM {
                return Err(super::errors::CliError::flag(
                    flag,
                    format!("{range}: keep within ±{MAX_RANGE_MM} mm"),
                ));
            }
        }
        let ga = GaParams {
            population: self.population,
            selection_rate: self.selection_rate,
            mutation_rate: self.mutation_rate,
            mutation_bits: self.mutation_bits,
            coding: match self.coding {
                Coding::Gray => GeneCoding::Gray,
                Coding::Binary => GeneCoding::Binary,
            },
        };
        let space = SearchSpace {
            x_mm: self.x_range.0,
            y_mm: self.y_range.0,
            z_mm: self.z_range.0,
            e1: self.e1_range.0,
            e2: self.e2_range.0,
            e3: self.e3_range.0,
        };
        let mut acquisition = AcquisitionConfig {
            seeding: !self.no_seeding,
            ..AcquisitionConfig::default()
        };
        if self.no_coarse_to_fine {
            acquisition.coarse_scales_px.clear();
        }
        let config = EstimatorConfig {
            threshold: self.threshold,
            colour: self.colour_model(),
            acquisition,
            refine: self.refine.method(),
            ..EstimatorConfig::default()
        };
        let solver = RmGa::new(ga, space, self.seed)?;
        Ok(PoseEstimator::new(rig, marker, config, solver)?)
    }
}

/// The per-frame budget: a generation count or a wall-clock time.
#[derive(Debug, Args)]
pub struct BudgetArgs {
    /// Generations per frame (deterministic: the same seed and input give the
    /// same output), at most 10000000
    #[arg(long, value_name = "N", conflicts_with = "budget_ms", value_parser = generations)]
    pub generations: Option<u64>,

    /// Wall-clock budget per frame, milliseconds (at most 60000)
    #[arg(long, allow_hyphen_values = true, value_name = "MS", value_parser = milliseconds)]
    pub budget_ms: Option<f64>,
}

impl BudgetArgs {
    /// The budget, `default_ms` of wall clock when no flag is given.
    pub fn budget(&self, default_ms: f64) -> Result<Budget> {
        let budget = match (self.generations, self.budget_ms) {
            (Some(n), _) => Budget::Iterations(n),
            (None, ms) => {
                Budget::WallClock(Duration::from_secs_f64(ms.unwrap_or(default_ms) / 1000.0))
            }
        };
        budget.validate()?;
        Ok(budget)
    }
}

/// The widest position search a flag takes, millimetres from the vehicle:
/// at 100 m the 40 mm ball images to a third of a pixel in the paper's
/// camera (600 px focal length), and 12 bits over a wider interval would
/// quantise the position coarser than the marker itself.
pub const MAX_RANGE_MM: f64 = 100_000.0;

/// The longest time budget a flag takes, milliseconds: a frame's, or a
/// control period's. A budget of a minute per frame is already no real-time
/// search; a longer one would only look like a hang (and past 10¹⁹ s it
/// cannot be represented at all).
pub const MAX_BUDGET_MS: f64 = 60_000.0;

/// The most generations a frame may be given: about a minute of search at
/// the paper's population of 40 on one core, past which a run only looks
/// hung.
pub const MAX_GENERATIONS: u64 = 10_000_000;

/// The most frames a rendered run takes (`--frames`, `--random`): 9¼ hours
/// of video at 30 fps. The planned poses and the records of a run are kept in
/// memory, a few hundred bytes a frame, so a bound keeps a typo from
/// exhausting it.
pub const MAX_FRAMES: usize = 1_000_000;

/// A time budget in milliseconds: > 0 and at most [`MAX_BUDGET_MS`].
pub fn milliseconds(s: &str) -> std::result::Result<f64, String> {
    positive(s).and_then(|v| {
        if v <= MAX_BUDGET_MS {
            Ok(v)
        } else {
            Err(format!("must be at most {MAX_BUDGET_MS} ms"))
        }
    })
}

/// A count in `1..=max`.
pub fn count(s: &str, max: usize) -> std::result::Result<usize, String> {
    match s.trim().parse::<u128>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) if n <= max as u128 => Ok(n as usize),
        Ok(_) => Err(format!("must be at most {max}")),
        Err(_) => Err("not a whole number".into()),
    }
}

/// A number of frames, `1..=`[`MAX_FRAMES`].
pub fn frames(s: &str) -> std::result::Result<usize, String> {
    count(s, MAX_FRAMES)
}

/// Generations per frame, `1..=`[`MAX_GENERATIONS`].
fn generations(s: &str) -> std::result::Result<u64, String> {
    count(s, MAX_GENERATIONS as usize).map(|n| n as u64)
}

/// A finite number.
pub fn finite(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("must be a finite number".into()),
        Err(_) => Err("not a number".into()),
    }
}

/// A finite number > 0.
pub fn positive(s: &str) -> std::result::Result<f64, String> {
    finite(s).and_then(|v| {
        if v > 0.0 {
            Ok(v)
        } else {
            Err("must be positive".into())
        }
    })
}

/// A finite number >= 0.
pub fn non_negative(s: &str) -> std::result::Result<f64, String> {
    finite(s).and_then(|v| {
        if v >= 0.0 {
            Ok(v)
        } else {
            Err("must be zero or more".into())
        }
    })
}

fn unit_open(s: &str) -> std::result::Result<f64, String> {
    finite(s).and_then(|v| {
        if v > 0.0 && v <= 1.0 {
            Ok(v)
        } else {
            Err("must be in (0, 1]".into())
        }
    })
}

fn unit_closed(s: &str) -> std::result::Result<f64, String> {
    finite(s).and_then(|v| {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err("must be in [0, 1]".into())
        }
    })
}

/// `N` comma-separated finite numbers.
fn numbers<const N: usize>(s: &str) -> std::result::Result<[f64; N], String> {
    let values = s
        .split(',')
        .map(finite)
        .collect::<std::result::Result<Vec<f64>, String>>()?;
    values
        .try_into()
        .map_err(|v: Vec<f64>| format!("expected {N} comma-separated numbers, got {}", v.len()))
}

/// A search interval as the command line writes it: `LO,HI`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range(pub Interval);

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{}", self.0.lo, self.0.hi)
    }
}

impl std::str::FromStr for Range {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let [lo, hi] = numbers::<2>(s)?;
        if lo < hi {
            Ok(Range(Interval::new(lo, hi)))
        } else {
            Err("needs LO < HI".into())
        }
    }
}

/// `x,y,z,roll,pitch,yaw`: millimetres and degrees, Σ_M in Σ_H.
pub fn pose(s: &str) -> std::result::Result<Keyframe, String> {
    let [x, y, z, roll, pitch, yaw] = numbers::<6>(s)?;
    Ok(Keyframe {
        t_s: 0.0,
        position_mm: [x, y, z],
        rpy_deg: [roll, pitch, yaw],
    })
}
