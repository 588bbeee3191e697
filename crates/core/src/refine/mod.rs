//! The refinement stage after the search: the seam ([`Refiner`], what it
//! sees and returns, when its pose is kept) and the refiner seadock ships,
//! [`EdgeRefiner`] (`edges`, the sub-pixel silhouette edges of every ball
//! in both cameras, fitted over the 6-DOF pose by `solver`'s damped
//! Gauss–Newton).
//!
//! Eq. (1) counts sample points on whole pixels, so it is piecewise constant
//! in the pose: the search finds a pose within a pixel's worth of the truth,
//! but no further. A refiner reads sub-pixel evidence (edges in the images,
//! the silhouettes of the balls) and minimises a smooth cost over the pose.
//! The estimator scores the refined pose by Eq. (1) and keeps it only if Eq.
//! (1) does not fall by more than [`RefinementPolicy::tolerance`]; a kept pose
//! joins the solver's population, so the next frame starts from it. A
//! refiner also says how sure it is ([`PoseUncertainty`]) and how much of
//! each ball it saw ([`BallVisibility`]).

mod edges;
mod solver;

pub use edges::{EdgeConfig, EdgeRefiner};

use std::str::FromStr;

use image::RgbImage;
use nalgebra::Matrix6;

use crate::camera::StereoRig;
use crate::error::ConfigError;
use crate::geometry::MarkerPose;
use crate::marker::MarkerModel;
use crate::vision::StereoFrame;

/// What a refiner sees of a frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameEvidence<'a> {
    /// The raw images (left, right) where the frame came from images; `None`
    /// for a frame prepared without them (an experiment's replayed frames).
    pub images: Option<[&'a RgbImage; 2]>,
    /// The frame's hue-class maps in ideal pinhole geometry.
    pub classes: &'a StereoFrame,
}

/// A refinement stage after the search.
pub trait Refiner: Send {
    /// A pose better than `start` on the refiner's own objective, with what
    /// the refiner knows of its uncertainty and of each ball, or `None` when
    /// the evidence cannot improve it.
    fn refine(&mut self, evidence: &FrameEvidence<'_>, start: &MarkerPose) -> Option<Refined>;
}

/// What a refiner proposes for a frame.
#[derive(Debug, Clone)]
pub struct Refined {
    /// The refined pose of Σ_M in Σ_H.
    pub pose: MarkerPose,
    /// Its uncertainty, when the refiner can tell.
    pub uncertainty: Option<PoseUncertainty>,
    /// How much of each ball the refiner saw, in the marker's ball order;
    /// empty when it does not measure that.
    pub visibility: Vec<BallVisibility>,
}

impl Refined {
    /// A pose with nothing known of its uncertainty or of the balls.
    pub fn pose_only(pose: MarkerPose) -> Self {
        Refined {
            pose,
            uncertainty: None,
            visibility: Vec::new(),
        }
    }
}

/// The uncertainty of a pose of Σ_M in Σ_H: a 6×6 covariance of the error
/// `(δx, δy, δz, ω_x, ω_y, ω_z)`, where the true pose is the estimate's
/// origin moved by `δ` millimetres along Σ_H's axes and its orientation
/// turned by the rotation vector `ω` (radians, about Σ_H's axes):
/// `t_true = t + δ`, `R_true = exp([ω]×) R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseUncertainty {
    /// The covariance, millimetres² in the position block, radians² in the
    /// orientation block, millimetre·radians across.
    pub covariance: Matrix6<f64>,
}

impl PoseUncertainty {
    /// Standard deviation of the position along Σ_H's x, y, z, millimetres.
    pub fn position_sd_mm(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.covariance[(i, i)].max(0.0).sqrt())
    }

    /// Standard deviation of the orientation about Σ_H's x, y, z, degrees.
    pub fn orientation_sd_deg(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.covariance[(i + 3, i + 3)].max(0.0).sqrt().to_degrees())
    }
}

/// How much of one ball's outline a refiner found in each camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallVisibility {
    /// Share of the outline's sample normals whose edge was found and kept,
    /// `[left, right]`, in [0, 1]: 0 for a ball hidden, cut by the image
    /// border or behind another ball in that camera.
    pub edge_share: [f64; 2],
}

impl BallVisibility {
    /// The least edge share for a ball to count as seen in a camera: a
    /// quarter of its outline fixes its centre to a fraction of a pixel.
    pub const MIN_SHARE: f64 = 0.25;

    /// Whether the ball was seen in at least one camera.
    pub fn visible(&self) -> bool {
        self.edge_share.iter().any(|&s| s >= Self::MIN_SHARE)
    }
}

/// Which refiner runs after an estimator's search (`--refine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RefineMethod {
    /// No refinement: the search's pose is reported.
    None,
    /// [`EdgeRefiner`] with its default settings.
    #[default]
    Edges,
}

impl RefineMethod {
    /// The names `--refine` takes.
    pub const NAMES: [&'static str; 2] = ["none", "edges"];

    /// The method's name as `--refine` spells it.
    pub fn name(self) -> &'static str {
        match self {
            RefineMethod::None => "none",
            RefineMethod::Edges => "edges",
        }
    }

    /// The refiner for `rig` and `marker`, if any.
    pub fn build(self, rig: &StereoRig, marker: &MarkerModel) -> Option<Box<dyn Refiner>> {
        match self {
            RefineMethod::None => None,
            RefineMethod::Edges => Some(Box::new(EdgeRefiner::new(
                rig,
                marker,
                EdgeConfig::default(),
            ))),
        }
    }
}

impl FromStr for RefineMethod {
    type Err = ConfigError;

    fn from_str(s: &str) -> Result<Self, ConfigError> {
        match s {
            "none" => Ok(RefineMethod::None),
            "edges" => Ok(RefineMethod::Edges),
            _ => Err(ConfigError::new(
                "refinement.method",
                format!("must be one of none, edges, got {s:?}"),
            )),
        }
    }
}

/// When the estimator keeps a refined pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefinementPolicy {
    /// How far Eq. (1) at the refined pose may fall below the search's best
    /// and the refined pose still be kept: Eq. (1) moves in steps of one
    /// sample point (1/144 with three balls of 48 points in two images), and
    /// the search's best is the maximum of many evaluations on that
    /// staircase, so a better pose may lose several points.
    pub tolerance: f64,
}

impl Default for RefinementPolicy {
    /// Forty sample points of the shipped pattern on the default marker (of
    /// 144 in two images), less than one ball's 48: a refinement that takes
    /// a ball off its image (fitted to another object's edge) loses more.
    /// The search maximises Eq. (1) on the class maps, so its best gene
    /// scores above the true pose wherever the maps miss part of a ball:
    /// on clear-water renders by 2–10 points, but a ball lit from one side
    /// keeps its hue only on the lit half, and on stereo pairs from a
    /// second renderer (`tools/second_renderer`: a hard Lambert terminator;
    /// clear to harbour water) the
    /// sub-pixel poses RM-GA's best outscored by 17–36 points were 3–45
    /// times closer to the truth (0.1–1.3 mm against 1.5–15 mm). With 16
    /// points, as before, they were rejected.
    fn default() -> Self {
        RefinementPolicy {
            tolerance: 40.0 / 144.0,
        }
    }
}

impl RefinementPolicy {
    /// Checks the tolerance.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.tolerance.is_finite() && (0.0..=2.0).contains(&self.tolerance) {
            Ok(())
        } else {
            Err(ConfigError::new(
                "refinement.tolerance",
                format!("must be in [0, 2], got {}", self.tolerance),
            ))
        }
    }

    /// Whether a refined pose of Eq. (1) fitness `refined` is kept over the
    /// search's best of fitness `searched`.
    pub fn keeps(&self, searched: f64, refined: f64) -> bool {
        refined >= searched - self.tolerance
    }
}

/// What the refinement stage did on a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Refinement {
    /// No refiner is configured, or the frame had no detection to refine.
    #[default]
    NotRun,
    /// The refiner had no better pose.
    Declined,
    /// The refined pose is the reported one.
    Accepted,
    /// The refined pose lost too much Eq. (1) fitness: the search's is reported.
    Rejected,
}
