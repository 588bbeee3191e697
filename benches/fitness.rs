//! Fitness evaluations per second on one core (Eq. 1, the shipped sample
//! pattern), on a rendered stereo pair at 600 mm; and the per-frame work around it.

mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use seadock_core::acquisition::Seeder;
use seadock_core::fitness::{FitnessModel, SamplePattern};
use seadock_core::ga::{self, Chromosome, GeneCoding};
use seadock_core::geometry::PoseParams;
use seadock_core::optim::SearchSpace;
use seadock_core::vision::{StereoFrame, Vision};

/// The fitness model and the preprocessed frame of the oblique pose.
fn setup() -> (FitnessModel, StereoFrame, PoseParams) {
    let (rig, marker) = common::rig_and_marker();
    let truth = common::oblique_pose();
    let pair = common::render(&truth);
    let mut frame = StereoFrame::for_rig(&rig);
    Vision::new(&rig, &marker)
        .prepare(&pair.left, &pair.right, &mut frame)
        .unwrap();
    (
        FitnessModel::new(&rig, &marker, SamplePattern::default()),
        frame,
        PoseParams::from_pose(&truth),
    )
}

fn genes(n: usize, near: Option<PoseParams>) -> Vec<PoseParams> {
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let space = SearchSpace::default();
    (0..n)
        .map(|_| match near {
            // A converged population: within a few millimetres and degrees of the truth.
            Some(t) => {
                let mut p = t;
                for i in 0..3 {
                    p.position_mm[i] += rng.random_range(-5.0..5.0);
                    p.epsilon[i] += rng.random_range(-0.02..0.02);
                }
                p
            }
            None => ga::decode(
                &space,
                Chromosome::from_genes(std::array::from_fn(|_| rng.random_range(0..4096u16))),
                GeneCoding::Gray,
            ),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (model, frame, truth) = setup();
    let mut group = c.benchmark_group("fitness");
    for (name, set) in [
        ("tracking", genes(4096, Some(truth))),
        ("random", genes(4096, None)),
    ] {
        group.throughput(Throughput::Elements(set.len() as u64));
        group.bench_function(name, |b| {
            b.iter(|| set.iter().map(|p| model.evaluate(&frame, p)).sum::<f64>());
        });
    }
    group.finish();
}

/// The once-per-frame preprocessing of a 640×480 pair (classification on
/// both cores), and the blob seeding that follows it.
fn frame(c: &mut Criterion) {
    let (rig, marker) = common::rig_and_marker();
    let pair = common::render(&common::oblique_pose());
    let vision = Vision::new(&rig, &marker);
    let mut maps = StereoFrame::for_rig(&rig);
    c.bench_function("frame/prepare", |b| {
        b.iter(|| vision.prepare(&pair.left, &pair.right, &mut maps).unwrap())
    });
    let mut seeder = Seeder::new(&rig, &marker);
    c.bench_function("frame/seed", |b| b.iter(|| seeder.hypothesis(&maps)));
}

criterion_group!(benches, bench, frame);
criterion_main!(benches);
