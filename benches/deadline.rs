//! Deadline overrun of `track`'s wall-clock budget: each frame of the
//! rendered approach is estimated with the 33 ms control period as its
//! budget (`Budget::WallClock`), and the time the whole call took beyond the
//! period (image preparation, re-scoring, the last generation in flight) is
//! its overrun. Prints p50, p99 and the maximum overrun, milliseconds.
//!
//! Percentiles of one measured quantity are not what criterion reports, so
//! this bench is a plain program: `cargo bench --bench deadline`
//! (`SEADOCK_DEADLINE_FRAMES`, default 300: ten seconds of video). Run it
//! once as it is and once beside a CPU hog, e.g. `stress-ng --cpu 2` (Debian's
//! `stress-ng`), to compare unloaded and loaded; and the bench's binary under
//! `chrt -f 10` (real-time priority, as a vehicle runs its vision) beside the
//! hog, to see the deadline held while the hog waits.

use std::num::NonZeroUsize;
use std::time::Instant;

use seadock_core::camera::StereoRig;
use seadock_core::estimator::{CONTROL_PERIOD, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, SearchSpace};
use seadock_core::stats::quantile;
use seadock_sim::{Motion, RenderOptions, RenderedSequence, Renderer, SceneConfig, Trajectory};

fn main() {
    let frames: usize = std::env::var("SEADOCK_DEADLINE_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    // `cargo bench` passes `--bench`; a filter that is not ours skips the run.
    if std::env::args()
        .skip(1)
        .any(|a| !a.starts_with('-') && a != "deadline")
    {
        return;
    }
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    // One second of the approach, rendered once and replayed.
    let motion = Motion::Trajectory {
        trajectory: Trajectory::Approach,
        frames: NonZeroUsize::new(30),
    };
    let planned = motion
        .frames(30.0, 0, &rig, &marker)
        .expect("a valid motion");
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let video: Vec<_> =
        RenderedSequence::new(&renderer, planned, RenderOptions::default(), 0).collect();
    let solver = RmGa::new(GaParams::default(), SearchSpace::default(), 0).expect("valid GA");
    let mut estimator = PoseEstimator::new(rig, marker, EstimatorConfig::default(), solver)
        .expect("a valid estimator");
    let budget = Budget::WallClock(CONTROL_PERIOD);
    let mut overruns_ms = Vec::with_capacity(frames);
    for i in 0..frames {
        let frame = &video[i % video.len()];
        let start = Instant::now();
        estimator
            .track(&frame.left, &frame.right, budget)
            .expect("rendered frames are valid");
        let took = start.elapsed();
        overruns_ms.push(took.saturating_sub(CONTROL_PERIOD).as_secs_f64() * 1000.0);
    }
    let q = |p| quantile(&overruns_ms, p).unwrap_or(f64::NAN);
    let late = overruns_ms.iter().filter(|&&o| o > 0.0).count();
    println!(
        "deadline overrun over {frames} frames of {} ms: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms ({late} frames late)",
        CONTROL_PERIOD.as_millis(),
        q(0.5),
        q(0.99),
        overruns_ms.iter().copied().fold(0.0, f64::max)
    );
}
