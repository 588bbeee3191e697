//! The edge refinement on seeded random scenes (open water, distractors,
//! occluders, sensor effects): worst-ball accuracy of RM-GA and of the blob
//! baseline with it in clear water, Jerlov 3C and 10 FTU, and whether the
//! reported uncertainty covers the truth as often as a standard deviation
//! should. The quick versions run in CI; `-- --ignored` runs the full ones
//! whose figures the README quotes.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use seadock_core::baseline::{BlobConfig, BlobEstimator};
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{Estimate, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, SearchSpace, Termination};
use seadock_core::refine::{RefineMethod, Refinement};
use seadock_core::stats::quantile;
use seadock_sim::{
    PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer, WaterConfig,
};

/// One estimate against its truth.
#[derive(Debug, Clone)]
struct Outcome {
    detected: bool,
    refined: bool,
    ball_error_mm: f64,
    /// Truth minus estimate in the uncertainty's parameters, over their
    /// standard deviations, when there is one.
    normalised: Option<[f64; 6]>,
}

fn outcome(e: &Estimate, rig: &StereoRig, marker: &MarkerModel, truth: &MarkerPose) -> Outcome {
    let truth_balls = marker.centres_in(&(rig.left_from_vehicle() * *truth));
    let ball_error_mm = e
        .balls
        .iter()
        .zip(&truth_balls)
        .map(|((_, p), t)| p.distance(t))
        .fold(0.0, f64::max);
    let normalised = e.uncertainty.map(|u| {
        let dt = truth.translation_mm() - e.pose.translation_mm();
        let omega = (truth.rotation() * e.pose.rotation().inverse()).scaled_axis();
        let (p, o) = (u.position_sd_mm(), u.orientation_sd_deg());
        std::array::from_fn(|i| {
            if i < 3 {
                dt[i] / p[i]
            } else {
                omega[i - 3].to_degrees() / o[i - 3]
            }
        })
    });
    Outcome {
        detected: e.detected,
        refined: e.refinement == Refinement::Accepted,
        ball_error_mm,
        normalised,
    }
}

/// RM-GA and the blob baseline, both refined, on `n` seeded random scenes
/// in `water` at depths `x_mm`.
fn run(
    water: &str,
    n: usize,
    x_mm: [f64; 2],
    seed: u64,
    refine: RefineMethod,
) -> [Vec<Outcome>; 2] {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let scene = SceneConfig {
        water: water.parse::<WaterConfig>().unwrap(),
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let randomizer = SceneRandomizer::new(scene.clone());
    let sampler = PoseSampler {
        x_mm,
        ..PoseSampler::default()
    };
    let results: Vec<[Outcome; 2]> = (0..n)
        .into_par_iter()
        .map(|k| {
            let seed = seed + k as u64;
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let truth = sampler.sample(&mut rng, &rig, &marker);
            let pair = if std::env::var("PLAIN").is_ok() {
                renderer.render(&truth, &RenderOptions::default(), seed)
            } else {
                let frame = randomizer.scene(seed, &truth, &rig, &marker);
                renderer
                    .render_scene(&truth, &RenderOptions::default(), &frame.frame, seed)
                    .unwrap()
            };
            let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
            let config = EstimatorConfig {
                refine,
                ..EstimatorConfig::default()
            };
            let mut rmga = PoseEstimator::new(rig.clone(), marker.clone(), config, solver).unwrap();
            let mut blob = BlobEstimator::new(
                rig.clone(),
                marker.clone(),
                BlobConfig {
                    refine,
                    ..BlobConfig::default()
                },
            )
            .unwrap();
            let methods: [&mut dyn PoseMethod; 2] = [&mut rmga, &mut blob];
            methods.map(|m| {
                let e = m
                    .estimate(
                        &pair.left,
                        &pair.right,
                        Budget::Iterations(600),
                        Termination::default(),
                    )
                    .unwrap();
                if std::env::var("STATUS").is_ok() {
                    eprintln!("{:?} f {:.3}", e.refinement, e.fitness);
                }
                outcome(&e, &rig, &marker, &truth)
            })
        })
        .collect();
    [0, 1].map(|m| results.iter().map(|r| r[m].clone()).collect())
}

/// Median and p90 of the worst-ball errors of the detections, their count,
/// and how many were refined.
fn summary(name: &str, outcomes: &[Outcome]) -> (f64, f64, usize) {
    let errors: Vec<f64> = outcomes
        .iter()
        .filter(|o| o.detected)
        .map(|o| o.ball_error_mm)
        .collect();
    let refined = outcomes.iter().filter(|o| o.refined).count();
    let (median, p90) = (
        quantile(&errors, 0.5).unwrap_or(f64::NAN),
        quantile(&errors, 0.9).unwrap_or(f64::NAN),
    );
    eprintln!(
        "{name}: {}/{} detected, {refined} refined, worst-ball error median {median:.3} mm, p90 {p90:.3} mm",
        errors.len(),
        outcomes.len()
    );
    (median, p90, errors.len())
}

/// Share of the axes' normalised errors within 1 and 2 standard deviations.
fn coverage(name: &str, outcomes: &[Outcome]) -> ([f64; 6], [f64; 6]) {
    let all: Vec<[f64; 6]> = outcomes.iter().filter_map(|o| o.normalised).collect();
    let share = |k: f64| -> [f64; 6] {
        std::array::from_fn(|i| {
            all.iter().filter(|z| z[i].abs() <= k).count() as f64 / all.len().max(1) as f64
        })
    };
    let (one, two) = (share(1.0), share(2.0));
    eprintln!(
        "{name}: coverage over {} poses, 1σ {:?}, 2σ {:?}",
        all.len(),
        one.map(|v| (v * 100.0).round()),
        two.map(|v| (v * 100.0).round())
    );
    (one, two)
}

#[test]
#[ignore]
fn explore() {
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12);
    let water = std::env::var("WATER").unwrap_or_else(|_| "clear".into());
    let refine: RefineMethod = std::env::var("REFINE")
        .unwrap_or_else(|_| "edges".into())
        .parse()
        .unwrap();
    let far: f64 = std::env::var("FAR")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(800.0);
    let [rmga, blob] = run(&water, n, [350.0, far], 100, refine);
    summary("rmga", &rmga);
    summary("blob", &blob);
    coverage("rmga", &rmga);
    coverage("blob", &blob);
}

#[test]
#[ignore]
fn debug_direct() {
    use seadock_core::refine::{EdgeConfig, EdgeRefiner, FrameEvidence, Refiner};
    use seadock_core::vision::StereoFrame;
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let water = std::env::var("WATER").unwrap_or_else(|_| "clear".into());
    let scene = SceneConfig {
        water: water.parse::<WaterConfig>().unwrap(),
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let mut refiner = EdgeRefiner::new(&rig, &marker, EdgeConfig::default());
    let classes = StereoFrame::for_rig(&rig);
    for k in 0..8u64 {
        let mut rng = Pcg64Mcg::seed_from_u64(100 + k);
        let truth = PoseSampler {
            x_mm: [350.0, 600.0],
            ..PoseSampler::default()
        }
        .sample(&mut rng, &rig, &marker);
        let pair = renderer.render(&truth, &RenderOptions::default(), k);
        if k == 0 {
            pair.left.save("/tmp/dbg_left.png").unwrap();
        }
        let start = MarkerPose::from_parts(
            truth.translation_mm() + nalgebra::Vector3::new(1.0, -0.8, 0.6),
            nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(0.01, -0.01, 0.005))
                * truth.rotation(),
        );
        let evidence = FrameEvidence {
            images: Some([&pair.left, &pair.right]),
            classes: &classes,
        };
        let err = |p: &MarkerPose| {
            let a = marker.centres_in(&(rig.left_from_vehicle() * *p));
            let b = marker.centres_in(&(rig.left_from_vehicle() * truth));
            a.iter()
                .zip(&b)
                .map(|(a, b)| a.distance(b))
                .fold(0.0, f64::max)
        };
        match refiner.refine(&evidence, &start) {
            None => eprintln!("{k}: declined (start {:.2})", err(&start)),
            Some(r) => eprintln!(
                "{k}: x {:.0} dt {:?} start {:.2} -> {:.3} mm, sd {:?} deg {:?} vis {:?}",
                truth.translation_mm().x,
                (r.pose.translation_mm() - truth.translation_mm())
                    .map(|v| (v * 1000.0).round() / 1000.0)
                    .as_slice()
                    .to_vec(),
                err(&start),
                err(&r.pose),
                r.uncertainty.unwrap().position_sd_mm(),
                r.uncertainty.unwrap().orientation_sd_deg(),
                r.visibility
                    .iter()
                    .map(|v| v.edge_share)
                    .collect::<Vec<_>>()
            ),
        }
    }
}
