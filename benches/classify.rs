//! The per-frame colour classification of the docking loop (issue 9): the
//! default classifier (`BackgroundClassifier`, colour relative to the local
//! background) on one 320 × 240 image, whole and in the estimator's
//! tracking window round the marker at 700 mm, in clear water, Jerlov 3C and 10 FTU.
//!
//! `cargo bench --bench classify -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use seadock_core::camera::{Side, StereoRig};
use seadock_core::estimator::{WINDOW_MARGIN_PX, WINDOW_MARGIN_RADII};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_core::vision::{BackgroundClassifier, HueClassMap, PixelWindow};
use seadock_sim::{RenderOptions, Renderer, SceneConfig, WaterConfig};

fn bench(c: &mut Criterion) {
    let rig = StereoRig::paper_scaled(2);
    let marker = MarkerModel::default();
    let classifier = BackgroundClassifier::new(&marker);
    let pose = MarkerPose::from_parts(
        nalgebra::Vector3::new(700.0, 15.0, -20.0),
        rotation_from_rpy_deg(2.0, -4.0, 12.0),
    );
    let centres = marker.centres_in(&(rig.camera_from_vehicle(Side::Left) * pose));
    let radius = marker.balls()[0].radius_mm();
    let window = PixelWindow::around(
        rig.camera(Side::Left),
        &centres,
        radius,
        WINDOW_MARGIN_RADII,
        WINDOW_MARGIN_PX,
    )
    .expect("the marker is in view");
    let mut group = c.benchmark_group("classify");
    for water in ["clear", "3C", "10ftu"] {
        let scene = SceneConfig {
            water: water.parse::<WaterConfig>().expect("a water"),
            ..SceneConfig::default()
        };
        let pair = Renderer::new(rig.clone(), marker.clone(), &scene).render(
            &pose,
            &RenderOptions::default(),
            1,
        );
        let image = &pair.left;
        let mut out = HueClassMap::new(image.width(), image.height());
        group.bench_function(format!("{water}/whole"), |b| {
            b.iter(|| classifier.classify(image, &mut out))
        });
        group.bench_function(format!("{water}/window"), |b| {
            b.iter(|| classifier.classify_within(image, &mut out, &window))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
