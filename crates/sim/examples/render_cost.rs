//! The renderer's cost on the docking loop's frames, for `perf stat` and
//! `perf record`: renders PAIRS stereo pairs of the plain scene at 320×240
//! (`seadock-dock`'s rig at its default image scale 2) along an approach
//! from 1500 to 350 mm, with the light following a rocking vehicle, on one
//! thread, and prints the mean time per pair.
//!
//! `perf stat -e task-clock cargo run --release -p seadock-sim --example render_cost -- 10ftu 200`

use std::process::ExitCode;
use std::time::Instant;

use seadock_core::camera::StereoRig;
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{FrameScene, RenderOptions, Renderer, SceneConfig, WaterConfig};

/// The docking loop's rig: 320×240 pinholes, f = 300 px, 178 mm apart.
fn dock_rig() -> StereoRig {
    StereoRig::paper_scaled(2)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [water, pairs] = args.as_slice() else {
        eprintln!("usage: render_cost WATER PAIRS");
        return ExitCode::from(2);
    };
    let Ok(water) = water.parse::<WaterConfig>() else {
        eprintln!("{water}: not a water (clear, 3C, 10ftu, …)");
        return ExitCode::from(2);
    };
    let Ok(pairs) = pairs.parse::<u32>() else {
        eprintln!("{pairs}: not a number of pairs");
        return ExitCode::from(2);
    };
    let scene = SceneConfig {
        water,
        ..SceneConfig::default()
    };
    let renderer = Renderer::new(dock_rig(), MarkerModel::default(), &scene);
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let options = RenderOptions::default();
    let start = Instant::now();
    let mut checksum = 0u64;
    one_core.install(|| {
        for k in 0..pairs {
            let s = k as f64 / pairs.max(2) as f64;
            let pose = MarkerPose::from_parts(
                nalgebra::Vector3::new(1500.0 - 1150.0 * s, 40.0 * (7.0 * s).sin(), 20.0),
                rotation_from_rpy_deg(2.0 * (5.0 * s).sin(), -3.0, 10.0 * (3.0 * s).cos()),
            );
            let mut frame = FrameScene::plain(&scene);
            let rock = 0.03 * (11.0 * s).sin() as f32;
            frame.lighting.down = [rock, -rock, 1.0];
            frame.lighting.depth_mm = 2100.0;
            let pair = renderer
                .render_scene(&pose, &options, &frame, k as u64)
                .expect("a plain scene");
            checksum = checksum.wrapping_add(pair.left.iter().map(|&p| p as u64).sum::<u64>());
        }
    });
    let per_pair = start.elapsed().as_secs_f64() * 1e3 / pairs.max(1) as f64;
    println!("{per_pair:.2} ms per pair (wall), checksum {checksum}");
    ExitCode::SUCCESS
}
