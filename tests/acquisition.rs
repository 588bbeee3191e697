//! RM-GA alone (no seeding) from a random population on section 5.1's scene:
//! with the coarse-to-fine acquisition nearly every seeded trial reaches the
//! paper's "good" fitness within two frames of 2,000 generations; on Eq. (1)
//! alone far fewer do. (Deterministic: generation budgets and fixed seeds.)

use seadock_core::acquisition::{AcquisitionConfig, COARSE_SCALES_PX};
use seadock_core::estimator::{EstimatorConfig, GOOD_FITNESS, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::optim::{Budget, SearchSpace};
use seadock_lab::TankScene;

fn converged(scales: &[u32], trials: u64) -> usize {
    let scene = TankScene::default();
    let frames = scene.frames(2, 7, scales);
    (0..trials)
        .filter(|&seed| {
            let config = EstimatorConfig {
                acquisition: AcquisitionConfig {
                    seeding: false,
                    coarse_scales_px: scales.to_vec(),
                    ..AcquisitionConfig::default()
                },
                ..EstimatorConfig::default()
            };
            let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
            let mut estimator =
                PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config, solver)
                    .unwrap();
            frames.iter().any(|f| {
                estimator
                    .track_prepared(f, Budget::Iterations(2000))
                    .fitness
                    >= GOOD_FITNESS
            })
        })
        .count()
}

#[test]
fn coarse_to_fine_acquisition_finds_the_marker_where_eq1_alone_often_does_not() {
    let coarse = converged(&COARSE_SCALES_PX, 8);
    let fine_only = converged(&[], 8);
    eprintln!("converged within 2 frames: coarse to fine {coarse}/8, Eq. (1) alone {fine_only}/8");
    assert!(coarse >= 7, "coarse to fine: {coarse}/8");
    assert!(fine_only + 3 <= coarse, "Eq. (1) alone: {fine_only}/8");
}
