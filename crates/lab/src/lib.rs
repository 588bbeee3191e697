//! The paper's parameter experiments (section 5): the static tank scene of
//! section 5.1, the generations RM-GA completes per control period (Fig. 8)
//! and the sweep over population, selection and mutation rate (section 5.3,
//! Figs. 9–14, Tables 1–2).
//!
//! The modules, each using only those before it: [`error`] (the
//! experiments' [`Error`], naming the directory, file or field), [`stats`]
//! (quartiles with non-converged trials, Mann–Whitney), [`plot`] (the
//! generic drawing helpers and the figures of the core's records),
//! [`generations`] (Fig. 8 and its measurement) and [`sweep`] (section 5.3
//! from configuration to report); [`TankScene`] and [`FPS`], here at the
//! root, are what the last two share. The experiments' figures live beside
//! their data.

pub mod error;
mod files;
pub mod generations;
pub mod plot;
pub mod robustness;
pub mod stats;
pub mod sweep;

pub use error::{Error, Result};

use nalgebra::Vector3;
use rayon::prelude::*;

use seadock_core::acquisition::PreparedFrame;
use seadock_core::camera::StereoRig;
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_core::vision::{StereoFrame, Vision};
use seadock_sim::{RenderOptions, Renderer, SceneConfig};

/// Frames per second of the paper's cameras (NTSC): one frame per 33 ms period.
pub const FPS: f64 = 30.0;

/// Section 5.1's static environment: the paper's rig in clear tank water, the
/// marker 415 mm ahead of the cameras and 10 mm below them (130 mm and 120 mm
/// above the tank floor), facing them. Successive frames differ only by
/// sensor noise, the paper's "dynamic images". Another water or light is
/// another [`SceneConfig`].
#[derive(Debug, Clone)]
pub struct TankScene {
    /// The rig.
    pub rig: StereoRig,
    /// The marker.
    pub marker: MarkerModel,
    /// The marker's pose, Σ_M in Σ_H.
    pub pose: MarkerPose,
    /// The station, water and lighting around the marker.
    pub scene: SceneConfig,
}

impl Default for TankScene {
    fn default() -> Self {
        TankScene {
            rig: StereoRig::paper(),
            marker: MarkerModel::default(),
            pose: MarkerPose::from_parts(
                Vector3::new(415.0, 0.0, 10.0),
                rotation_from_rpy_deg(0.0, 0.0, 0.0),
            ),
            scene: SceneConfig::default(),
        }
    }
}

impl TankScene {
    /// `n` frames rendered with noise seeds `seed, seed + 1, …` and prepared
    /// into hue-class maps with their dilations by `coarse_scales_px`, ready to
    /// be replayed by many trials.
    pub fn frames(&self, n: usize, seed: u64, coarse_scales_px: &[u32]) -> Vec<PreparedFrame> {
        let renderer = Renderer::new(self.rig.clone(), self.marker.clone(), &self.scene);
        let vision = Vision::new(&self.rig, &self.marker);
        (0..n)
            .into_par_iter()
            .map(|i| {
                let pair = renderer.render(
                    &self.pose,
                    &RenderOptions::default(),
                    seed.wrapping_add(i as u64),
                );
                let mut frame = StereoFrame::for_rig(&self.rig);
                vision
                    .prepare(&pair.left, &pair.right, &mut frame)
                    .expect("rendered images have the rig's size");
                let prepared = PreparedFrame::new(frame, coarse_scales_px);
                prepared.precompute(None);
                prepared
            })
            .collect()
    }
}
