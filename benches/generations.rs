//! RM-GA generations per control period (the paper's Fig. 8) against
//! population size, on one core: the time of one generation on the frame of
//! section 5.1, from a population that has converged on it. Throughput is in
//! generations per second; × 0.033 gives generations per 33 ms.
//! (`seadock generations` measures whole 33 ms periods, re-scoring included.)

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use seadock_core::acquisition::AcquisitionConfig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::fitness::FrameFitness;
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::optim::{Budget, SearchSpace, Solver};
use seadock_lab::TankScene;

fn bench(c: &mut Criterion) {
    let scene = TankScene::default();
    let frame = &scene.frames(1, 0, &[])[0];
    let mut group = c.benchmark_group("generation");
    group.throughput(Throughput::Elements(1));
    for population in [10, 20, 40, 60, 80, 160, 320, 500] {
        let ga = GaParams {
            population,
            ..GaParams::default()
        };
        let solver = RmGa::new(ga, SearchSpace::default(), 0).unwrap();
        let config = EstimatorConfig {
            acquisition: AcquisitionConfig {
                coarse_scales_px: Vec::new(),
                ..AcquisitionConfig::default()
            },
            ..EstimatorConfig::default()
        };
        let mut estimator =
            PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config, solver).unwrap();
        estimator.track_prepared(frame, Budget::Iterations(200));
        let model = estimator.model().clone();
        let mut ga = estimator.solver().clone();
        let objective = FrameFitness::new(&model, frame.fine());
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
