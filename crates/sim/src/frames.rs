//! Rendered sequences: which poses a run of frames shows ([`Motion`] planned
//! into [`PlannedFrame`]s) and the frames themselves, rendered one at a time
//! as the [`SequenceFrame`]s any frame source yields ([`RenderedSequence`]).

use std::num::NonZeroUsize;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use seadock_core::camera::StereoRig;
use seadock_core::error::ConfigError;
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::sequence::SequenceFrame;

use crate::render::{RenderOptions, Renderer};
use crate::trajectory::{PoseSampler, Trajectory};
use crate::water::{Medium, WaterConfig};

/// How the marker's pose changes from frame to frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Frames along a trajectory, from its first keyframe on; `frames`
    /// defaults to its duration times the frame rate, and at least one (a
    /// still pose is one frame).
    Trajectory {
        /// The motion.
        trajectory: Trajectory,
        /// How many frames.
        frames: Option<NonZeroUsize>,
    },
    /// `count` independent random poses drawn by `sampler`.
    Random {
        /// How many frames.
        count: NonZeroUsize,
        /// The envelope the poses are drawn from.
        sampler: PoseSampler,
    },
}

/// One frame to render: its time and the marker's pose.
#[derive(Debug, Clone, Copy)]
pub struct PlannedFrame {
    /// The frame's time, seconds from the first frame.
    pub t_s: f64,
    /// The marker's pose, Σ_M in Σ_H.
    pub pose: MarkerPose,
}

impl Motion {
    /// The frames of this motion at `fps` frames per second; random poses are
    /// drawn from `seed` (the same seed, the same poses) so that every ball is
    /// in view of `rig`'s cameras.
    ///
    /// ```
    /// use std::num::NonZeroUsize;
    /// use seadock_core::{camera::StereoRig, marker::MarkerModel};
    /// use seadock_sim::{Motion, Trajectory};
    /// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    /// let approach = Motion::Trajectory { trajectory: Trajectory::Approach, frames: None };
    /// let frames = approach.frames(30.0, 0, &rig, &marker).unwrap();
    /// assert_eq!(frames.len(), 90); // 3 s at 30 fps
    /// assert_eq!(frames[0].pose.translation_mm().x, 800.0);
    /// let five = Motion::Trajectory { trajectory: Trajectory::Approach, frames: NonZeroUsize::new(5) };
    /// assert_eq!(five.frames(30.0, 0, &rig, &marker).unwrap()[4].t_s, 4.0 / 30.0);
    /// assert!(approach.frames(0.0, 0, &rig, &marker).is_err());
    /// ```
    pub fn frames(
        &self,
        fps: f64,
        seed: u64,
        rig: &StereoRig,
        marker: &MarkerModel,
    ) -> Result<Vec<PlannedFrame>, ConfigError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(ConfigError::new(
                "fps",
                format!("{fps}: must be a positive frame rate"),
            ));
        }
        match self {
            Motion::Random { count, sampler } => {
                let mut rng = Pcg64Mcg::seed_from_u64(seed);
                Ok((0..count.get())
                    .map(|i| PlannedFrame {
                        t_s: i as f64 / fps,
                        pose: sampler.sample(&mut rng, rig, marker),
                    })
                    .collect())
            }
            Motion::Trajectory { trajectory, frames } => {
                let start = match trajectory {
                    Trajectory::Keyframes(keys) => match keys.first() {
                        Some(k) => k.t_s,
                        None => return Err(ConfigError::new("trajectory", "no keyframes")),
                    },
                    _ => 0.0,
                };
                let n = frames.map_or_else(
                    || ((trajectory.duration_s() * fps).round() as usize).max(1),
                    NonZeroUsize::get,
                );
                Ok((0..n)
                    .map(|i| {
                        let t_s = i as f64 / fps;
                        PlannedFrame {
                            t_s,
                            pose: trajectory.pose_at(start + t_s),
                        }
                    })
                    .collect())
            }
        }
    }
}

/// Planned frames rendered one at a time, as an iterator of
/// [`SequenceFrame`]s with their true pose; frame `i`'s sensor noise is drawn
/// from `seed + i`, so the same seed gives the same images.
///
/// ```
/// use seadock_core::{camera::StereoRig, marker::MarkerModel};
/// use seadock_sim::{Motion, RenderOptions, RenderedSequence, Renderer, SceneConfig, Trajectory};
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let motion = Motion::Trajectory { trajectory: Trajectory::Approach, frames: std::num::NonZeroUsize::new(2) };
/// let planned = motion.frames(30.0, 0, &rig, &marker).unwrap();
/// let renderer = Renderer::new(rig, marker, &SceneConfig::default());
/// let frames: Vec<_> = RenderedSequence::new(&renderer, planned, RenderOptions::default(), 1).collect();
/// assert_eq!(frames.len(), 2);
/// assert_eq!(frames[1].index, 1);
/// assert!(frames[1].truth.is_some());
/// ```
pub struct RenderedSequence<'a, M: Medium = WaterConfig> {
    renderer: &'a Renderer<M>,
    frames: std::iter::Enumerate<std::vec::IntoIter<PlannedFrame>>,
    options: RenderOptions,
    seed: u64,
}

impl<'a, M: Medium> RenderedSequence<'a, M> {
    /// `frames` rendered by `renderer` with `options`, noise from `seed`.
    pub fn new(
        renderer: &'a Renderer<M>,
        frames: Vec<PlannedFrame>,
        options: RenderOptions,
        seed: u64,
    ) -> Self {
        RenderedSequence {
            renderer,
            frames: frames.into_iter().enumerate(),
            options,
            seed,
        }
    }

    /// The renderer.
    pub fn renderer(&self) -> &'a Renderer<M> {
        self.renderer
    }

    /// The options every frame is rendered with.
    pub fn options(&self) -> &RenderOptions {
        &self.options
    }
}

impl<M: Medium> Iterator for RenderedSequence<'_, M> {
    type Item = SequenceFrame;

    fn next(&mut self) -> Option<SequenceFrame> {
        let (index, frame) = self.frames.next()?;
        let pair = self.renderer.render(
            &frame.pose,
            &self.options,
            self.seed.wrapping_add(index as u64),
        );
        Some(SequenceFrame {
            index,
            t_s: frame.t_s,
            left: pair.left,
            right: pair.right,
            truth: Some(frame.pose),
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        self.frames.size_hint()
    }
}

impl<M: Medium> ExactSizeIterator for RenderedSequence<'_, M> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Keyframe, SceneConfig};

    fn rig_marker() -> (StereoRig, MarkerModel) {
        (StereoRig::paper(), MarkerModel::default())
    }

    #[test]
    fn a_still_pose_is_one_frame_at_time_zero() {
        let (rig, marker) = rig_marker();
        let k = Keyframe {
            t_s: 5.0,
            position_mm: [550.0, -40.0, 30.0],
            rpy_deg: [4.0, 6.0, -15.0],
        };
        let still = Motion::Trajectory {
            trajectory: Trajectory::Still(k),
            frames: None,
        };
        let frames = still.frames(30.0, 0, &rig, &marker).unwrap();
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].t_s, 0.0);
        assert_eq!(frames[0].pose.translation_mm(), k.pose().translation_mm());
    }

    #[test]
    fn keyframes_start_at_their_first_time_and_empty_ones_are_refused() {
        let (rig, marker) = rig_marker();
        let k = |t_s, x| Keyframe {
            t_s,
            position_mm: [x, 0.0, 0.0],
            rpy_deg: [0.0; 3],
        };
        let motion = Motion::Trajectory {
            trajectory: Trajectory::Keyframes(vec![k(10.0, 600.0), k(11.0, 500.0)]),
            frames: None,
        };
        let frames = motion.frames(4.0, 0, &rig, &marker).unwrap();
        let xs: Vec<f64> = frames.iter().map(|f| f.pose.translation_mm().x).collect();
        assert_eq!(xs, [600.0, 575.0, 550.0, 525.0]);
        assert_eq!(frames[3].t_s, 0.75);
        let empty = Motion::Trajectory {
            trajectory: Trajectory::Keyframes(vec![]),
            frames: None,
        };
        let err = empty.frames(30.0, 0, &rig, &marker).unwrap_err();
        assert_eq!(err.field, "trajectory");
    }

    #[test]
    fn random_poses_follow_the_seed() {
        let (rig, marker) = rig_marker();
        let motion = Motion::Random {
            count: NonZeroUsize::new(4).unwrap(),
            sampler: PoseSampler::default(),
        };
        let xs = |seed| -> Vec<f64> {
            let frames = motion.frames(10.0, seed, &rig, &marker).unwrap();
            frames.iter().map(|f| f.pose.translation_mm().x).collect()
        };
        assert_eq!(xs(3), xs(3));
        assert_ne!(xs(3), xs(4));
        assert_eq!(motion.frames(10.0, 3, &rig, &marker).unwrap()[2].t_s, 0.2);
        let err = motion.frames(f64::NAN, 3, &rig, &marker).unwrap_err();
        assert_eq!(err.field, "fps");
    }

    #[test]
    fn rendered_frames_match_the_renderer_with_seed_plus_index() {
        let (rig, marker) = rig_marker();
        let planned = Motion::Trajectory {
            trajectory: Trajectory::Approach,
            frames: NonZeroUsize::new(3),
        }
        .frames(30.0, 0, &rig, &marker)
        .unwrap();
        let renderer = Renderer::new(rig, marker, &SceneConfig::default());
        let options = RenderOptions::default();
        let mut seq = RenderedSequence::new(&renderer, planned.clone(), options, 40);
        assert_eq!(seq.len(), 3);
        let second = seq.nth(1).unwrap();
        assert_eq!(seq.len(), 1);
        let direct = renderer.render(&planned[1].pose, &options, 41);
        assert_eq!((second.left, second.right), (direct.left, direct.right));
        assert_eq!((second.index, second.t_s), (1, planned[1].t_s));
    }
}
