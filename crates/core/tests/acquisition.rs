//! Seeding on rendered images: the blobs of a rendered pair give a pose within
//! millimetres, and a pair without the marker gives none.

use nalgebra::Vector3;
use seadock_core::acquisition::Seeder;
use seadock_core::camera::StereoRig;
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
