//! The scenes the benchmarks run on (each benchmark uses some of them).

#![allow(dead_code)]

use seadock_core::camera::StereoRig;
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{RenderOptions, Renderer, SceneConfig, StereoPair};

/// The paper's rig and the built-in marker.
pub fn rig_and_marker() -> (StereoRig, MarkerModel) {
    (StereoRig::paper(), MarkerModel::default())
}

/// A pose off-centre and turned: 600 mm ahead, 20 mm to starboard, 30 mm
/// up; roll 3°, pitch −5°, yaw 15°.
pub fn oblique_pose() -> MarkerPose {
    MarkerPose::from_parts(
        nalgebra::Vector3::new(600.0, 20.0, -30.0),
        rotation_from_rpy_deg(3.0, -5.0, 15.0),
    )
}

/// The rendered pair of the marker at `pose`, in clear water.
pub fn render(pose: &MarkerPose) -> StereoPair {
    let (rig, marker) = rig_and_marker();
    Renderer::new(rig, marker, &SceneConfig::default()).render(pose, &RenderOptions::default(), 1)
}
