//! Clear water round a cluttered station (`SceneRandomizer`: panel paint and
//! fouling, open water, floats, hoses, poles, fish, particles, JPEG), the
//! scenes where a float, a hose or growth of a ball's colour, or a panel's
//! edge against the water, can take a ball's place.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, SearchSpace, Termination};
use seadock_sim::{PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer};

/// Per seeded scene: whether RM-GA (the robustness experiment's settings,
/// 1,500 generations) detected the marker, and its worst ball's error, mm.
fn run(seeds: std::ops::Range<u64>) -> Vec<(bool, f64)> {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let scene = SceneConfig::default();
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let randomizer = SceneRandomizer::new(scene);
    seeds
        .map(|seed| {
            let truth =
                PoseSampler::default().sample(&mut Pcg64Mcg::seed_from_u64(seed), &rig, &marker);
            let drawn = randomizer.scene(seed, &truth, &rig, &marker);
            let pair = renderer
                .render_scene(&truth, &RenderOptions::default(), &drawn.frame, seed)
                .unwrap();
            let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
            let mut estimator = PoseEstimator::new(
                rig.clone(),
                marker.clone(),
                EstimatorConfig::default(),
                solver,
            )
            .unwrap();
            let e = estimator
                .estimate(
                    &pair.left,
                    &pair.right,
                    Budget::Iterations(1500),
                    Termination::default(),
                )
                .unwrap();
            (e.detected, marker.worst_ball_distance_mm(&e.pose, &truth))
        })
        .collect()
}

/// Before the seeder ranked its blobs by how ball-like they are and let Eq.
/// (1) choose among its hypotheses, and before the background followed the
/// panel's edge against the water, 9 of these 16 scenes were placed within
/// 2 mm (the rest 4–115 mm off, on a float, a hose or a flood of red over a
/// rusty panel); now 12 (13 before the refinement's stop rules and the
/// best-seed rule of the same build moved one scene, the eleventh, from 0.1
/// to 19 mm).
#[test]
fn most_cluttered_clear_scenes_are_placed_within_two_millimetres() {
    let frames = run(0..16);
    let close = frames.iter().filter(|f| f.0 && f.1 <= 2.0).count();
    let shown: Vec<String> = frames
        .iter()
        .map(|(d, e)| format!("{}{e:.1}", if *d { "" } else { "miss " }))
        .collect();
    eprintln!("within 2 mm: {close}/16: {}", shown.join(" "));
    assert!(close >= 12, "within 2 mm: {close}/16: {}", shown.join(" "));
}
