//! The synthetic stereo camera: the docking scene rendered for any rig and
//! pose, through a water model, with ground truth.

mod render;
mod trajectory;
mod water;

pub use render::{RenderOptions, Renderer, Station, StereoPair};
pub use trajectory::{Keyframe, PoseSampler, TRAJECTORY_CSV_HEADER, Trajectory, fully_visible};
pub use water::{ClearWater, Radiance, RadianceImage, Water};
