//! The blob baseline on rendered pairs in clear water: detection and
//! worst-ball accuracy over seeded random poses, a red distractor that the
//! geometry check must reject, and nothing found without the marker.

use image::{Rgb, RgbImage};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::baseline::{BlobConfig, BlobEstimator};
use seadock_core::camera::{Side, StereoRig};
use seadock_core::estimator::Estimate;
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::stats::quantile;
use seadock_sim::{PoseSampler, RenderOptions, Renderer, SceneConfig};

fn setup() -> (StereoRig, MarkerModel, Renderer, BlobEstimator) {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let blob = BlobEstimator::new(rig.clone(), marker.clone(), BlobConfig::default()).unwrap();
    (rig, marker, renderer, blob)
}

fn worst_ball_error_mm(
    e: &Estimate,
    rig: &StereoRig,
    marker: &MarkerModel,
    truth: &MarkerPose,
) -> f64 {
    let truth = marker.centres_in(&(rig.left_from_vehicle() * *truth));
    e.balls
        .iter()
        .zip(&truth)
        .map(|((_, p), t)| p.distance(t))
        .fold(0.0, f64::max)
}

#[test]
fn thirty_random_poses_in_clear_water_within_a_millimetre() {
    let (rig, marker, renderer, mut blob) = setup();
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let sampler = PoseSampler::default();
    let mut errors = Vec::new();
    let mut detected = 0;
    for k in 0..30 {
        let truth = sampler.sample(&mut rng, &rig, &marker);
        let pair = renderer.render(&truth, &RenderOptions::default(), k);
        let e = blob.estimate(&pair.left, &pair.right).unwrap();
        detected += e.detected as usize;
        errors.push(worst_ball_error_mm(&e, &rig, &marker, &truth));
    }
    let (median, p90) = (
        quantile(&errors, 0.5).unwrap(),
        quantile(&errors, 0.9).unwrap(),
    );
    eprintln!(
        "blob, clear water: {detected}/30 detected, worst-ball error median {median:.3} mm, p90 {p90:.3} mm"
    );
    assert_eq!(detected, 30);
    assert!(median <= 1.0, "median {median:.3} mm");
    assert!(p90 <= 2.0, "p90 {p90:.3} mm");
}

/// Paints a filled disc of `colour` centred at `(u, v)`.
fn disc(img: &mut RgbImage, u: f64, v: f64, radius: f64, colour: [u8; 3]) {
    for y in 0..img.height() {
        for x in 0..img.width() {
            if (x as f64 - u).hypot(y as f64 - v) <= radius {
                img.put_pixel(x, y, Rgb(colour));
            }
        }
    }
}

#[test]
fn a_red_distractor_does_not_move_the_pose() {
    let (rig, marker, renderer, mut blob) = setup();
    let truth = MarkerPose::from_parts(
        nalgebra::Vector3::new(560.0, -30.0, 20.0),
        seadock_core::geometry::rotation_from_rpy_deg(3.0, -5.0, 12.0),
    );
    let red = [205, 25, 30];
    // Where the red ball is imaged, and its apparent radius.
    let ball = marker.centres_in(&(rig.left_from_vehicle() * truth))[0];
    let at = rig.camera(Side::Left).project(&ball).unwrap();
    let radius_px = 600.0 * 20.0 / ball.mm().z;
    // A red disc larger than the ball (the largest red blob) in the left image
    // only, and another in both images at a disparity of 2 m: each is paired
    // or sized into a point that fits no marker.
    let mut pair = renderer.render(&truth, &RenderOptions::default(), 5);
    disc(
        &mut pair.left,
        at.u + 120.0,
        at.v + 90.0,
        1.6 * radius_px,
        red,
    );
    let (u, v) = (at.u - 110.0, at.v - 60.0);
    disc(&mut pair.left, u, v, radius_px, red);
    disc(
        &mut pair.right,
        u - 600.0 * 178.0 / 2000.0,
        v,
        radius_px,
        red,
    );
    let e = blob.estimate(&pair.left, &pair.right).unwrap();
    let error = worst_ball_error_mm(&e, &rig, &marker, &truth);
    assert!(e.detected, "{e:?}");
    assert!(
        error < 1.5,
        "worst-ball error {error:.2} mm with distractors"
    );
    let largest = blob.candidates(Side::Left, &blob.frame().left.clone(), 0);
    assert!(
        largest.len() >= 3,
        "the distractors are red candidates: {largest:?}"
    );
    assert!(
        (largest[0].centre.u - at.u).abs() > 50.0,
        "the largest red blob is a distractor"
    );
}

#[test]
fn without_the_marker_nothing_is_detected() {
    let (rig, marker, renderer, mut blob) = setup();
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let options = RenderOptions {
        show_marker: false,
        ..RenderOptions::default()
    };
    for k in 0..4 {
        let pose = PoseSampler::default().sample(&mut rng, &rig, &marker);
        let pair = renderer.render(&pose, &options, k);
        let e = blob.estimate(&pair.left, &pair.right).unwrap();
        assert!(!e.detected, "false detection: {e:?}");
        assert!(e.fitness.abs() < 0.2);
    }
}
