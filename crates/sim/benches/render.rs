//! Stereo pairs per second of the renderer on one core (a one-thread rayon
//! pool: the renderer parallelises its rows with rayon), 640×480 per camera,
//! the paper's rig and the built-in marker 600 mm ahead and turned: the plain
//! tank scene in clear water, the same scene in 10 FTU turbid water (the
//! physical medium with its forward-scatter blur), and a random scene
//! (objects, panel finish, particles, sensor effects) in clear water; and
//! the docking loop's frame (`seadock-dock`'s `RenderedSensor`: the plain
//! scene at 320×240, the paper's focal length halved) in clear and 10 FTU
//! water.
//!
//! `cargo bench -p seadock-sim --bench render -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use seadock_core::camera::StereoRig;
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{FrameScene, RenderOptions, Renderer, SceneConfig, SceneRandomizer, WaterConfig};

/// 600 mm ahead, 20 mm to starboard, 30 mm up; roll 3°, pitch −5°, yaw 15°.
fn pose() -> MarkerPose {
    MarkerPose::from_parts(
        nalgebra::Vector3::new(600.0, 20.0, -30.0),
        rotation_from_rpy_deg(3.0, -5.0, 15.0),
    )
}

/// The docking loop's rig (`seadock-dock`'s `DockConfig::rig` at its default
/// image scale 2): 320×240 pinholes, f = 300 px, 178 mm apart.
fn dock_rig() -> StereoRig {
    StereoRig::paper_scaled(2)
}

fn bench(c: &mut Criterion) {
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let clear = SceneConfig::default();
    let turbid = SceneConfig {
        water: WaterConfig::Turbid {
            ftu: 10.0,
            base: seadock_sim::JerlovType::C1,
        },
        ..SceneConfig::default()
    };
    let random = SceneRandomizer::new(clear.clone())
        .scene(11, &pose(), &rig, &marker)
        .frame;
    let options = RenderOptions::default();
    let mut group = c.benchmark_group("render_pair_one_core");
    group.throughput(Throughput::Elements(1));
    for (name, rig, scene, frame) in [
        ("plain_clear", &rig, &clear, FrameScene::plain(&clear)),
        ("plain_10ftu", &rig, &turbid, FrameScene::plain(&turbid)),
        ("random_clear", &rig, &clear, random),
        ("dock_clear", &dock_rig(), &clear, FrameScene::plain(&clear)),
        (
            "dock_10ftu",
            &dock_rig(),
            &turbid,
            FrameScene::plain(&turbid),
        ),
    ] {
        let renderer = Renderer::new(rig.clone(), marker.clone(), scene);
        group.bench_function(name, |b| {
            b.iter(|| {
                one_core.install(|| {
                    renderer
                        .render_scene(&pose(), &options, &frame, 1)
                        .expect("a valid scene")
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
