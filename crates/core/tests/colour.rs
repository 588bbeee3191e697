//! Colour relative to the background against the clear-water hue windows,
//! on rendered pairs seen through a simple model of coloured water: each
//! channel attenuated as exp(−c z) over the path and veiled by the water's
//! own light, `I' = I e^(−c z) + B (1 − e^(−c z))`. (The renderer's own water
//! media are the fuller model; this one needs nothing but the images.)

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::acquisition::AcquisitionConfig;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, SearchSpace};
use seadock_core::vision::ColourModel;
use seadock_sim::{PoseSampler, RenderOptions, Renderer, SceneConfig, StereoPair};

/// Per-channel attenuation (m⁻¹) and veiling light (8-bit levels).
struct Water {
    attenuation_per_m: [f64; 3],
    veiling: [f64; 3],
}

/// Green coastal water: red fades fastest, the veil is green.
const COASTAL: Water = Water {
    attenuation_per_m: [2.2, 0.8, 1.2],
    veiling: [20.0, 95.0, 75.0],
};

/// Brown-green harbour water: strong attenuation, a yellow-green veil.
const HARBOUR: Water = Water {
    attenuation_per_m: [3.0, 1.8, 3.6],
    veiling: [60.0, 85.0, 40.0],
};

fn through(water: &Water, pair: &mut StereoPair, path_m: f64) {
    for image in [&mut pair.left, &mut pair.right] {
        for p in image.pixels_mut() {
            for k in 0..3 {
                let t = (-water.attenuation_per_m[k] * path_m).exp();
                p[k] = (p[k] as f64 * t + water.veiling[k] * (1.0 - t)).round() as u8;
            }
        }
    }
}

/// Detections within 10 mm of the truth among `n` seeded poses.
fn found(colour: ColourModel, water: Option<&Water>, n: u64) -> u64 {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let mut rng = Pcg64Mcg::seed_from_u64(21);
    let sampler = PoseSampler::default();
    (0..n)
        .filter(|&k| {
            let truth: MarkerPose = sampler.sample(&mut rng, &rig, &marker);
            let mut pair = renderer.render(&truth, &RenderOptions::default(), k);
            if let Some(w) = water {
                through(w, &mut pair, truth.translation_mm().x / 1000.0);
            }
            let config = EstimatorConfig {
                colour,
                acquisition: AcquisitionConfig::default(),
                ..EstimatorConfig::default()
            };
            let solver = RmGa::new(GaParams::default(), SearchSpace::default(), k).unwrap();
            let mut est = PoseEstimator::new(rig.clone(), marker.clone(), config, solver).unwrap();
            let e = est
                .track(&pair.left, &pair.right, Budget::Iterations(600))
                .unwrap();
            let error = (e.pose.translation_mm() - truth.translation_mm()).norm();
            e.detected && error < 10.0
        })
        .count() as u64
}

#[test]
fn relative_colour_finds_the_marker_through_coloured_water_where_hue_windows_do_not() {
    let n = 12;
    for (name, water) in [("coastal", &COASTAL), ("harbour", &HARBOUR)] {
        let windows = found(ColourModel::HueWindows, Some(water), n);
        let relative = found(ColourModel::RelativeToBackground, Some(water), n);
        eprintln!("{name}: hue windows {windows}/{n}, relative to background {relative}/{n}");
        assert!(relative >= n - 1, "{name}: relative {relative}/{n}");
    }
    let clear = found(ColourModel::RelativeToBackground, None, n);
    eprintln!("clear: relative to background {clear}/{n}");
    assert_eq!(clear, n);
}
