//! The edge refinement per stereo frame on one core (issue 8: ≤ 2 ms at
//! p99), from a start 1.7 mm off the truth as RM-GA leaves it: the oblique
//! pose at 600 mm in clear water, the marker at 350 mm (the largest
//! outlines), and 10 FTU at 450 mm (every edge blurred, looked for twice).
//! Besides criterion's estimate, each case prints the median and the 99th
//! percentile of the wall time of 300 single refinements, and their mean in
//! the thread's CPU time (Linux's `/proc/thread-self/schedstat`, counted in
//! scheduler ticks, so only a mean), which other work on a shared machine
//! does not inflate.

mod common;

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::refine::{EdgeConfig, EdgeRefiner, FrameEvidence, Refiner};
use seadock_core::stats::quantile;
use seadock_core::vision::StereoFrame;
use seadock_sim::{RenderOptions, Renderer, SceneConfig, StereoPair, WaterConfig};

fn off(truth: &MarkerPose) -> MarkerPose {
    MarkerPose::from_parts(
        truth.translation_mm() + nalgebra::Vector3::new(1.0, -0.8, 0.6),
        nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(0.01, -0.01, 0.005))
            * truth.rotation(),
    )
}

fn cases() -> Vec<(&'static str, MarkerPose, StereoPair)> {
    let (rig, marker) = common::rig_and_marker();
    let near = MarkerPose::from_parts(
        nalgebra::Vector3::new(350.0, 10.0, -10.0),
        rotation_from_rpy_deg(-4.0, 6.0, -20.0),
    );
    let turbid = SceneConfig {
        water: "10ftu".parse::<WaterConfig>().unwrap(),
        ..SceneConfig::default()
    };
    let mid = MarkerPose::from_parts(
        nalgebra::Vector3::new(450.0, 0.0, 0.0),
        rotation_from_rpy_deg(2.0, -3.0, 10.0),
    );
    let oblique = common::oblique_pose();
    vec![
        ("clear/600mm", oblique, common::render(&oblique)),
        ("clear/350mm", near, common::render(&near)),
        (
            "10ftu/450mm",
            mid,
            Renderer::new(rig, marker, &turbid).render(&mid, &RenderOptions::default(), 1),
        ),
    ]
}

/// The calling thread's time on a CPU, nanoseconds, where Linux tells it.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn bench(c: &mut Criterion) {
    let (rig, marker) = common::rig_and_marker();
    let classes = StereoFrame::for_rig(&rig);
    let mut refiner = EdgeRefiner::new(&rig, &marker, EdgeConfig::default());
    let mut group = c.benchmark_group("refine");
    for (name, truth, pair) in cases() {
        let evidence = FrameEvidence {
            images: Some([&pair.left, &pair.right]),
            classes: &classes,
        };
        let start = off(&truth);
        let cpu_start = thread_cpu_ns();
        let times: Vec<f64> = (0..300)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(refiner.refine(&evidence, &start));
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let cpu_ms = match (cpu_start, thread_cpu_ns()) {
            (Some(a), Some(b)) => format!("{:.3} ms", (b - a) as f64 * 1e-6 / 300.0),
            _ => "unknown".into(),
        };
        eprintln!(
            "refine/{name}: wall median {:.3} ms, p99 {:.3} ms over 300 refinements; CPU mean {cpu_ms}",
            quantile(&times, 0.5).unwrap(),
            quantile(&times, 0.99).unwrap()
        );
        group.bench_function(name, |b| b.iter(|| refiner.refine(&evidence, &start)));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
