//! The marker through 10 FTU water at 0.35–0.6 m, the range the paper
//! docked at in such water (section 6): the balls keep 5–20 levels of
//! contrast to the veiling light, blurred over ten pixels and more, which
//! only the means of flat neighbourhoods lift out of the sensor noise.
//! Plain and cluttered scenes (open water, growth, floats, occluders,
//! particles, JPEG), and cluttered scenes without the marker.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, SearchSpace};
use seadock_sim::{PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer};

/// Per seeded frame: whether RM-GA detected the marker and its worst ball's
/// centre error, mm.
fn run(cluttered: bool, show_marker: bool, seeds: std::ops::Range<u64>) -> Vec<(bool, f64)> {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let scene = SceneConfig {
        water: "10ftu".parse().unwrap(),
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let randomizer = SceneRandomizer::new(scene);
    let sampler = PoseSampler {
        x_mm: [350.0, 600.0],
        ..PoseSampler::default()
    };
    seeds
        .map(|seed| {
            let truth: MarkerPose =
                sampler.sample(&mut Pcg64Mcg::seed_from_u64(seed), &rig, &marker);
            let options = RenderOptions {
                show_marker,
                ..RenderOptions::default()
            };
            let pair = if cluttered {
                let s = randomizer.scene(seed, &truth, &rig, &marker);
                renderer
                    .render_scene(&truth, &options, &s.frame, seed)
                    .unwrap()
            } else {
                renderer.render(&truth, &options, seed)
            };
            let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
            let mut est = PoseEstimator::new(
                rig.clone(),
                marker.clone(),
                EstimatorConfig::default(),
                solver,
            )
            .unwrap();
            let e = est
                .track(&pair.left, &pair.right, Budget::Iterations(1500))
                .unwrap();
            (e.detected, marker.worst_ball_distance_mm(&e.pose, &truth))
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Plain scenes meet issue 7's target (≥ 90 % detected, median ≤ 8 mm);
/// cluttered ones are held to what they reach now (occluders and growth
/// across blurred balls: a median of 12 mm), a guard against regressions,
/// not the target. (Frame 1 counted as found until a gene with a ball on
/// nothing was no longer reported: it was 84 mm off.)
#[test]
fn ten_ftu_at_working_range_is_seen_and_placed_within_millimetres() {
    for (cluttered, least, bound_mm) in [(false, 8, 8.0), (true, 6, 15.0)] {
        let frames = run(cluttered, true, 0..8);
        let found: Vec<f64> = frames.iter().filter(|f| f.0).map(|f| f.1).collect();
        let errors: Vec<String> = frames.iter().map(|f| format!("{:?}", f)).collect();
        eprintln!(
            "cluttered {cluttered}: {}/8 detected: {}",
            found.len(),
            errors.join(" ")
        );
        assert!(
            found.len() >= least,
            "cluttered {cluttered}: {}/8",
            found.len()
        );
        let m = median(found);
        assert!(
            m <= bound_mm,
            "cluttered {cluttered}: median worst-ball error {m:.2} mm"
        );
    }
}

#[test]
fn ten_ftu_clutter_without_the_marker_is_no_detection() {
    let frames = run(true, false, 100..106);
    assert!(frames.iter().all(|f| !f.0), "{frames:?}");
}
