//! Faults in the loop of `track`, seeded: dropped frames, a frozen camera,
//! one camera black or saturated, a sudden exposure change, timestamp
//! jumps, a CPU stall of several periods and the marker leaving and coming
//! back. Each run goes through the estimator and [`FrameRecord::tracked`],
//! the function `track` makes its records with, and asserts on the records:
//! no panic, the health goes degraded → stale while the marker cannot be
//! seen or a camera is frozen, black or saturated, the marker is detected
//! again (healthy or degraded) within 3 frames of its return, and the
//! records say what happened (time, detection, health, camera faults).
//!
//! The last test runs the binary on a sequence whose marker leaves and
//! comes back, and reads the health from its JSON lines and its CSV.
//!
//! For the dock loop: a pose that goes stale while servoing, or a camera
//! that goes black, saturated or frozen, leaves the thrusters neutral from
//! the next period on (the estimate of frame k acts in period k + 1), the
//! telemetry names the camera's fault, and servoing resumes after it; an
//! exposure step is no fault and servoing goes on through it.
//!
//! The scenes vary (clear water, 3 FTU and Jerlov coastal water, different
//! poses and noise seeds) so that nothing is tuned to one image.

mod common;

use common::{json_lines, seadock_ok};
use nalgebra::{UnitQuaternion, Vector3};
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::health::{CameraFault, CameraWatch, Health, HealthConfig, HealthMonitor};
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, SearchSpace};
use seadock_core::report::{EstimateRecord, FrameRecord};
use seadock_dock::sim::{
    DockConfig, Observation, OracleSensor, PoseSensor, RenderedSensor, StartPose, View, run,
};
use seadock_dock::telemetry::Collect;
use seadock_sim::{RenderOptions, Renderer, SceneConfig, StereoPair, WaterConfig};

/// The control period, seconds (30 frames per second, as `track`'s default).
const PERIOD_S: f64 = 1.0 / 30.0;

/// What is wrong with one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// Nothing.
    None,
    /// The marker is out of view (rendered without its balls).
    Hidden,
    /// The left camera delivers an all-black image.
    LeftBlack,
    /// The right camera delivers a saturated (all-white) image.
    RightSaturated,
    /// The exposure jumps to this factor (1 is the normal exposure).
    Exposure(f32),
    /// The left image is the previous one again (a frozen left camera).
    LeftFrozen,
}

/// A scene and the marker's slow approach through it.
struct Scenario {
    renderer: Renderer,
    seed: u64,
}

impl Scenario {
    fn new(water: WaterConfig, seed: u64) -> Self {
        let scene = SceneConfig {
            water,
            ..SceneConfig::default()
        };
        Scenario {
            renderer: Renderer::new(StereoRig::paper(), MarkerModel::default(), &scene),
            seed,
        }
    }

    /// The marker at `t` seconds of the scene's motion: drifting in from
    /// 720 mm with some sway and yaw, offset by the seed.
    fn pose(&self, t: f64) -> MarkerPose {
        let s = self.seed as f64;
        MarkerPose::from_parts(
            Vector3::new(
                720.0 - 60.0 * t - 10.0 * s,
                15.0 * (1.3 * t + s).sin(),
                -10.0 + 4.0 * s,
            ),
            UnitQuaternion::from_euler_angles(0.0, 0.0, (3.0 * (0.9 * t + s).sin()).to_radians()),
        )
    }

    fn render(&self, k: usize, motion_s: f64, fault: Fault) -> StereoPair {
        let options = RenderOptions {
            show_marker: fault != Fault::Hidden,
            exposure: match fault {
                Fault::Exposure(e) => e,
                _ => 1.0,
            },
            ..RenderOptions::default()
        };
        let mut pair =
            self.renderer
                .render(&self.pose(motion_s), &options, self.seed * 1000 + k as u64);
        match fault {
            Fault::LeftBlack => pair.left.pixels_mut().for_each(|p| p.0 = [0; 3]),
            Fault::RightSaturated => pair.right.pixels_mut().for_each(|p| p.0 = [255; 3]),
            _ => {}
        }
        pair
    }

    /// Tracks `faults.len()` frames stamped `t_s`, the marker where the
    /// scene's motion has it at `motion_s` (the true time: a clock fault
    /// stamps frames wrongly, a stall or a dropped frame lets the marker
    /// move on), each with its fault, and returns `track`'s records.
    fn track(&self, t_s: &[f64], motion_s: &[f64], faults: &[Fault]) -> Vec<FrameRecord> {
        assert_eq!(t_s.len(), faults.len());
        assert_eq!(motion_s.len(), faults.len());
        let rig = StereoRig::paper();
        let solver = RmGa::new(GaParams::default(), SearchSpace::default(), self.seed).unwrap();
        let mut estimator = PoseEstimator::new(
            rig,
            MarkerModel::default(),
            EstimatorConfig::default(),
            solver,
        )
        .unwrap();
        let mut health = HealthMonitor::new(HealthConfig::default());
        let mut cameras = CameraWatch::new();
        let mut previous: Option<StereoPair> = None;
        let mut records = Vec::new();
        for (k, (&t, &fault)) in t_s.iter().zip(faults).enumerate() {
            let mut pair = self.render(k, motion_s[k], fault);
            if let (Some(p), Fault::LeftFrozen) = (&previous, fault) {
                pair.left = p.left.clone();
            }
            let estimate = estimator
                .track(&pair.left, &pair.right, Budget::Iterations(150))
                .unwrap();
            records.push(FrameRecord::tracked(
                k,
                t,
                EstimateRecord::from(&estimate),
                cameras.check(&pair.left, &pair.right),
                &mut health,
            ));
            previous = Some(pair);
        }
        records
    }
}

/// Frame times at the control period.
fn periodic(n: usize) -> Vec<f64> {
    (0..n).map(|k| k as f64 * PERIOD_S).collect()
}

fn healths(records: &[FrameRecord]) -> Vec<Health> {
    records.iter().map(|r| r.health.unwrap()).collect()
}

/// Records as a readable log, for the assertion messages.
fn log(records: &[FrameRecord]) -> String {
    records
        .iter()
        .map(|r| {
            format!(
                "{:>3} t={:.3} detected={} fitness={:.3} {} {:?}\n",
                r.frame,
                r.t_s,
                r.estimate.detected,
                r.estimate.fitness,
                r.health.unwrap(),
                r.camera_faults
            )
        })
        .collect()
}

/// Frames `range` lost the marker: no detection, the health degraded, then
/// stale (see [`assert_degraded_then_stale`]).
fn assert_lost_then_stale(records: &[FrameRecord], range: std::ops::Range<usize>) {
    let text = log(records);
    assert!(
        records[range.clone()].iter().all(|r| !r.estimate.detected),
        "{text}"
    );
    assert_degraded_then_stale(records, range);
}

/// Over frames `range` the health went degraded first, then stale, never
/// back to healthy or degraded while the fault lasted once it was stale, and
/// stale on the first frame whose age passed the staleness age.
fn assert_degraded_then_stale(records: &[FrameRecord], range: std::ops::Range<usize>) {
    let text = log(records);
    let lost = &records[range.clone()];
    let h = healths(lost);
    assert_eq!(h[0], Health::Degraded, "first lost frame\n{text}");
    let stale_at = h
        .iter()
        .position(|&s| s == Health::Stale)
        .unwrap_or_else(|| panic!("never stale\n{text}"));
    assert!(
        h[..stale_at].iter().all(|&s| s == Health::Degraded),
        "{text}"
    );
    assert!(h[stale_at..].iter().all(|&s| s == Health::Stale), "{text}");
    // Stale on the first frame whose age passed the staleness age.
    let last_seen = records[range.start - 1].t_s;
    let expected = lost
        .iter()
        .position(|r| r.t_s - last_seen > HealthConfig::default().stale_after_s)
        .unwrap();
    assert_eq!(stale_at, expected, "{text}");
}

/// From frame `back` on the marker is seen again: detected within 3 frames,
/// and then healthy or degraded (warmed up again).
fn assert_recovered(records: &[FrameRecord], back: usize) {
    let text = log(records);
    let window = &records[back..(back + 3).min(records.len())];
    assert!(
        window.iter().any(|r| r.estimate.detected),
        "not detected within 3 frames of frame {back}\n{text}"
    );
    let last = window.last().unwrap();
    assert!(
        matches!(last.health, Some(Health::Healthy | Health::Degraded)),
        "frame {back} + 2: {}\n{text}",
        last.health.unwrap()
    );
    assert!(
        records[back + 3..]
            .iter()
            .all(|r| r.estimate.detected && r.health != Some(Health::Stale)),
        "{text}"
    );
}

/// Tracking settled before the fault: detected and warmed up (healthy, or
/// degraded where the water lowers the fitness) from frame 2 on.
fn assert_settled(records: &[FrameRecord], until: usize) {
    let text = log(records);
    assert!(
        records[2..until]
            .iter()
            .all(|r| r.estimate.detected
                && matches!(r.health, Some(Health::Healthy | Health::Degraded))),
        "{text}"
    );
}

/// The largest distance between the record's marker position and the truth
/// over `range`, millimetres.
fn worst_position_error_mm(
    scenario: &Scenario,
    records: &[FrameRecord],
    range: std::ops::Range<usize>,
) -> f64 {
    records[range]
        .iter()
        .map(|r| {
            let truth = scenario.pose(r.frame as f64 * PERIOD_S).translation_mm();
            let p = r.estimate.pose.position_mm;
            (Vector3::new(p[0], p[1], p[2]) - truth).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_marker_leaving_goes_degraded_then_stale_and_is_recovered_on_its_return() {
    let scenario = Scenario::new(
        WaterConfig::Turbid {
            ftu: 3.0,
            base: "II".parse().unwrap(),
        },
        1,
    );
    // 5 frames seen, 10 hidden (0.33 s, longer than the 0.2 s staleness),
    // 5 seen again.
    let mut faults = vec![Fault::None; 20];
    faults[5..15].fill(Fault::Hidden);
    let records = scenario.track(&periodic(20), &periodic(20), &faults);
    assert_settled(&records, 5);
    assert_lost_then_stale(&records, 5..15);
    assert_recovered(&records, 15);
    // Back from stale it warms up again: the log shows it.
    assert_eq!(
        records[15].health,
        Some(Health::WarmingUp),
        "{}",
        log(&records)
    );
}

#[test]
fn one_camera_black_or_saturated_goes_degraded_then_stale_and_is_recovered() {
    // With one camera's image gone, Eq. (1) keeps only the other camera's
    // half of the samples and may still count as a detection; the camera
    // watch sees the dead image, so the pose is degraded, then stale, and
    // the records name the camera and its fault.
    for (fault, seed, side) in [
        (Fault::LeftBlack, 2, CameraFault::Black),
        (Fault::RightSaturated, 3, CameraFault::Saturated),
    ] {
        let scenario = Scenario::new(WaterConfig::Clear(Default::default()), seed);
        let mut faults = vec![Fault::None; 18];
        faults[5..13].fill(fault);
        let records = scenario.track(&periodic(18), &periodic(18), &faults);
        let text = log(&records);
        assert!(
            records[2..5]
                .iter()
                .all(|r| r.health == Some(Health::Healthy) && r.camera_faults.is_none()),
            "{fault:?}\n{text}"
        );
        assert_degraded_then_stale(&records, 5..13);
        for r in &records[5..13] {
            let seen = match fault {
                Fault::LeftBlack => (r.camera_faults.left, r.camera_faults.right),
                _ => (r.camera_faults.right, r.camera_faults.left),
            };
            assert_eq!(seen, (Some(side), None), "{fault:?}\n{text}");
        }
        let error = worst_position_error_mm(&scenario, &records, 5..13);
        eprintln!("{fault:?}: worst position error while it lasts {error:.1} mm");
        assert_recovered(&records, 13);
        assert!(
            records[13..].iter().all(|r| r.camera_faults.is_none()),
            "{fault:?}\n{text}"
        );
    }
}

#[test]
fn dropped_frames_a_cpu_stall_and_timestamp_jumps_are_in_the_log() {
    let scenario = Scenario::new(WaterConfig::Clear(Default::default()), 4);
    // Frames 4 and 5 dropped (gaps of 2 periods), a CPU stall of 9 periods
    // before frame 8 with the marker in view, a jump forward of 10 s before
    // frame 11, a jump back of 20 s before frame 13.
    // The marker moves on through the gaps and the stall, not through the
    // clock's jumps.
    let (mut t, mut motion) = (Vec::new(), Vec::new());
    let (mut now, mut moved) = (0.0, 0.0);
    for k in 0..16 {
        let (clock, real) = match k {
            0 => (0.0, 0.0),
            4 | 5 => (2.0 * PERIOD_S, 2.0 * PERIOD_S),
            8 => (9.0 * PERIOD_S, 9.0 * PERIOD_S),
            11 => (10.0, PERIOD_S),
            13 => (-20.0, PERIOD_S),
            _ => (PERIOD_S, PERIOD_S),
        };
        now += clock;
        moved += real;
        t.push(now);
        motion.push(moved);
    }
    let records = scenario.track(&t, &motion, &[Fault::None; 16]);
    let text = log(&records);
    // The records carry the times as they came.
    for (r, &t) in records.iter().zip(&t) {
        assert!((r.t_s - t).abs() < 1e-6, "{text}");
    }
    // Every frame saw the marker, so no gap made the pose stale: its age is
    // that of the last detection, not of the last frame.
    assert_settled(&records, 16);

    // The same stall with the marker out of view before it: the first frame
    // after the stall is stale at once, and the marker is back within 3.
    let mut faults = vec![Fault::None; 16];
    faults[6..8].fill(Fault::Hidden);
    faults[8] = Fault::Hidden;
    let records = scenario.track(&t, &motion, &faults);
    let text = log(&records);
    assert_eq!(
        healths(&records[6..9]),
        [Health::Degraded, Health::Degraded, Health::Stale],
        "{text}"
    );
    assert_recovered(&records, 9);
}

#[test]
fn a_frozen_camera_goes_stale_and_a_sudden_exposure_change_does_not_lose_the_marker() {
    let scenario = Scenario::new(
        WaterConfig::Jerlov {
            water_type: "1C".parse().unwrap(),
        },
        5,
    );
    let mut faults = vec![Fault::None; 24];
    // The left camera freezes for 8 frames (0.27 s, longer than the
    // staleness age): its images say nothing new.
    faults[4..12].fill(Fault::LeftFrozen);
    // Then the exposure halves, and later doubles.
    faults[16..20].fill(Fault::Exposure(0.5));
    faults[20..24].fill(Fault::Exposure(2.0));
    let records = scenario.track(&periodic(24), &periodic(24), &faults);
    let text = log(&records);
    assert_settled(&records, 4);
    assert_degraded_then_stale(&records, 4..12);
    assert!(
        records[4..12]
            .iter()
            .all(|r| r.camera_faults.left == Some(CameraFault::Frozen)
                && r.camera_faults.right.is_none()),
        "{text}"
    );
    assert_recovered(&records, 12);
    // Detected throughout the exposure steps, never stale: a different
    // exposure changes the fitness, not the camera's health.
    assert!(
        records[16..].iter().all(|r| r.estimate.detected
            && r.camera_faults.is_none()
            && r.health != Some(Health::Stale)),
        "{text}"
    );
    for step in [16, 20] {
        assert_recovered(&records, step);
    }
}

#[test]
fn seadock_track_logs_the_marker_leaving_and_returning() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    // The same approach rendered with and without the marker, in 3 FTU.
    for (name, extra) in [("seen", None), ("hidden", Some("--no-marker"))] {
        let out = d(name);
        let mut args = vec![
            "render", "--out", &out, "--frames", "16", "--seed", "6", "--water", "3ftu",
        ];
        args.extend(extra);
        seadock_ok(&args);
    }
    // Frames 4..11 from the marker-free rendering: the marker leaves for
    // 8 frames (0.27 s) and comes back where it would have been.
    for side in ["left", "right"] {
        std::fs::create_dir(dir.path().join(format!("track_{side}"))).unwrap();
        for k in 0..16 {
            let from = if (4..12).contains(&k) {
                "hidden"
            } else {
                "seen"
            };
            let name = format!("{k:06}.png");
            std::fs::copy(
                dir.path().join(from).join(side).join(&name),
                dir.path().join(format!("track_{side}")).join(&name),
            )
            .unwrap();
        }
    }
    let (left, right, csv) = (d("track_left"), d("track_right"), d("track.csv"));
    let args = [
        "track",
        "--left",
        &left,
        "--right",
        &right,
        "--generations",
        "150",
        "--seed",
        "2",
    ];
    let records = json_lines(&seadock_ok(&args));
    let health: Vec<&str> = records
        .iter()
        .map(|r| r["health"].as_str().unwrap())
        .collect();
    let text = format!("{health:?}");
    assert!(
        health[2..4]
            .iter()
            .all(|h| ["healthy", "degraded"].contains(h)),
        "{text}"
    );
    // Lost at frame 4: degraded while the last detection is at most 0.2 s
    // old (frames 4..=9), stale after it.
    assert_eq!(health[4..10], ["degraded"; 6], "{text}");
    assert_eq!(health[10..12], ["stale"; 2], "{text}");
    assert!(
        records[4..12].iter().all(|r| r["detected"] == false),
        "{text}"
    );
    // Back at frame 12: detected at once, warmed up by its third frame.
    assert!(
        records[12..].iter().all(|r| r["detected"] == true),
        "{text}"
    );
    assert!(["healthy", "degraded"].contains(&health[14]), "{text}");
    // The CSV says the same in its column before the cameras' faults.
    seadock_ok(&[&args[..], &["--out", &csv]].concat());
    let table = std::fs::read_to_string(&csv).unwrap();
    // (No field of these rows is quoted: commas split the row.)
    let column: Vec<&str> = table
        .lines()
        .map(|line| line.rsplit(',').nth(2).unwrap())
        .collect();
    assert_eq!(column[0], "health");
    assert_eq!(column[1..], health);

    // The right camera frozen on frame 3's image for frames 4..11: the
    // records name it, the pose goes degraded then stale, the summary
    // counts the frames.
    let frozen = d("frozen_right");
    std::fs::create_dir(&frozen).unwrap();
    for k in 0..16 {
        let from = if (4..12).contains(&k) { 3 } else { k };
        std::fs::copy(
            dir.path().join("seen/right").join(format!("{from:06}.png")),
            dir.path().join("frozen_right").join(format!("{k:06}.png")),
        )
        .unwrap();
    }
    let seen_left = d("seen/left");
    let args = [
        "track",
        "--left",
        &seen_left,
        "--right",
        &frozen,
        "--generations",
        "150",
        "--seed",
        "2",
    ];
    let out = common::seadock(&args);
    assert!(out.status.success());
    let records = json_lines(&String::from_utf8(out.stdout).unwrap());
    let text = format!("{records:#?}");
    for (k, r) in records.iter().enumerate() {
        let fault = r.get("camera_faults").map(|f| f["right"].clone());
        let expected = (4..12).contains(&k).then(|| serde_json::json!("frozen"));
        assert_eq!(fault, expected, "frame {k}\n{text}");
    }
    let health: Vec<&str> = records
        .iter()
        .map(|r| r["health"].as_str().unwrap())
        .collect();
    assert_eq!(health[4..10], ["degraded"; 6], "{health:?}");
    assert_eq!(health[10..12], ["stale"; 2], "{health:?}");
    assert!(["healthy", "degraded"].contains(&health[14]), "{health:?}");
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("camera faults on 8 frames"), "{stderr}");
    assert!(stderr.contains(" 2 stale"), "{stderr}");
}

/// Whether a period's voltages move the vehicle (any thruster off its
/// neutral 2.5 V).
fn moving(r: &seadock_dock::telemetry::TelemetryRow) -> bool {
    [r.v_surge, r.v_sway, r.v_heave, r.v_yaw] != [2.5; 4]
}

/// The oracle's pose, but nothing seen during periods `blank`: the marker
/// lost (a wave, a fish, a dead camera) while the vehicle servos.
struct Blanking {
    oracle: OracleSensor,
    blank: std::ops::Range<u64>,
}

impl PoseSensor for Blanking {
    fn observe(
        &mut self,
        period: u64,
        truth: &MarkerPose,
        view: &View,
    ) -> seadock_dock::Result<Observation> {
        let mut obs = self.oracle.observe(period, truth, view)?;
        if self.blank.contains(&period) {
            obs.fitness = 0.0;
        }
        Ok(obs)
    }
}

#[test]
fn the_dock_loop_is_neutral_within_one_period_of_a_stale_pose() {
    let mut config = DockConfig {
        seed: 7,
        timeout_s: 5.0,
        ..DockConfig::default()
    };
    config.scenario.water = WaterConfig::Clear(Default::default());
    config.scenario.start = StartPose {
        distance_mm: 750.0,
        lateral_mm: 60.0,
        depth_mm: 40.0,
        heading_deg: -5.0,
    };
    // Lost for 0.5 s from 2 s, shorter than the strategy's 1 s before it
    // backs off: neutral is all it may do.
    let blank = 60..75;
    let mut sensor = Blanking {
        oracle: OracleSensor::new(&config, 0.5, 0.2),
        blank: blank.clone(),
    };
    let mut sink = Collect::default();
    run(&config, &mut sensor, &mut sink, &mut |_| {}).unwrap();
    let rows = &sink.rows;
    assert!(rows.len() > 100, "{} periods", rows.len());
    let lost = blank.start as usize;
    assert!(
        ["servo", "docking"].contains(&rows[lost].stage),
        "servoing when the marker is lost: {}",
        rows[lost].stage
    );
    assert!(moving(&rows[lost]), "the thrusters worked before the loss");
    let stale: Vec<usize> = (lost..blank.end as usize)
        .filter(|&k| rows[k].health == "stale")
        .collect();
    assert!(!stale.is_empty(), "0.5 s without the marker is stale");
    assert_eq!(rows[lost].health, "degraded");
    for &k in &stale {
        // The frame that is stale commands neutral for the next period.
        let next = &rows[k + 1];
        assert!(!moving(next), "period {}: {next:?}", k + 1);
    }
    // In fact already from the first frame without a pose, and the lagged
    // thrust only decays from there.
    for (k, row) in rows
        .iter()
        .enumerate()
        .take(blank.end as usize + 1)
        .skip(lost + 1)
    {
        assert!(!moving(row), "period {k}");
    }
    let force = |r: &seadock_dock::telemetry::TelemetryRow| {
        r.thrust_surge_n.abs() + r.thrust_sway_n.abs() + r.thrust_heave_n.abs()
    };
    for k in lost + 2..=blank.end as usize {
        assert!(force(&rows[k]) <= force(&rows[k - 1]), "period {k}");
    }
    assert!(force(&rows[blank.end as usize]) < 0.05 * force(&rows[lost + 1]).max(1e-9) + 1e-6);
    // The marker back: servoing again within 3 periods of the warm-up.
    assert!(
        (blank.end as usize..blank.end as usize + 6).any(|k| moving(&rows[k])),
        "servoing again"
    );
}

/// The rendered sensor with a camera fault during periods `during`.
struct FaultyCamera {
    sensor: RenderedSensor,
    fault: Fault,
    during: std::ops::Range<u64>,
    previous_left: Option<image::RgbImage>,
}

impl PoseSensor for FaultyCamera {
    fn observe(
        &mut self,
        period: u64,
        truth: &MarkerPose,
        view: &View,
    ) -> seadock_dock::Result<Observation> {
        let mut pair = self.sensor.render(period, truth, view)?;
        if self.during.contains(&period) {
            match self.fault {
                Fault::LeftBlack => pair.left.pixels_mut().for_each(|p| p.0 = [0; 3]),
                Fault::RightSaturated => pair.right.pixels_mut().for_each(|p| p.0 = [255; 3]),
                Fault::LeftFrozen => pair.left = self.previous_left.clone().unwrap(),
                Fault::Exposure(e) => {
                    for image in [&mut pair.left, &mut pair.right] {
                        image.pixels_mut().for_each(|p| {
                            p.0 = p.0.map(|c| (c as f32 * e).round().min(255.0) as u8)
                        });
                    }
                }
                Fault::None | Fault::Hidden => {}
            }
        }
        self.previous_left = Some(pair.left.clone());
        self.sensor.estimate(period, &pair)
    }
}

/// A docking in Jerlov II water from 700 mm, servoing by period 45, with
/// `fault` during periods 45..60.
fn dock_with(fault: Fault) -> Vec<seadock_dock::telemetry::TelemetryRow> {
    let mut config = DockConfig {
        seed: 8,
        timeout_s: 4.0,
        ..DockConfig::default()
    };
    config.scenario.water = WaterConfig::Jerlov {
        water_type: "II".parse().unwrap(),
    };
    config.scenario.start = StartPose {
        distance_mm: 700.0,
        lateral_mm: -40.0,
        depth_mm: 30.0,
        heading_deg: 4.0,
    };
    let mut sensor = FaultyCamera {
        sensor: RenderedSensor::new(&config).unwrap(),
        fault,
        during: DOCK_FAULT,
        previous_left: None,
    };
    let mut sink = Collect::default();
    run(&config, &mut sensor, &mut sink, &mut |_| {}).unwrap();
    sink.rows
}

/// When [`dock_with`]'s fault lasts.
const DOCK_FAULT: std::ops::Range<u64> = 45..60;

#[test]
fn the_dock_loop_with_a_camera_black_saturated_or_frozen_is_neutral_and_logs_it() {
    for (fault, left, right) in [
        (Fault::LeftBlack, "black", ""),
        (Fault::RightSaturated, "", "saturated"),
        (Fault::LeftFrozen, "frozen", ""),
    ] {
        let rows = dock_with(fault);
        let (from, to) = (DOCK_FAULT.start as usize, DOCK_FAULT.end as usize);
        assert!(rows.len() > to + 6, "{fault:?}: {} periods", rows.len());
        assert!(
            moving(&rows[from]) && ["servo", "docking"].contains(&rows[from].stage),
            "{fault:?}: servoing before the fault: {:?}",
            rows[from]
        );
        for (k, row) in rows.iter().enumerate().take(to).skip(from) {
            assert_eq!(
                (row.left_camera_fault, row.right_camera_fault, row.detected),
                (left, right, false),
                "{fault:?}: period {k}"
            );
            // No pose used: neutral from the next period on.
            assert!(
                !moving(&rows[k + 1]),
                "{fault:?}: period {}: {:?}",
                k + 1,
                rows[k + 1]
            );
        }
        assert_eq!(rows[from].health, "degraded", "{fault:?}");
        assert!(
            rows[from..to].iter().any(|r| r.health == "stale"),
            "{fault:?}"
        );
        assert!(
            rows[to..]
                .iter()
                .all(|r| r.left_camera_fault.is_empty() && r.right_camera_fault.is_empty()),
            "{fault:?}"
        );
        assert!(
            (to..to + 6).any(|k| moving(&rows[k])),
            "{fault:?}: servoing again"
        );
    }
}

#[test]
fn the_dock_loop_servos_through_an_exposure_step() {
    // Half the light for half a second: not a camera fault, the pose stays
    // in use (degraded at worst), the thrusters keep working.
    let rows = dock_with(Fault::Exposure(0.5));
    let (from, to) = (DOCK_FAULT.start as usize, DOCK_FAULT.end as usize);
    for (k, row) in rows.iter().enumerate().take(to).skip(from) {
        assert!(
            row.left_camera_fault.is_empty() && row.right_camera_fault.is_empty(),
            "period {k}"
        );
        assert_ne!(row.health, "stale", "period {k}: {row:?}");
    }
    let used = rows[from..to].iter().filter(|r| r.detected).count();
    assert!(used >= 12, "the pose used in {used} of 15 periods");
    assert!(rows[from + 1..=to].iter().filter(|r| moving(r)).count() >= 12);
}
