//! The coarse-scale cache: a stereo frame with its dilations, each made once
//! and shared between the searches that replay the frame.

use std::borrow::Cow;
use std::sync::OnceLock;

use super::StereoFrame;

/// A stereo frame with the coarser scales a coarse-to-fine search may ask
/// for: each is the frame dilated by a radius, made on first use (and shared
/// between threads, so that many searches can replay one prepared frame).
#[derive(Debug)]
pub struct ScaledFrame {
    pub(super) fine: StereoFrame,
    coarse: Vec<(u32, OnceLock<StereoFrame>)>,
}

impl ScaledFrame {
    /// The frame with room for the given dilation radii.
    pub fn new(fine: StereoFrame, dilations: &[u32]) -> Self {
        ScaledFrame {
            fine,
            coarse: dilations.iter().map(|&d| (d, OnceLock::new())).collect(),
        }
    }

    /// The frame itself.
    pub fn fine(&self) -> &StereoFrame {
        &self.fine
    }

    /// The frame dilated by `radius` (0: the frame itself); radii not given
    /// to [`ScaledFrame::new`] are dilated afresh each call.
    ///
    /// ```
    /// use std::borrow::Cow;
    /// use seadock_core::camera::StereoRig;
    /// use seadock_core::vision::{ScaledFrame, StereoFrame};
    ///
    /// let frame = ScaledFrame::new(StereoFrame::for_rig(&StereoRig::paper()), &[8]);
    /// // The cached scale is made once and lent out; any other is made afresh.
    /// assert!(matches!(frame.at(8), Cow::Borrowed(_)));
    /// assert!(matches!(frame.at(3), Cow::Owned(_)));
    /// assert_eq!(*frame.at(8), frame.fine().dilated(8));
    /// ```
    pub fn at(&self, radius: u32) -> Cow<'_, StereoFrame> {
        if radius == 0 {
            return Cow::Borrowed(&self.fine);
        }
        match self.coarse.iter().find(|(d, _)| *d == radius) {
            Some((_, cell)) => Cow::Borrowed(cell.get_or_init(|| self.fine.dilated(radius))),
            None => Cow::Owned(self.fine.dilated(radius)),
        }
    }

    /// Makes every scale now (before sharing the frame between searches).
    pub fn precompute(&self) {
        for (d, _) in &self.coarse {
            let _ = self.at(*d);
        }
    }

    /// Replaces the frame, forgetting its dilations.
    pub(super) fn reset(&mut self) {
        for (_, cell) in &mut self.coarse {
            cell.take();
        }
    }
}
