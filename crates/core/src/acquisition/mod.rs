//! Acquisition: how the search finds the marker before Eq. (1) can see it,
//! and finds it again when it is lost. seadock's addition to the paper's
//! RM-GA, in two parts that can each be turned off ([`AcquisitionConfig::paper`]
//! turns off both):
//!
//! - **Seeding** ([`seeding`]): each frame, one pose hypothesis from the colour
//!   blobs of both images, triangulated and aligned to the model, joins the
//!   population; the GA keeps it only if Eq. (1) ranks it best.
//! - **Coarse to fine** ([`CoarseToFine`]): Eq. (1) rewards a model ball only
//!   where it overlaps its image, a basin about two ball radii wide. While the
//!   search has no fix it therefore runs on Eq. (1) at coarser scales, the
//!   class maps dilated by a few radii (64, 24, 8 px), moving one scale finer
//!   each time the fitness there reaches [`AcquisitionConfig::promotion_fitness`],
//!   and back to the coarsest when the fitness on Eq. (1) itself falls below
//!   the detection threshold on a new frame (re-acquisition).
//!
//! [`PreparedFrame`] holds what acquisition derives from a frame once: its
//! dilated scales (made on first use) and its blob hypothesis.

pub mod seeding;

use std::sync::OnceLock;

use crate::error::ConfigError;
use crate::geometry::MarkerPose;
use crate::vision::{ScaledFrame, StereoFrame};

pub use seeding::{Blob, Seeder, kabsch};

/// The default scales of the coarse-to-fine acquisition: dilation radii in
/// pixels, coarsest first.
pub const COARSE_SCALES_PX: [u32; 3] = [64, 24, 8];

/// The fitness at a coarse scale from which the search moves to the next
/// finer one.
pub const PROMOTION_FITNESS: f64 = 0.8;

/// How the estimator acquires the marker.
#[derive(Debug, Clone, PartialEq)]
pub struct AcquisitionConfig {
    /// Whether each frame adds a blob-triangulated pose to the population.
    pub seeding: bool,
    /// Dilation radii of the coarse scales, coarsest first; empty: Eq. (1)
    /// alone from the start, as the paper.
    pub coarse_scales_px: Vec<u32>,
    /// The fitness at a coarse scale that moves the search one scale finer.
    pub promotion_fitness: f64,
    /// Whether a frame on which the fitness at the finest scale is below the
    /// detection threshold sends the search back to the coarsest scale.
    pub reacquire: bool,
}

impl Default for AcquisitionConfig {
    /// seadock's: seeding, the scales of [`COARSE_SCALES_PX`], promotion at
    /// [`PROMOTION_FITNESS`], re-acquisition on.
    fn default() -> Self {
        AcquisitionConfig {
            seeding: true,
            coarse_scales_px: COARSE_SCALES_PX.to_vec(),
            promotion_fitness: PROMOTION_FITNESS,
            reacquire: true,
        }
    }
}

impl AcquisitionConfig {
    /// The paper's RM-GA alone: no seeding, Eq. (1) from the start.
    pub fn paper() -> Self {
        AcquisitionConfig {
            seeding: false,
            coarse_scales_px: Vec::new(),
            ..AcquisitionConfig::default()
        }
    }

    /// Checks the promotion fitness and the scales.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.promotion_fitness.is_finite() && (-1.0..=1.0).contains(&self.promotion_fitness)) {
            return Err(ConfigError::new(
                "acquisition.promotion_fitness",
                format!("must be in [-1, 1], got {}", self.promotion_fitness),
            ));
        }
        if self.coarse_scales_px.contains(&0) {
            return Err(ConfigError::new(
                "acquisition.coarse_scales_px",
                "a dilation radius of 0 is Eq. (1) itself, not a coarse scale",
            ));
        }
        Ok(())
    }
}

/// Where the coarse-to-fine search stands: at one of the coarse scales, or at
/// Eq. (1) itself (the fine scale).
///
/// ```
/// use seadock_core::acquisition::CoarseToFine;
/// let mut c2f = CoarseToFine::new(&[64, 8], 0.8, true);
/// assert_eq!(c2f.promotion_target(), Some(0.8));
/// assert_eq!(c2f.dilation_px(), 64);
/// assert!(c2f.promote() && c2f.promote());
/// assert!(c2f.is_fine() && c2f.dilation_px() == 0);
/// assert_eq!(c2f.promotion_target(), None);
/// assert!(c2f.lost(), "back to the coarsest scale");
/// assert_eq!(c2f.dilation_px(), 64);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseToFine {
    scales: Vec<u32>,
    /// Index into `scales`; `scales.len()` is Eq. (1) itself.
    level: usize,
    promotion_fitness: f64,
    reacquire: bool,
}

impl CoarseToFine {
    /// A schedule over the dilation radii `scales_px`, coarsest first, that
    /// starts at the coarsest and moves finer at `promotion_fitness`;
    /// `reacquire`: whether [`CoarseToFine::lost`] goes back to the coarsest.
    pub fn new(scales_px: &[u32], promotion_fitness: f64, reacquire: bool) -> Self {
        CoarseToFine {
            scales: scales_px.to_vec(),
            level: 0,
            promotion_fitness,
            reacquire,
        }
    }

    /// The schedule of a configuration.
    pub fn from_config(config: &AcquisitionConfig) -> Self {
        Self::new(
            &config.coarse_scales_px,
            config.promotion_fitness,
            config.reacquire,
        )
    }

    /// The fitness at which the search at the current scale is done and
    /// moves finer; `None` at Eq. (1) itself.
    pub fn promotion_target(&self) -> Option<f64> {
        (!self.is_fine()).then_some(self.promotion_fitness)
    }

    /// The dilation radii, coarsest first.
    pub fn scales_px(&self) -> &[u32] {
        &self.scales
    }

    /// The current scale's dilation radius; 0 at Eq. (1) itself.
    pub fn dilation_px(&self) -> u32 {
        self.scales.get(self.level).copied().unwrap_or(0)
    }

    /// Whether the search is on Eq. (1) itself.
    pub fn is_fine(&self) -> bool {
        self.level == self.scales.len()
    }

    /// Moves one scale finer; `false` (and no move) at the finest.
    pub fn promote(&mut self) -> bool {
        let moved = !self.is_fine();
        self.level += moved as usize;
        moved
    }

    /// The marker was lost at the finest scale: back to the coarsest, when
    /// there are coarse scales and re-acquisition is on. Whether it moved.
    pub fn lost(&mut self) -> bool {
        let moved = self.is_fine() && !self.scales.is_empty() && self.reacquire;
        if moved {
            self.level = 0;
        }
        moved
    }
}

/// A stereo frame prepared once for any number of searches: its hue-class
/// maps with their dilated scales, and its blob hypothesis, each made on
/// first use and shared between threads (an experiment replays one frame in
/// many trials; a still pair is one frame however long it is searched).
#[derive(Debug)]
pub struct PreparedFrame {
    scaled: ScaledFrame,
    hypothesis: OnceLock<Option<MarkerPose>>,
}

impl PreparedFrame {
    /// The frame with room for the given dilation radii.
    pub fn new(frame: StereoFrame, dilations_px: &[u32]) -> Self {
        PreparedFrame {
            scaled: ScaledFrame::new(frame, dilations_px),
            hypothesis: OnceLock::new(),
        }
    }

    /// The frame and its scales.
    pub fn scales(&self) -> &ScaledFrame {
        &self.scaled
    }

    /// The frame itself (Eq. (1)'s scale).
    pub fn fine(&self) -> &StereoFrame {
        self.scaled.fine()
    }

    /// Makes every scale and the hypothesis now (before sharing the frame
    /// between searches).
    pub fn precompute(&self, seeder: Option<&mut Seeder>) {
        self.scaled.precompute();
        if let Some(seeder) = seeder {
            self.hypothesis(seeder);
        }
    }

    /// The seeder's hypothesis for this frame, found on the first call.
    pub fn hypothesis(&self, seeder: &mut Seeder) -> Option<MarkerPose> {
        *self
            .hypothesis
            .get_or_init(|| seeder.hypothesis(self.scaled.fine()))
    }

    /// The maps and scales, to be refilled with a new frame: the hypothesis
    /// is forgotten.
    pub(crate) fn refill(&mut self) -> &mut ScaledFrame {
        self.hypothesis = OnceLock::new();
        &mut self.scaled
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_promotes_to_eq1_and_goes_back_when_lost() {
        let mut c2f = CoarseToFine::new(&COARSE_SCALES_PX, PROMOTION_FITNESS, true);
        assert_eq!(c2f.dilation_px(), 64);
        assert!(!c2f.lost(), "not lost while still acquiring");
        let radii: Vec<u32> =
            std::iter::from_fn(|| c2f.promote().then(|| c2f.dilation_px())).collect();
        assert_eq!(radii, [24, 8, 0]);
        assert!(!c2f.promote(), "nothing finer than Eq. (1)");
        assert!(c2f.lost());
        assert_eq!(c2f.dilation_px(), 64);
    }

    #[test]
    fn without_reacquisition_or_scales_a_lost_marker_stays_at_eq1() {
        let mut off = CoarseToFine::new(&COARSE_SCALES_PX, PROMOTION_FITNESS, false);
        while off.promote() {}
        assert!(!off.lost());
        assert!(off.is_fine());
        let mut paper = CoarseToFine::new(&[], PROMOTION_FITNESS, true);
        assert!(paper.is_fine() && !paper.lost() && paper.dilation_px() == 0);
    }

    #[test]
    fn bad_configurations_name_their_field() {
        let zero = AcquisitionConfig {
            coarse_scales_px: vec![24, 0],
            ..AcquisitionConfig::default()
        };
        assert_eq!(
            zero.validate().unwrap_err().field,
            "acquisition.coarse_scales_px"
        );
        let nan = AcquisitionConfig {
            promotion_fitness: f64::NAN,
            ..AcquisitionConfig::default()
        };
        assert_eq!(
            nan.validate().unwrap_err().field,
            "acquisition.promotion_fitness"
        );
    }
}
