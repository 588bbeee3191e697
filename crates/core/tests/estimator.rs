//! The estimator on rendered pairs: re-acquisition after the marker is lost,
//! the refinement seam's acceptance rule, observers, budgets, and prepared
//! frames searched like fresh ones. (Generation budgets and fixed seeds: the
//! outcomes are deterministic.)

use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use seadock_core::acquisition::AcquisitionConfig;
use seadock_core::camera::{Side, StereoRig};
use seadock_core::estimator::{Estimate, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, Progress, SearchSpace, Stop, Termination};
use seadock_core::refine::{FrameEvidence, RefineMethod, Refined, Refinement, Refiner};
use seadock_core::vision::ColourModel;
use seadock_sim::{RenderOptions, Renderer, SceneConfig, StereoPair};

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> MarkerPose {
    MarkerPose::from_parts(Vector3::new(x, y, z), rotation_from_rpy_deg(3.0, -4.0, yaw))
}

fn render(truth: &MarkerPose, seed: u64) -> StereoPair {
    Renderer::new(
        StereoRig::paper(),
        MarkerModel::default(),
        &SceneConfig::default(),
    )
    .render(truth, &RenderOptions::default(), seed)
}

/// The estimator these tests exercise, by the clear-water hue windows: the
/// mechanics tested here (re-acquisition, refinement, budgets, floods of a
/// ball's colour) are the colour model's inputs, not its work. Nor do they
/// refine: what is tested is the search (the refinement seam has its own
/// refiner below), and a prepared frame has no images to refine on.
fn estimator(acquisition: AcquisitionConfig, seed: u64) -> PoseEstimator {
    let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
    let config = EstimatorConfig {
        colour: ColourModel::HueWindows,
        acquisition,
        refine: RefineMethod::None,
        ..EstimatorConfig::default()
    };
    PoseEstimator::new(StereoRig::paper(), MarkerModel::default(), config, solver).unwrap()
}

fn position_error_mm(e: &Estimate, truth: &MarkerPose) -> f64 {
    (e.pose.translation_mm() - truth.translation_mm()).norm()
}

/// Where the marker is before its loss, and where it reappears, far away.
fn loss_poses() -> (MarkerPose, MarkerPose) {
    (
        pose(450.0, -80.0, 40.0, 10.0),
        pose(700.0, 110.0, -60.0, -15.0),
    )
}

/// The marker at `a` for three frames, hidden for two (the marker is lost),
/// then at `b` for four frames.
fn loss_frames() -> Vec<StereoPair> {
    let (a, b) = loss_poses();
    let renderer = Renderer::new(
        StereoRig::paper(),
        MarkerModel::default(),
        &SceneConfig::default(),
    );
    let hidden = RenderOptions {
        show_marker: false,
        ..RenderOptions::default()
    };
    let shown = RenderOptions::default();
    (0..9)
        .map(|k| match k {
            0..3 => renderer.render(&a, &shown, k),
            3..5 => renderer.render(&a, &hidden, k),
            _ => renderer.render(&b, &shown, 10 + k - 4),
        })
        .collect()
}

/// [`loss_frames`] tracked by an estimator with GA seed `seed`: the
/// estimates at `b`.
fn after_a_loss(frames: &[StereoPair], acquisition: AcquisitionConfig, seed: u64) -> Vec<Estimate> {
    let mut est = estimator(acquisition, seed);
    let budget = Budget::Iterations(400);
    let mut estimates = frames
        .iter()
        .map(|pair| est.track(&pair.left, &pair.right, budget).unwrap());
    for (k, e) in estimates.by_ref().take(5).enumerate() {
        assert_eq!(e.detected, k < 3, "frame {k} at A: {e:?}");
    }
    estimates.collect()
}

#[test]
fn a_lost_marker_is_found_again_where_it_reappears() {
    // RM-GA alone (no seeding), so that finding the marker again is the
    // search's work, not the seeder's: after a loss, re-acquisition sends it
    // back to the coarsest scale (the schedule's own tests check that step).
    // One GA seed proves little either way (RM-GA alone sometimes finds the
    // marker from its old population too, and sometimes not at all in 400
    // generations), so eight.
    let on = AcquisitionConfig {
        seeding: false,
        ..AcquisitionConfig::default()
    };
    let (_, b) = loss_poses();
    let frames = loss_frames();
    let kept = (1..=8)
        .filter(|&seed| {
            let at_b = after_a_loss(&frames, on.clone(), seed);
            let found: Vec<usize> = (1..=at_b.len())
                .filter(|&k| at_b[k - 1].detected && position_error_mm(&at_b[k - 1], &b) < 20.0)
                .collect();
            eprintln!("GA seed {seed}: found at B on frames {found:?}");
            found.first() == Some(&1) && found.len() >= 3
        })
        .count();
    assert!(
        kept >= 6,
        "found on the first frame at B and kept for {kept} of 8 seeds"
    );
}

/// A refiner that proposes a fixed pose and counts its calls.
struct Propose(MarkerPose, Arc<Mutex<u32>>);

impl Refiner for Propose {
    fn refine(&mut self, evidence: &FrameEvidence<'_>, _start: &MarkerPose) -> Option<Refined> {
        assert!(
            evidence.images.is_some(),
            "a tracked frame comes with its images"
        );
        *self.1.lock().unwrap() += 1;
        Some(Refined::pose_only(self.0))
    }
}

#[test]
fn a_refined_pose_is_kept_only_when_eq1_agrees_and_then_seeds_the_next_frame() {
    let truth = pose(520.0, 30.0, -20.0, 12.0);
    let pair = render(&truth, 1);
    let budget = Budget::Iterations(300);

    let calls = Arc::new(Mutex::new(0));
    let mut est = estimator(AcquisitionConfig::default(), 2);
    est.set_refiner(Box::new(Propose(truth, calls.clone())));
    let e = est.track(&pair.left, &pair.right, budget).unwrap();
    assert_eq!(e.refinement, Refinement::Accepted);
    assert!(
        position_error_mm(&e, &truth) < 1e-9,
        "the refined pose is reported"
    );
    // The refined pose joined the population: on the next frame the search
    // starts from it, and keeps at least its fitness.
    let next = est
        .track(&pair.left, &pair.right, Budget::Iterations(1))
        .unwrap();
    assert!(
        next.fitness >= e.fitness - 1e-12,
        "{} < {}",
        next.fitness,
        e.fitness
    );
    assert_eq!(*calls.lock().unwrap(), 2);

    let far = pose(520.0, 60.0, -20.0, 12.0);
    let mut est = estimator(AcquisitionConfig::default(), 2);
    est.set_refiner(Box::new(Propose(far, Arc::new(Mutex::new(0)))));
    let e = est.track(&pair.left, &pair.right, budget).unwrap();
    assert_eq!(e.refinement, Refinement::Rejected);
    assert!(
        position_error_mm(&e, &truth) < 10.0,
        "the search's pose stays: {e:?}"
    );

    // Nothing to refine without a detection.
    let empty = Renderer::new(
        StereoRig::paper(),
        MarkerModel::default(),
        &SceneConfig::default(),
    )
    .render(
        &truth,
        &RenderOptions {
            show_marker: false,
            ..RenderOptions::default()
        },
        1,
    );
    let calls = Arc::new(Mutex::new(0));
    let mut est = estimator(AcquisitionConfig::default(), 2);
    est.set_refiner(Box::new(Propose(truth, calls.clone())));
    let e = est.track(&empty.left, &empty.right, budget).unwrap();
    assert!(!e.detected);
    assert_eq!(e.refinement, Refinement::NotRun);
    assert_eq!(*calls.lock().unwrap(), 0);
}

#[test]
fn observers_see_every_generation_and_budgets_bound_the_work() {
    let truth = pose(600.0, -20.0, 10.0, -8.0);
    let pair = render(&truth, 3);
    let mut est = estimator(AcquisitionConfig::default(), 5);
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    est.set_observer(Box::new(move |ga: &RmGa, p: &Progress| {
        assert_eq!(ga.population().len(), 40);
        log.lock().unwrap().push(p.iterations);
    }));
    let e = est
        .track(&pair.left, &pair.right, Budget::Iterations(50))
        .unwrap();
    assert_eq!(e.generations, 50);
    assert_eq!(*seen.lock().unwrap(), (1..=50).collect::<Vec<u64>>());

    let e = est
        .track(&pair.left, &pair.right, Budget::Evaluations(1000))
        .unwrap();
    assert_eq!(e.stop, Stop::Budget);
    // 40 re-scored on the new frame, then 39 per generation until 1,000.
    assert_eq!(e.generations, (1000 - 40u64).div_ceil(39));
}

#[test]
fn a_prepared_still_pair_is_searched_as_a_fresh_one_and_patience_stops_it() {
    let truth = pose(480.0, 50.0, 30.0, 20.0);
    let pair = render(&truth, 9);
    let termination = Termination {
        patience: Some(200),
        ..Termination::default()
    };
    let budget = Budget::Iterations(5000);
    let fresh = estimator(AcquisitionConfig::default(), 8)
        .estimate_still(&pair.left, &pair.right, budget, termination)
        .unwrap();
    let mut est = estimator(AcquisitionConfig::default(), 8);
    let frame = est.prepare(&pair.left, &pair.right).unwrap();
    let prepared = est.estimate_prepared(&frame, budget, termination);
    assert_eq!(fresh.stop, Stop::Patience);
    assert!(fresh.generations < 5000);
    assert_eq!(
        (
            fresh.pose.translation_mm(),
            fresh.fitness,
            fresh.generations
        ),
        (
            prepared.pose.translation_mm(),
            prepared.fitness,
            prepared.generations
        )
    );
    assert!(position_error_mm(&fresh, &truth) < 5.0, "{fresh:?}");
}

/// Paints everything but a panel around the marker's balls (the balls'
/// bounding box grown by `margin_px`) in the colour of blue open water that
/// falls inside the blue ball's hue window (hue ≈ 215°, saturation 0.7): the
/// station seen against open water.
fn surround_with_water(pair: &mut StereoPair, truth: &MarkerPose, margin_px: f64) {
    let rig = StereoRig::paper();
    let marker = MarkerModel::default();
    for (side, image) in [(Side::Left, &mut pair.left), (Side::Right, &mut pair.right)] {
        let camera = rig.camera(side);
        let to_camera = rig.camera_from_vehicle(side) * *truth;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for ball in marker.balls() {
            let c = to_camera.apply(&ball.center);
            let px = camera.project(&c).unwrap();
            let r = camera.intrinsics().fx * ball.radius_mm() / c.mm().z + margin_px;
            lo = [lo[0].min(px.u - r), lo[1].min(px.v - r)];
            hi = [hi[0].max(px.u + r), hi[1].max(px.v + r)];
        }
        for (x, y, p) in image.enumerate_pixels_mut() {
            let (u, v) = (x as f64, y as f64);
            if u < lo[0] || u > hi[0] || v < lo[1] || v > hi[1] {
                *p = image::Rgb([46, 91, 153]);
            }
        }
    }
}

#[test]
fn coarse_scales_that_flood_are_skipped_so_coarse_to_fine_is_never_worse_than_eq1_alone() {
    let truth = pose(560.0, 20.0, 60.0, 10.0);
    let mut pair = render(&truth, 6);
    surround_with_water(&mut pair, &truth, 40.0);
    let run = |acquisition: AcquisitionConfig| {
        let e = estimator(acquisition, 3)
            .track(&pair.left, &pair.right, Budget::Iterations(300))
            .unwrap();
        (e.pose.translation_mm(), e.fitness, e.evaluations)
    };
    // RM-GA alone (no seeding), so the schedule decides where it searches.
    let c2f = AcquisitionConfig {
        seeding: false,
        ..AcquisitionConfig::default()
    };
    let eq1_alone = AcquisitionConfig {
        coarse_scales_px: Vec::new(),
        ..c2f.clone()
    };
    let no_skipping = AcquisitionConfig {
        flood_share: 1.0,
        ..c2f.clone()
    };
    // Open water in the blue ball's colour covers most of both images, so
    // every coarse scale floods: the search is Eq. (1)'s alone, gene for gene.
    assert_eq!(run(c2f.clone()), run(eq1_alone.clone()));
    // Without skipping it stays at the coarsest scale, where the blue ball
    // scores nothing and the promotion fitness is out of reach.
    let stuck = run(no_skipping);
    assert_ne!(stuck, run(c2f.clone()));
    // On a scene without a flood nothing is skipped, and coarse-to-fine
    // finds the marker from more GA seeds than Eq. (1) alone (one seed
    // proves little: RM-GA alone does not always converge in 300
    // generations).
    let clear = render(&truth, 6);
    let found = |acquisition: &AcquisitionConfig| {
        (1..=8)
            .filter(|&seed| {
                let e = estimator(acquisition.clone(), seed)
                    .track(&clear.left, &clear.right, Budget::Iterations(300))
                    .unwrap();
                e.detected && position_error_mm(&e, &truth) < 10.0
            })
            .count()
    };
    let (with_scales, alone) = (found(&c2f), found(&eq1_alone));
    assert!(
        with_scales >= 3 && with_scales > alone,
        "within 10 mm from {with_scales} of 8 seeds with coarse-to-fine, {alone} by Eq. (1) alone"
    );
}

/// The marker approaching at 15 mm a frame through Jerlov 3C water, then
/// jumping away: a tracking window follows it (the same accuracy as the
/// whole image, a fraction of the pixels classified), and a frame without
/// a detection hands the next frame back to the whole image.
#[test]
fn a_tracking_window_follows_the_marker_and_gives_way_to_the_whole_image_when_it_is_lost() {
    let scene = SceneConfig {
        water: seadock_sim::WaterConfig::Jerlov {
            water_type: seadock_sim::JerlovType::C3,
        },
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(StereoRig::paper(), MarkerModel::default(), &scene);
    let truth = |k: u64| pose(700.0 - 15.0 * k as f64, 60.0 - 2.0 * k as f64, -20.0, 8.0);
    let run = |window: bool| {
        let solver = RmGa::new(GaParams::default(), SearchSpace::default(), 5).unwrap();
        let config = EstimatorConfig {
            tracking_window: window,
            ..EstimatorConfig::default()
        };
        let mut est =
            PoseEstimator::new(StereoRig::paper(), MarkerModel::default(), config, solver).unwrap();
        let mut errors = Vec::new();
        for k in 0..8 {
            let pair = renderer.render(&truth(k), &RenderOptions::default(), 40 + k);
            let e = est
                .track(&pair.left, &pair.right, Budget::Iterations(60))
                .unwrap();
            assert!(e.detected, "frame {k}, window {window}: {e:?}");
            errors.push(worst_ball_error_mm(&e, &truth(k)));
            if window {
                let [l, r] = est.tracking_windows().expect("a window after a detection");
                for (w, side) in [(l, Side::Left), (r, Side::Right)] {
                    assert!(w.share_of(640, 480) < 0.3, "{side:?}: {w:?}");
                    // The next frame's balls fall inside.
                    let cam = StereoRig::paper().camera(side).clone();
                    let next = MarkerModel::default()
                        .centres_in(&(StereoRig::paper().camera_from_vehicle(side) * truth(k + 1)));
                    for c in next {
                        let p = cam.project(&c).unwrap();
                        assert!(
                            w.columns.contains(&(p.u as u32)) && w.rows.contains(&(p.v as u32)),
                            "frame {k} {side:?}: {p:?} outside {w:?}"
                        );
                    }
                }
            }
        }
        (est, errors)
    };
    let (_, whole) = run(false);
    let (mut est, windowed) = run(true);
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    eprintln!("worst-ball error, whole {whole:.2?}, windowed {windowed:.2?}");
    assert!(
        median(&windowed) <= median(&whole) + 0.5,
        "windowed {windowed:?} against whole {whole:?}"
    );
    // The marker jumps, a ball out of the window; a frame that misses it
    // hands the next one back to the whole image, which finds it.
    let far = pose(500.0, -60.0, -30.0, -10.0);
    let rig = StereoRig::paper();
    assert!(seadock_sim::fully_visible(
        &rig,
        &MarkerModel::default(),
        &far,
        0.5
    ));
    let [l, _] = est.tracking_windows().expect("tracking").clone();
    let left = rig.camera(Side::Left);
    assert!(
        MarkerModel::default()
            .centres_in(&(rig.camera_from_vehicle(Side::Left) * far))
            .iter()
            .map(|c| left.project(c).unwrap())
            .any(|p| !(l.columns.contains(&(p.u as u32)) && l.rows.contains(&(p.v as u32)))),
        "the jump takes a ball out of the window"
    );
    let mut missed = false;
    let found = (90..94).any(|seed| {
        let pair = renderer.render(&far, &RenderOptions::default(), seed);
        let e = est
            .track(&pair.left, &pair.right, Budget::Iterations(300))
            .unwrap();
        if !e.detected {
            missed = true;
            assert!(est.tracking_windows().is_none(), "no window after a miss");
        }
        e.detected && worst_ball_error_mm(&e, &far) < 5.0
    });
    assert!(
        found,
        "found again within four frames (missed one: {missed})"
    );
}

fn worst_ball_error_mm(e: &Estimate, truth: &MarkerPose) -> f64 {
    MarkerModel::default().worst_ball_distance_mm(&e.pose, truth)
}
