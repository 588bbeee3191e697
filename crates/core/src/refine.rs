//! The refinement seam: an optional stage after the search that improves its
//! pose on a continuous objective of its own.
//!
//! Eq. (1) counts sample points on whole pixels, so it is piecewise constant
//! in the pose: the search finds a pose within a pixel's worth of the truth,
//! but no further. A refiner reads sub-pixel evidence (edges in the images,
//! the silhouettes of the balls) and minimises a smooth cost over the pose.
//! The estimator scores the refined pose by Eq. (1) and keeps it only if Eq.
//! (1) does not fall by more than [`RefinementPolicy::tolerance`]; a kept pose
//! joins the solver's population, so the next frame starts from it.

use image::RgbImage;

use crate::error::ConfigError;
use crate::geometry::MarkerPose;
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
    /// A pose better than `start` on the refiner's own objective, or `None`
    /// when the evidence cannot improve it.
    fn refine(&mut self, evidence: &FrameEvidence<'_>, start: &MarkerPose) -> Option<MarkerPose>;
}

/// When the estimator keeps a refined pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefinementPolicy {
    /// How far Eq. (1) at the refined pose may fall below the search's best
    /// and the refined pose still be kept: Eq. (1) moves in steps of one
    /// sample point (1/144 with three balls of 48 points in two images), so a
    /// better pose may lose a point or two.
    pub tolerance: f64,
}

impl Default for RefinementPolicy {
    /// Two sample points of the shipped pattern on the default marker.
    fn default() -> Self {
        RefinementPolicy {
            tolerance: 2.0 / 144.0,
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
