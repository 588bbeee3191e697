//! Acquisition: how the search finds the marker before Eq. (1) can see it,
//! and finds it again when it is lost. seadock's addition to the paper's
//! RM-GA, in two parts that can each be turned off ([`AcquisitionConfig::paper`]
//! turns off both):
//!
//! - **Seeding** ([`seeding`]): each frame, a few pose hypotheses from the colour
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
//! dilated scales (made on first use) and its blob hypotheses.

pub mod seeding;

use std::sync::OnceLock;

use crate::error::ConfigError;
use crate::fitness::FitnessModel;
use crate::geometry::{MarkerPose, PoseParams};
use crate::vision::{ScaledFrame, StereoFrame};

pub use seeding::{Blob, HYPOTHESES, HYPOTHESIS_POOL, Seeder, kabsch};

/// The default scales of the coarse-to-fine acquisition: dilation radii in
/// pixels, coarsest first.
pub const COARSE_SCALES_PX: [u32; 3] = [64, 24, 8];

/// The fitness at a coarse scale from which the search moves to the next
/// finer one.
pub const PROMOTION_FITNESS: f64 = 0.8;

/// The share of an image above which one class at a coarse scale is taken
/// for a flood (open water in a ball's colour, a large object of it) and the
/// scale is skipped. A 40 mm ball at 350 mm dilated by 64 px covers an
/// eighth of a 640×480 image.
pub const FLOOD_SHARE: f64 = 0.3;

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
    /// A coarse scale on which one class covers more than this share of
    /// either image is skipped: there it would match everywhere, and the
    /// search would settle on the flood instead of the marker.
    pub flood_share: f64,
}

impl Default for AcquisitionConfig {
    /// seadock's: seeding, the scales of [`COARSE_SCALES_PX`], promotion at
    /// [`PROMOTION_FITNESS`], re-acquisition on, flooded scales skipped at
    /// [`FLOOD_SHARE`].
    fn default() -> Self {
        AcquisitionConfig {
            seeding: true,
            coarse_scales_px: COARSE_SCALES_PX.to_vec(),
            promotion_fitness: PROMOTION_FITNESS,
            reacquire: true,
            flood_share: FLOOD_SHARE,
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
        if !(self.flood_share.is_finite() && self.flood_share > 0.0 && self.flood_share <= 1.0) {
            return Err(ConfigError::new(
                "acquisition.flood_share",
                format!("must be in (0, 1], got {}", self.flood_share),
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
    flood_share: f64,
}

impl CoarseToFine {
    /// A schedule over the dilation radii `scales_px`, coarsest first, that
    /// starts at the coarsest and moves finer at `promotion_fitness`;
    /// `reacquire`: whether [`CoarseToFine::lost`] goes back to the coarsest.
    /// Scales flood above [`FLOOD_SHARE`].
    pub fn new(scales_px: &[u32], promotion_fitness: f64, reacquire: bool) -> Self {
        CoarseToFine {
            scales: scales_px.to_vec(),
            level: 0,
            promotion_fitness,
            reacquire,
            flood_share: FLOOD_SHARE,
        }
    }

    /// The schedule of a configuration.
    pub fn from_config(config: &AcquisitionConfig) -> Self {
        CoarseToFine {
            flood_share: config.flood_share,
            ..Self::new(
                &config.coarse_scales_px,
                config.promotion_fitness,
                config.reacquire,
            )
        }
    }

    /// Moves past every coarse scale, from the current one on, at which one
    /// class floods either image of `frame`; whether it moved. With every
    /// coarse scale flooded the search is on Eq. (1) alone, as without the
    /// schedule: coarse to fine never makes the search worse than that.
    pub fn skip_flooded(&mut self, frame: &PreparedFrame) -> bool {
        let mut moved = false;
        while !self.is_fine() && frame.largest_class_share(self.dilation_px()) > self.flood_share {
            moved |= self.promote();
        }
        moved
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
/// maps with their dilated scales, and its blob hypotheses, each made on
/// first use and shared between threads (an experiment replays one frame in
/// many trials; a still pair is one frame however long it is searched).
#[derive(Debug)]
pub struct PreparedFrame {
    scaled: ScaledFrame,
    hypotheses: OnceLock<Vec<MarkerPose>>,
    /// Per coarse scale, the largest share of an image one class covers.
    class_shares: Vec<(u32, OnceLock<f64>)>,
}

impl PreparedFrame {
    /// The frame with room for the given dilation radii.
    pub fn new(frame: StereoFrame, dilations_px: &[u32]) -> Self {
        PreparedFrame {
            scaled: ScaledFrame::new(frame, dilations_px),
            hypotheses: OnceLock::new(),
            class_shares: dilations_px.iter().map(|&d| (d, OnceLock::new())).collect(),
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

    /// Makes every scale and the hypotheses (of an acquisition, with the
    /// completions of two balls) now, before sharing the frame between
    /// searches.
    pub fn precompute(&self, seeder: Option<(&mut Seeder, &FitnessModel)>) {
        self.scaled.precompute();
        if let Some((seeder, model)) = seeder {
            self.hypotheses(seeder, model, true);
        }
    }

    /// The largest share of either image that one class covers at the scale
    /// of dilation `dilation_px`, found on the first call for that scale.
    pub fn largest_class_share(&self, dilation_px: u32) -> f64 {
        let share = || {
            let maps = self.scaled.at(dilation_px);
            maps.left
                .largest_class_share()
                .max(maps.right.largest_class_share())
        };
        match self.class_shares.iter().find(|(d, _)| *d == dilation_px) {
            Some((_, cell)) => *cell.get_or_init(share),
            None => share(),
        }
    }

    /// The seeder's hypotheses for this frame (up to [`HYPOTHESES`]), best
    /// by `model`'s Eq. (1) first ([`Seeder::ranked`], with the completions
    /// of two balls if `complete`), found on the first call.
    pub fn hypotheses(
        &self,
        seeder: &mut Seeder,
        model: &FitnessModel,
        complete: bool,
    ) -> &[MarkerPose] {
        self.hypotheses.get_or_init(|| {
            let fine = self.scaled.fine();
            seeder.ranked(fine, HYPOTHESES, complete, |pose| {
                model.evaluate(fine, &PoseParams::from_pose(pose))
            })
        })
    }

    /// The maps and scales, to be refilled with a new frame: the hypotheses
    /// is forgotten.
    pub(crate) fn refill(&mut self) -> &mut ScaledFrame {
        self.hypotheses = OnceLock::new();
        for (_, cell) in &mut self.class_shares {
            cell.take();
        }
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

    /// A 64×48 frame with ball `bit` on the first `rows` rows of the left map.
    fn frame_with_rows(bit: u32, rows: usize) -> PreparedFrame {
        use crate::vision::HueClassMap;
        let mut data = vec![0u8; 64 * 48];
        data[..64 * rows].fill(1 << bit);
        let left = HueClassMap::from_data(64, 48, data).unwrap();
        let right = HueClassMap::new(64, 48);
        PreparedFrame::new(StereoFrame { left, right }, &[8, 2])
    }

    #[test]
    fn flooded_scales_are_skipped_and_others_kept() {
        // Four rows of 48: 8 % at Eq. (1), 8 / 48 after dilating by 2 px,
        // a quarter after 8 px: under the flood share.
        let small = frame_with_rows(2, 4);
        let mut c2f = CoarseToFine::new(&[8, 2], PROMOTION_FITNESS, true);
        assert!(!c2f.skip_flooded(&small));
        assert_eq!(c2f.dilation_px(), 8);
        // Twelve rows: a quarter at 2 px (kept), 20 / 48 at 8 px (skipped).
        let half = frame_with_rows(2, 12);
        assert!(half.largest_class_share(8) > FLOOD_SHARE);
        assert!(c2f.skip_flooded(&half));
        assert_eq!(c2f.dilation_px(), 2);
        // Thirty rows flood every scale: Eq. (1) alone.
        let flood = frame_with_rows(0, 30);
        assert!(c2f.skip_flooded(&flood));
        assert!(c2f.is_fine());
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
