//! The synthetic stereo camera: the docking scene rendered for any rig and
//! pose, lit by daylight and lamps and seen through a water medium, with
//! ground truth.
//!
//! [`SceneConfig`] says what surrounds the marker (the station, the
//! [`WaterConfig`] and the [`Lighting`]); a [`Renderer`] draws stereo pairs
//! of it, with every ray's optics asked of a [`Medium`]; [`Trajectory`] and
//! [`PoseSampler`] say where the marker is, and a [`Motion`] plans them into
//! frames that a [`RenderedSequence`] renders one by one. [`dataset`] writes
//! such a sequence to disk with its ground truth (`seadock render`).

pub mod dataset;
mod extras;
mod frames;
mod lighting;
mod randomize;
mod render;
mod scene;
mod trajectory;
pub mod water;

pub use frames::{Motion, PlannedFrame, RenderedSequence};

pub use extras::{
    Caustics, Fouling, FrameScene, PanelFinish, Particle, Role, SceneObject, SensorEffects, Shape,
};
pub use lighting::{Daylight, Lamp, Lighting};
pub use randomize::{
    ObjectRecord, OcclusionRecord, Paint, RandomScene, SceneRandomizer, SceneRecord,
};
pub use render::{RenderError, RenderOptions, Renderer, StereoPair};
pub use scene::{SceneConfig, SceneError, Station};
pub use trajectory::{Keyframe, PoseSampler, TRAJECTORY_CSV_HEADER, Trajectory, fully_visible};
pub use water::{
    ClearWater, JerlovType, Medium, PathOptics, PhysicalWater, Radiance, RadianceImage, Ray,
    UnknownJerlovType, UnknownWater, Veil, WaterConfig,
};
