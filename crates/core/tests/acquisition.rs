//! Seeding on rendered images: the blobs of a rendered pair give a pose within
//! millimetres, a pair without the marker gives none, and a distractor in a
//! ball's colour, open water in it or growth of it touching the ball does not
//! take the ball's place.

use nalgebra::Vector3;
use seadock_core::acquisition::{HYPOTHESES, Seeder};
use seadock_core::camera::{Side, StereoRig};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_core::vision::{StereoFrame, Vision};
use seadock_sim::{RenderOptions, Renderer, SceneConfig};

#[test]
fn rendered_blobs_give_a_pose_within_millimetres() {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let truth = MarkerPose::from_parts(
        Vector3::new(550.0, -40.0, 30.0),
        rotation_from_rpy_deg(4.0, 6.0, -15.0),
    );
    let pair = renderer.render(&truth, &RenderOptions::default(), 3);
    let mut frame = StereoFrame::for_rig(&rig);
    Vision::new(&rig, &marker)
        .prepare(&pair.left, &pair.right, &mut frame)
        .unwrap();
    let pose = Seeder::new(&rig, &marker)
        .hypothesis(&frame)
        .expect("all balls seen");
    assert!(
        (pose.translation_mm() - truth.translation_mm()).norm() < 10.0,
        "{pose:?}"
    );
    assert!(pose.angle_to_deg(&truth) < 5.0);
    // Without the marker there is nothing to propose.
    let empty = renderer.render(
        &truth,
        &RenderOptions {
            show_marker: false,
            ..RenderOptions::default()
        },
        3,
    );
    Vision::new(&rig, &marker)
        .prepare(&empty.left, &empty.right, &mut frame)
        .unwrap();
    assert!(Seeder::new(&rig, &marker).hypothesis(&frame).is_none());
}

/// The pose of the first test: 550 mm ahead, rolled, pitched and yawed.
fn oblique() -> MarkerPose {
    MarkerPose::from_parts(
        Vector3::new(550.0, -40.0, 30.0),
        rotation_from_rpy_deg(4.0, 6.0, -15.0),
    )
}

/// The pair of the first test with `paint` applied to both images, prepared.
fn prepared(paint: impl Fn(Side, &mut image::RgbImage)) -> (StereoFrame, MarkerPose) {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let truth = oblique();
    let mut pair = renderer.render(&truth, &RenderOptions::default(), 3);
    paint(Side::Left, &mut pair.left);
    paint(Side::Right, &mut pair.right);
    let mut frame = StereoFrame::for_rig(&rig);
    Vision::new(&rig, &marker)
        .prepare(&pair.left, &pair.right, &mut frame)
        .unwrap();
    (frame, truth)
}

/// Where ball `index` of the default marker images in camera `side`, and
/// its apparent radius, pixels.
fn ball_in_image(side: Side, truth: &MarkerPose, index: usize) -> (f64, f64, f64) {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let ball = &marker.balls()[index];
    let c = (rig.camera_from_vehicle(side) * *truth).apply(&ball.center);
    let px = rig.camera(side).project(&c).unwrap();
    (px.u, px.v, 600.0 * ball.radius_mm() / c.mm().z)
}

#[test]
fn a_larger_red_float_beside_the_marker_does_not_take_the_red_ball_s_place() {
    let truth_pose = oblique();
    // A red disc 1.3 times the red ball's size, 70 px below it in both images:
    // at the same disparity its rays meet, at the ball's depth, 60 mm away.
    let (frame, truth) = prepared(|side, image| {
        let (u, v, rho) = ball_in_image(side, &truth_pose, 0);
        let (cu, cv, r) = (u, v + 70.0, 1.3 * rho);
        for (x, y, p) in image.enumerate_pixels_mut() {
            if (x as f64 - cu).powi(2) + (y as f64 - cv).powi(2) <= r * r {
                *p = image::Rgb([210, 25, 20]);
            }
        }
    });
    let mut seeder = Seeder::new(&StereoRig::paper(), &MarkerModel::default());
    let largest = seeder.blobs(&frame.left, 0, 1)[0];
    let (u, v, _) = ball_in_image(Side::Left, &truth, 0);
    assert!(
        (largest.v - v).abs() > 50.0,
        "the float is the largest red blob ({largest:?}), as the test means it to be"
    );
    let pose = seeder
        .hypothesis(&frame)
        .expect("the marker fits one combination");
    assert!(
        (pose.translation_mm() - truth.translation_mm()).norm() < 10.0,
        "{pose:?}, ball at ({u}, {v})"
    );
}

#[test]
fn open_water_in_the_blue_ball_s_colour_is_a_flood_not_a_ball() {
    let truth_pose = oblique();
    // The top 40 % of both images in blue water inside the blue window.
    let (frame, truth) = prepared(|side, image| {
        let (_, v_blue, rho) = ball_in_image(side, &truth_pose, 2);
        let rows = ((v_blue - 3.0 * rho) as u32).min(image.height() * 2 / 5);
        for y in 0..rows {
            for x in 0..image.width() {
                image.put_pixel(x, y, image::Rgb([46, 91, 153]));
            }
        }
    });
    let pose = Seeder::new(&StereoRig::paper(), &MarkerModel::default())
        .hypothesis(&frame)
        .expect("the blue ball is the blob of a ball's size");
    assert!(
        (pose.translation_mm() - truth.translation_mm()).norm() < 10.0,
        "{pose:?}"
    );
}

#[test]
fn green_growth_touching_the_green_ball_does_not_pull_its_centre() {
    let truth_pose = oblique();
    // Dark green growth on the panel, in the green window, touching the green
    // ball: a band as wide as the ball running off to one side and a patch
    // larger than the ball below it, one connected region with the ball.
    let (frame, truth) = prepared(|side, image| {
        let (u, v, rho) = ball_in_image(side, &truth_pose, 1);
        for (x, y, p) in image.enumerate_pixels_mut() {
            let (x, y) = (x as f64, y as f64);
            let band = x > u && x < u + 5.0 * rho && (y - v).abs() < 0.9 * rho;
            let patch =
                (x - u - 4.0 * rho).powi(2) + (y - v - 2.2 * rho).powi(2) < (1.6 * rho).powi(2);
            let ball = (x - u).powi(2) + (y - v).powi(2) <= rho * rho;
            if (band || patch) && !ball {
                *p = image::Rgb([54, 87, 41]);
            }
        }
    });
    let mut seeder = Seeder::new(&StereoRig::paper(), &MarkerModel::default());
    let component = seeder.blobs(&frame.left, 1, 1)[0];
    let (u, v, rho) = ball_in_image(Side::Left, &truth, 1);
    assert!(
        (component.u - u).hypot(component.v - v) > rho,
        "the growth pulls the component's centroid off the ball ({component:?}), as the test means it to"
    );
    let hypotheses = seeder.hypotheses(&frame, HYPOTHESES);
    assert!(!hypotheses.is_empty() && hypotheses.len() <= HYPOTHESES);
    assert!(
        hypotheses.iter().any(|pose| {
            (pose.translation_mm() - truth.translation_mm()).norm() < 10.0
                && pose.angle_to_deg(&truth) < 5.0
        }),
        "{hypotheses:?}"
    );
}
