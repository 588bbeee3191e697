//! Frames until the best fitness reaches 0.6 (section 5.3's convergence
//! criterion), from a random population, on section 5.1's static scene
//! (successive frames differ only by sensor noise): with the paper's budget
//! (9 generations per 33 ms frame at population 40) and with as many
//! generations as this machine completes in 33 ms, with and without seeding.
//! Prints a table; a measurement, not a timing, so it has its own harness.

use seadock_core::acquisition::{AcquisitionConfig, COARSE_SCALES_PX, PreparedFrame};
use seadock_core::estimator::{CONTROL_PERIOD, EstimatorConfig, GOOD_FITNESS, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::optim::{Budget, SearchSpace};
use seadock_lab::TankScene;

const TRIALS: u64 = 30;
const HORIZON: usize = 90;

fn frames_to_good(
    scene: &TankScene,
    frames: &[PreparedFrame],
    budget: Budget,
    seeding: bool,
    seed: u64,
) -> Option<usize> {
    let config = EstimatorConfig {
        acquisition: AcquisitionConfig {
            seeding,
            ..AcquisitionConfig::default()
        },
        ..EstimatorConfig::default()
    };
    let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
    let mut estimator =
        PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config, solver).unwrap();
    frames.iter().enumerate().find_map(|(i, f)| {
        let e = estimator.track_prepared(f, budget);
        (e.fitness >= GOOD_FITNESS).then_some(i + 1)
    })
}

fn main() {
    // Behave like a criterion bench under `cargo bench [-- FILTER]`: list
    // nothing, and run only when no filter or a matching one is given.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let filters: Vec<&String> = args
        .iter()
        .filter(|a| !a.starts_with('-') && a.parse::<f64>().is_err())
        .collect();
    if args.iter().any(|a| a == "--list")
        || !(filters.is_empty() || filters.iter().any(|f| "convergence".contains(f.as_str())))
    {
        return;
    }
    let scene = TankScene::default();
    let frames = scene.frames(HORIZON, 1000, &COARSE_SCALES_PX);
    println!(
        "frames (33 ms each) to F >= 0.6 from a random population, {TRIALS} trials, horizon {HORIZON} frames"
    );
    println!(
        "{:<28} {:<9} {:>7} {:>5} {:>5} {:>13}",
        "budget", "seeding", "median", "p25", "p75", "not converged"
    );
    for (name, budget) in [
        ("paper: 9 generations/frame", Budget::Iterations(9)),
        (
            "native: 33 ms wall clock",
            Budget::WallClock(CONTROL_PERIOD),
        ),
    ] {
        for seeding in [false, true] {
            let mut done: Vec<usize> = Vec::new();
            for trial in 0..TRIALS {
                if let Some(n) = frames_to_good(&scene, &frames, budget, seeding, trial) {
                    done.push(n);
                }
            }
            done.sort_unstable();
            let q = |p: f64| -> String {
                // Non-converged trials count as beyond the horizon.
                let k = ((TRIALS - 1) as f64 * p).round() as usize;
                done.get(k).map_or(format!(">{HORIZON}"), |n| n.to_string())
            };
            println!(
                "{name:<28} {:<9} {:>7} {:>5} {:>5} {:>13}",
                if seeding { "on" } else { "off" },
                q(0.5),
                q(0.25),
                q(0.75),
                TRIALS as usize - done.len()
            );
        }
    }
}
