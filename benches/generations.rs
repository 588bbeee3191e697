//! RM-GA generations per control period (the paper's Fig. 8) against
//! population size, on one core: the time of one generation on the frame of
//! section 5.1, from a population that has converged on it. Throughput is in
//! generations per second; × 0.033 gives generations per 33 ms.

mod common;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use seadock::estimator::{Budget, EstimatorConfig, PoseEstimator};
use seadock::fitness::FrameFitness;
use seadock::ga::GaParams;
use seadock::optim::Solver;

fn bench(c: &mut Criterion) {
    let (rig, marker) = common::rig_and_marker();
    let frame = &common::tank_frames(1)[0];
    let mut group = c.benchmark_group("generation");
    group.throughput(Throughput::Elements(1));
    for population in [10, 20, 40, 60, 80, 160, 320, 500] {
        let config = EstimatorConfig {
            ga: GaParams {
                population,
                ..GaParams::default()
            },
            ..EstimatorConfig::default()
        };
        let mut estimator = PoseEstimator::new(rig.clone(), marker.clone(), config).unwrap();
        estimator
            .track(&frame.left, &frame.right, Budget::Generations(200))
            .unwrap();
        let (model, maps) = (estimator.model().clone(), estimator.frame().clone());
        let mut ga = estimator.solver().clone();
        let objective = FrameFitness::new(&model, &maps);
        group.bench_with_input(
            BenchmarkId::from_parameter(population),
            &population,
            |b, _| {
                b.iter(|| ga.step(&objective));
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
