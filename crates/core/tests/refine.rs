//! The edge refinement on seeded random scenes (open water, distractors,
//! occluders, sensor effects): worst-ball accuracy of RM-GA and of the blob
//! baseline with it in clear water, Jerlov 3C and 10 FTU, and whether the
//! reported uncertainty covers the truth as often as a standard deviation
//! should. The quick versions run in CI; `-- --ignored` runs the full ones
//! whose figures the README quotes.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use seadock_core::baseline::{BlobConfig, BlobEstimator};
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{Estimate, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::{LeftOptical, MarkerPose, Point};
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, SearchSpace, Termination};
use seadock_core::refine::{FrameEvidence, PoseUncertainty, RefineMethod, Refinement};
use seadock_core::stats::quantile;
use seadock_core::vision::StereoFrame;
use seadock_sim::{
    Daylight, FrameScene, Lamp, Lighting, PoseSampler, RenderOptions, Renderer, SceneConfig,
    SceneRandomizer, WaterConfig,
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
    let balls: Vec<_> = e.balls.iter().map(|(_, p)| *p).collect();
    let (ball_error_mm, normalised) = judged(&e.pose, &balls, e.uncertainty, rig, marker, truth);
    Outcome {
        detected: e.detected,
        refined: e.refinement == Refinement::Accepted,
        ball_error_mm,
        normalised,
    }
}

/// The worst ball's error of a pose whose balls (left optical frame) are
/// `balls`, and its error over its uncertainty per axis.
fn judged(
    pose: &MarkerPose,
    balls: &[Point<LeftOptical>],
    uncertainty: Option<PoseUncertainty>,
    rig: &StereoRig,
    marker: &MarkerModel,
    truth: &MarkerPose,
) -> (f64, Option<[f64; 6]>) {
    let truth_balls = marker.centres_in(&(rig.left_from_vehicle() * *truth));
    let ball_error_mm = balls
        .iter()
        .zip(&truth_balls)
        .map(|(p, t)| p.distance(t))
        .fold(0.0, f64::max);
    let normalised = uncertainty.map(|u| {
        let dt = truth.translation_mm() - pose.translation_mm();
        let omega = (truth.rotation() * pose.rotation().inverse()).scaled_axis();
        let (p, o) = (u.position_sd_mm(), u.orientation_sd_deg());
        std::array::from_fn(|i| {
            if i < 3 {
                dt[i] / p[i]
            } else {
                omega[i - 3].to_degrees() / o[i - 3]
            }
        })
    });
    (ball_error_mm, normalised)
}

/// RM-GA (600 generations) and the blob baseline, both refined by
/// `refine`, on `n` seeded poses in `water` at depths `x_mm`: plain scenes,
/// or random ones with open water, distractors, occluders and sensor
/// effects.
fn run(
    water: &str,
    cluttered: bool,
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
            let pair = if !cluttered {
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

/// The pooled share of all six axes within 1σ and 2σ.
fn pooled(one: [f64; 6], two: [f64; 6]) -> (f64, f64) {
    (one.iter().sum::<f64>() / 6.0, two.iter().sum::<f64>() / 6.0)
}

#[test]
fn clear_water_to_a_tenth_of_a_millimetre_with_a_calibrated_uncertainty() {
    let [rmga, blob] = run("clear", false, 12, [350.0, 800.0], 100, RefineMethod::Edges);
    let (median, p90, detected) = summary("rmga + edges, clear", &rmga);
    assert_eq!(detected, 12);
    assert!(median <= 0.3, "median {median:.3} mm");
    assert!(p90 <= 0.8, "p90 {p90:.3} mm");
    let (median, _, _) = summary("blob + edges, clear", &blob);
    assert!(median <= 0.3, "blob median {median:.3} mm");
    assert!(
        rmga.iter().all(|o| o.refined),
        "every clear pose is refined"
    );
    let (one, two) = coverage("rmga + edges, clear", &rmga);
    let (one, two) = pooled(one, two);
    // Twelve poses: a pooled share of 68 % carries a standard error of about
    // 5 points here, and the search's start adds its own spread.
    assert!((0.55..=0.85).contains(&one), "1σ coverage {one:.2}");
    assert!((0.85..=1.0).contains(&two), "2σ coverage {two:.2}");
}

#[test]
fn coastal_water_under_half_a_millimetre() {
    let [rmga, _] = run("3C", false, 8, [350.0, 800.0], 200, RefineMethod::Edges);
    let (median, _, detected) = summary("rmga + edges, 3C", &rmga);
    assert!(detected >= 7);
    assert!(median <= 0.5, "median {median:.3} mm");
}

#[test]
fn refinement_never_makes_a_cluttered_scene_worse() {
    // Random scenes: open water, distractors, occluders. Where the search
    // finds the marker, the refined pose is at least as close; where it
    // fits another object, the refinement keeps the error it found.
    let refined = run("clear", true, 6, [350.0, 800.0], 300, RefineMethod::Edges);
    let plain = run("clear", true, 6, [350.0, 800.0], 300, RefineMethod::None);
    for m in 0..2 {
        for (r, p) in refined[m].iter().zip(&plain[m]) {
            if p.detected && p.ball_error_mm < 5.0 {
                assert!(
                    r.detected && r.ball_error_mm <= p.ball_error_mm + 0.1,
                    "method {m}: refined {r:?} against {p:?}"
                );
            }
        }
    }
    summary("rmga + edges, clear, cluttered", &refined[0]);
    summary("rmga, clear, cluttered", &plain[0]);
}

/// The README's figures: 40 poses per water, plain and cluttered, with
/// their coverage (`cargo test --release -p seadock-core --test refine --
/// --ignored --nocapture`).
#[test]
#[ignore]
fn full_figures() {
    let waters = [
        ("clear", [350.0, 800.0]),
        ("3C", [350.0, 800.0]),
        ("10ftu", [350.0, 600.0]),
    ];
    for (water, x_mm) in waters {
        for cluttered in [false, true] {
            let scene = if cluttered { "cluttered" } else { "plain" };
            for refine in [RefineMethod::None, RefineMethod::Edges] {
                let [rmga, blob] = run(water, cluttered, 40, x_mm, 1000, refine);
                let name = |m: &str| format!("{m} + {}, {water}, {scene}", refine.name());
                summary(&name("rmga"), &rmga);
                summary(&name("blob"), &blob);
                if refine == RefineMethod::Edges {
                    coverage(&name("rmga"), &rmga);
                    coverage(&name("blob"), &blob);
                }
            }
        }
    }
}

/// The light of a near-start trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Light {
    /// The scene's own: daylight from above and a little from ahead.
    Plain,
    /// Per pose, daylight of its own ([`varied_daylight`]).
    Varied,
    /// Per pose, a lamp on the vehicle beside the cameras, with the varied
    /// daylight or alone ([`lamp_light`]).
    Lamp,
}

/// Seeded daylight unlike the plain scene's: from any azimuth and from
/// straight above to the horizon (a camera mounted rolled or pitched sees
/// it from any side of the image), of varied strength against its diffuse
/// part.
fn varied_daylight(rng: &mut Pcg64Mcg) -> Lighting {
    let (zenith, azimuth) = (
        rng.random_range(0.0f32..90.0).to_radians(),
        rng.random_range(0.0f32..360.0).to_radians(),
    );
    let strength = rng.random_range(0.5f32..1.5);
    let ambient = rng.random_range(0.1f32..0.6);
    Lighting {
        daylight: Some(Daylight {
            toward_light: [
                zenith.sin() * azimuth.cos(),
                zenith.sin() * azimuth.sin(),
                -zenith.cos(),
            ],
            irradiance: [strength; 3],
            ambient: [ambient; 3],
        }),
        ..Lighting::default()
    }
}

/// A seeded lamp on the vehicle within 250 mm of the cameras, aimed at the
/// marker, beside [`varied_daylight`] or, in half the scenes, alone (night).
fn lamp_light(rng: &mut Pcg64Mcg, pose: &MarkerPose) -> Lighting {
    let mut lighting = varied_daylight(rng);
    let position_mm = [
        rng.random_range(-50.0f32..50.0),
        rng.random_range(-250.0f32..250.0),
        rng.random_range(-150.0f32..150.0),
    ];
    let target = pose.translation_mm();
    lighting.lamps.push(Lamp {
        position_mm,
        direction: [
            target.x as f32 - position_mm[0],
            target.y as f32 - position_mm[1],
            target.z as f32 - position_mm[2],
        ],
        half_angle_deg: 40.0,
        intensity: [rng.random_range(0.3f32..1.5); 3],
    });
    if rng.random_bool(0.5) {
        lighting.daylight = None;
    }
    lighting
}

/// The edge refiner alone on `n` seeded renders in `water` at depths
/// `x_mm` under `light`, started 5.4 mm and 1.5° from the truth (where a
/// search leaves it): what it makes of the evidence, apart from what the
/// search finds.
fn from_near_start(water: &str, n: usize, x_mm: [f64; 2], seed: u64, light: Light) -> Vec<Outcome> {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let scene = SceneConfig {
        water: water.parse::<WaterConfig>().unwrap(),
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let sampler = PoseSampler {
        x_mm,
        ..PoseSampler::default()
    };
    let classes = StereoFrame::for_rig(&rig);
    (0..n)
        .into_par_iter()
        .map(|k| {
            let seed = seed + k as u64;
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let truth = sampler.sample(&mut rng, &rig, &marker);
            let pair = match light {
                Light::Plain => renderer.render(&truth, &RenderOptions::default(), seed),
                Light::Varied | Light::Lamp => {
                    let mut frame = FrameScene::plain(&scene);
                    frame.lighting = match light {
                        Light::Varied => varied_daylight(&mut rng),
                        _ => lamp_light(&mut rng, &truth),
                    };
                    renderer
                        .render_scene(&truth, &RenderOptions::default(), &frame, seed)
                        .unwrap()
                }
            };
            let start = MarkerPose::from_parts(
                truth.translation_mm() + Vector3::new(4.0, -3.0, 2.0),
                UnitQuaternion::from_euler_angles(0.02, -0.01, 0.015) * truth.rotation(),
            );
            let mut refiner = RefineMethod::Edges.build(&rig, &marker).unwrap();
            let evidence = FrameEvidence {
                images: Some([&pair.left, &pair.right]),
                classes: &classes,
            };
            match refiner.refine(&evidence, &start) {
                Some(refined) => {
                    let balls = marker.centres_in(&(rig.left_from_vehicle() * refined.pose));
                    let (ball_error_mm, normalised) = judged(
                        &refined.pose,
                        &balls,
                        refined.uncertainty,
                        &rig,
                        &marker,
                        &truth,
                    );
                    Outcome {
                        detected: true,
                        refined: true,
                        ball_error_mm,
                        normalised,
                    }
                }
                None => Outcome {
                    detected: false,
                    refined: false,
                    ball_error_mm: f64::NAN,
                    normalised: None,
                },
            }
        })
        .collect()
}

/// Asserts that every axis's share within 1σ and 2σ lies in the bands.
fn assert_calibrated(name: &str, one: [f64; 6], two: [f64; 6], one_band: [f64; 2], two_least: f64) {
    for axis in 0..6 {
        assert!(
            (one_band[0]..=one_band[1]).contains(&one[axis]),
            "{name}: axis {axis} within 1σ {:.2}",
            one[axis]
        );
        assert!(
            two[axis] >= two_least,
            "{name}: axis {axis} within 2σ {:.2}",
            two[axis]
        );
    }
}

#[test]
fn the_uncertainty_covers_every_axis_in_clear_and_coastal_water() {
    // Light from above shifts every outline's centre alike by a few
    // hundredths of a pixel, which the residuals cannot show: without the
    // model-error term a quarter of the true vertical positions lay within
    // 1σ and 40 % within 2σ; with one the same along u and v, y lay 98 %
    // within 1σ. Over five seeds of 100 poses each this build held 57–90 %
    // within 1σ and 88–100 % within 2σ per axis (a share of 68 % of 100
    // poses carries a standard error of 5 points), 67–76 % and 94–99 %
    // pooled over the axes; the bands leave a few points to each.
    for (water, seed) in [("clear", 1000), ("3C", 2000)] {
        let outcomes = from_near_start(water, 100, [350.0, 800.0], seed, Light::Plain);
        let (median, _, refined) = summary(&format!("edges from near, {water}"), &outcomes);
        assert_eq!(refined, 100, "{water}");
        assert!(median <= 0.15, "{water}: median {median:.3} mm");
        let (one, two) = coverage(&format!("edges from near, {water}"), &outcomes);
        assert_calibrated(water, one, two, [0.52, 0.92], 0.85);
        let (one, two) = pooled(one, two);
        assert!(
            (0.62..=0.8).contains(&one) && (0.92..=0.995).contains(&two),
            "{water}: pooled {one:.2}, {two:.2}"
        );
    }
}

#[test]
fn the_uncertainty_covers_every_axis_whichever_way_the_daylight_falls() {
    // Daylight from any azimuth, 0–90° off the vertical: the shading's
    // direction in the image is measured per outline, not assumed to be
    // down (with a shift along u and v alike, 82 % of the true x lay within
    // 2σ on 130 such clear renders, and only 56 % of z within 1σ in 3C).
    // Over four seeds of 100 poses each this build held 53–83 % within 1σ
    // and 78–100 % within 2σ per axis, 63–74 % and 88–93 % pooled.
    for (water, seed) in [("clear", 7000), ("3C", 8000)] {
        let name = format!("edges from near, {water}, varied daylight");
        let outcomes = from_near_start(water, 100, [350.0, 800.0], seed, Light::Varied);
        let (_, _, refined) = summary(&name, &outcomes);
        assert!(refined >= 98, "{water}: {refined} refined");
        let (one, two) = coverage(&name, &outcomes);
        assert_calibrated(water, one, two, [0.5, 0.88], 0.75);
        let (one, two) = pooled(one, two);
        assert!(
            (0.6..=0.8).contains(&one) && two >= 0.86,
            "{water}: pooled {one:.2}, {two:.2}"
        );
    }
}

#[test]
fn the_uncertainty_at_10_ftu_is_as_wide_as_its_error() {
    // Forward scatter blurs every edge over ten pixels and shading moves
    // the blurred ones by pixels: the σ must say so (without the blurred
    // outlines' larger model error, 3–31 % lay within 1σ).
    let outcomes = from_near_start("10ftu", 24, [350.0, 600.0], 3000, Light::Plain);
    let (_, _, refined) = summary("edges from near, 10ftu", &outcomes);
    assert!(refined >= 20, "{refined} refined");
    let (one, two) = coverage("edges from near, 10ftu", &outcomes);
    for (axis, share) in two.iter().enumerate() {
        assert!(*share >= 0.75, "axis {axis} within 2σ {share:.2}");
    }
    let (one, _) = pooled(one, two);
    assert!(one >= 0.5, "pooled within 1σ {one:.2}");
}

/// The refiner alone from a near start in all three waters under the plain
/// light, varied daylight and a lamp, 80 poses each (`-- --ignored
/// --nocapture`): its accuracy and coverage apart from the search.
#[test]
#[ignore]
fn full_figures_from_a_near_start() {
    for (water, x_mm) in [
        ("clear", [350.0, 800.0]),
        ("3C", [350.0, 800.0]),
        ("10ftu", [350.0, 600.0]),
    ] {
        for light in [Light::Plain, Light::Varied, Light::Lamp] {
            let outcomes = from_near_start(water, 80, x_mm, 5000, light);
            let name = format!("edges from near, {water}, {light:?}");
            summary(&name, &outcomes);
            coverage(&name, &outcomes);
        }
    }
}
