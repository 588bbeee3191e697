//! The docking loop's cost per 33 ms control period on one core, split into
//! its four parts: render (the stereo pair), estimate (RM-GA on it, the
//! default generation budget), control (health, strategy and controller) and
//! dynamics (thrusters and vehicle over the period's substeps). Simulated
//! seconds per wall second = 0.033 s / the sum of the four.
//!
//! `cargo bench -p seadock-dock --bench loop -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use seadock_core::geometry::MarkerPose;
use seadock_core::health::{HealthConfig, HealthMonitor};
use seadock_dock::controller::Controller;
use seadock_dock::sim::{DockConfig, RenderedSensor, View, relative_pose, start_state};
use seadock_dock::strategy::{Action, Strategy, StrategyConfig};
use seadock_dock::thruster::{Thrusters, Voltages};
use seadock_dock::vehicle::Vehicle;

fn pose() -> MarkerPose {
    MarkerPose::from_parts(
        Vector3::new(600.0, 15.0, -10.0),
        UnitQuaternion::from_euler_angles(0.01, -0.02, 0.05),
    )
}

fn parts(c: &mut Criterion) {
    // Single-threaded, as "one core" means: rayon's pool of one.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    let config = DockConfig::default();
    let view = View {
        down: [0.0, 0.0, 1.0],
        depth_mm: 1000.0,
    };
    let mut sensor = RenderedSensor::new(&config).expect("default sensor");
    let mut group = c.benchmark_group("dock_period");
    let mut k = 0u64;
    group.bench_function("render", |b| {
        b.iter(|| {
            k += 1;
            black_box(sensor.render(k, &pose(), &view).expect("renders"))
        })
    });
    let pair = sensor.render(0, &pose(), &view).expect("renders");
    group.bench_function("estimate", |b| {
        b.iter(|| black_box(sensor.estimate(0, &pair).expect("estimates")))
    });
    let mut health = HealthMonitor::new(HealthConfig::default());
    let mut strategy = Strategy::new(StrategyConfig::default());
    let mut controller = Controller::new(config.gains);
    let mut t = 0.0;
    group.bench_function("control", |b| {
        b.iter(|| {
            t += config.period_s;
            let h = health.update(t, 0.8);
            let p = pose();
            match strategy.step(t, config.period_s, h, Some(&p)) {
                Action::Servo(set) => black_box(controller.voltages(&p, &set, config.period_s)),
                _ => Voltages::NEUTRAL,
            }
        })
    });
    let mut vehicle = Vehicle::new(config.vehicle, start_state(&config.scenario.start));
    let mut thrusters = Thrusters::new(config.thrusters);
    let command = Voltages([2.0, 2.7, 2.4, 2.6]);
    let dt = config.period_s / config.substeps as f64;
    let mut ts = 0.0;
    group.bench_function("dynamics", |b| {
        b.iter(|| {
            for _ in 0..config.substeps {
                ts += dt;
                let w = thrusters.step(&command, dt);
                let f = config.scenario.sea.fluid_at(vehicle.state().position_m, ts);
                vehicle.step(&w, &f, dt);
                black_box(config.geometry.placement(&relative_pose(vehicle.state())));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, parts);
criterion_main!(benches);
