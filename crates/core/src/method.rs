//! The estimator interface: what a front end calls, whichever method
//! estimates the pose. RM-GA ([`PoseEstimator`]) searches for a budget; the
//! blob baseline ([`BlobEstimator`]) does a fixed amount of work and ignores
//! the budget. Both report an [`Estimate`] whose fitness is Eq. (1) at the
//! reported pose, so `detected` means the same for both.

use image::RgbImage;

use crate::baseline::BlobEstimator;
use crate::error::Result;
use crate::estimator::{Estimate, PoseEstimator};
use crate::optim::{Budget, Solver, Termination};

/// A way to estimate the marker's pose from stereo pairs.
///
/// ```
/// use seadock_core::baseline::{BlobConfig, BlobEstimator};
/// use seadock_core::camera::StereoRig;
/// use seadock_core::marker::MarkerModel;
/// use seadock_core::method::PoseMethod;
/// use seadock_core::optim::Budget;
///
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let mut method: Box<dyn PoseMethod> =
///     Box::new(BlobEstimator::new(rig, marker, BlobConfig::default())?);
/// let blank = image::RgbImage::new(640, 480);
/// let estimate = method.track(&blank, &blank, Budget::Iterations(10))?;
/// assert_eq!((method.name(), estimate.detected), ("blob", false));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait PoseMethod {
    /// The method's name as the command line's `--method` spells it.
    fn name(&self) -> &'static str;

    /// A still pair: spend up to `budget`, or stop at `termination`.
    fn estimate(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        budget: Budget,
        termination: Termination,
    ) -> Result<Estimate>;

    /// One frame of video, with what the method carries from the frames before.
    fn track(&mut self, left: &RgbImage, right: &RgbImage, budget: Budget) -> Result<Estimate>;
}

impl<S: Solver> PoseMethod for PoseEstimator<S> {
    fn name(&self) -> &'static str {
        "rmga"
    }

    fn estimate(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        budget: Budget,
        termination: Termination,
    ) -> Result<Estimate> {
        self.estimate_still(left, right, budget, termination)
    }

    fn track(&mut self, left: &RgbImage, right: &RgbImage, budget: Budget) -> Result<Estimate> {
        PoseEstimator::track(self, left, right, budget)
    }
}

/// The baseline searches nothing: the budget and termination do not apply.
impl PoseMethod for BlobEstimator {
    fn name(&self) -> &'static str {
        "blob"
    }

    fn estimate(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        _budget: Budget,
        _termination: Termination,
    ) -> Result<Estimate> {
        BlobEstimator::estimate(self, left, right)
    }

    fn track(&mut self, left: &RgbImage, right: &RgbImage, _budget: Budget) -> Result<Estimate> {
        BlobEstimator::estimate(self, left, right)
    }
}
