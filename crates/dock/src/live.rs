//! The docking loop on a vehicle: stereo frames from a live source (the
//! vehicle's cameras, decoded by FFmpeg) → the estimator (RM-GA, its
//! population kept from frame to frame) → the pose's health → the strategy
//! and the controller of [`crate::sim`], unchanged → thruster voltages → a
//! [`CommandSink`] (the MAVLink link: MANUAL_CONTROL), once per frame, at the
//! frames' pace.
//!
//! What differs from the simulation is only what a vehicle imposes:
//!
//! - Time is the frames' capture time (`t_s` of each frame, from the
//!   source's clock), so the controller's derivative and the strategy's
//!   timers run on when the images were taken, not on when they were
//!   processed; a frame's latency (capture → command) is measured, and
//!   with [`LiveConfig::compensate_latency`] the controller acts on the
//!   pose and rate carried over it to the present by
//!   [`crate::predictor::Predictor`] (a Kalman filter on the vehicle's model
//!   and the commands already sent) instead of the stale pose.
//! - There is no scripted pilot: until the strategy servos, the command is
//!   neutral (the pilot brings the vehicle into view); a pose that is not
//!   usable (fitness below 0.2, or stale) is neutral too.
//! - Docking is seen, not simulated: the run counts as docked once the
//!   completion stage is reached and the estimated pose puts the rod's tip
//!   at the face (within [`LiveConfig::home_gap_mm`]) or through it, inside
//!   the hole, on [`LiveConfig::home_frames`] consecutive frames.
//! - The run also ends when the source ends, when the strategy aborts, at
//!   the optional timeout, or when the caller's stop flag is raised
//!   (Ctrl-C); the sink is then told to finish (neutral, disarm).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use seadock_core::estimator::{DETECTION_THRESHOLD, PoseEstimator};
use seadock_core::geometry::MarkerPose;
use seadock_core::health::{CameraWatch, HealthConfig, HealthMonitor};
use seadock_core::sequence::{FrameSource, SourceCounters, SourcedFrame};
use seadock_io::latency::{FrameLatency, LatencySummary, LatencyTally};
use seadock_io::mavlink_link::{Commanded, Link, ThrusterVolts};
use seadock_io::overlay::{Caption, DockCaption, Overlay, OverlayWriter, Shown};

use crate::controller::{Controller, Gains, yaw_deg};
use crate::error::{DockError, Result};
use crate::predictor::{Predictor, PredictorNoise};
use crate::sim::{BACK_OFF, observe_pair};
use crate::station::DockGeometry;
use crate::strategy::{Action, Failure, Stage, Strategy, StrategyConfig};
use crate::telemetry::{TelemetryRow, TelemetrySink};
use crate::thruster::Voltages;

/// The live loop's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveConfig {
    /// The controller's gains (the simulation's).
    pub gains: Gains,
    /// The strategy (the simulation's).
    pub strategy: StrategyConfig,
    /// When the pose is healthy, degraded or stale.
    pub health: HealthConfig,
    /// Station and rod: where the rod is home.
    pub geometry: DockGeometry,
    /// RM-GA generations per frame.
    pub generations: u64,
    /// Act on the pose predicted to the present over each frame's latency
    /// (the default) rather than on the pose as measured.
    pub compensate_latency: bool,
    /// The predictor's noise.
    pub predictor: PredictorNoise,
    /// Consecutive frames with the rod home before the run counts as docked
    /// (3: a tenth of a second at 30 fps).
    pub home_frames: u32,
    /// How near the face the estimated tip counts as home, mm: the pose's
    /// noise along x_H at the docking distance (a few millimetres), so that
    /// a rod held in the hole at the face is seen there.
    pub home_gap_mm: f64,
    /// Seconds of frames after which the run ends as a timeout.
    pub timeout_s: Option<f64>,
}

impl Default for LiveConfig {
    fn default() -> Self {
        LiveConfig {
            gains: Gains::default(),
            strategy: StrategyConfig::default(),
            health: HealthConfig::default(),
            geometry: DockGeometry::default(),
            generations: 12,
            compensate_latency: true,
            predictor: PredictorNoise::default(),
            home_frames: 3,
            home_gap_mm: 5.0,
            timeout_s: None,
        }
    }
}

/// Where the loop's commands go: the vehicle.
pub trait CommandSink {
    /// Sends the command that follows a frame: `volts` (or neutral for
    /// `None`), with the frame's usable `pose` and its capture time
    /// (`capture_unix_s`, Unix seconds, where known). Returns whether the
    /// vehicle was commanded (`false`: it is silent and nothing was sent).
    fn send(
        &mut self,
        volts: Option<&Voltages>,
        pose: Option<&MarkerPose>,
        capture_unix_s: Option<f64>,
    ) -> Result<bool>;

    /// The vehicle's roll and pitch, degrees, where it reports them.
    fn attitude_deg(&self) -> Option<[f64; 2]>;

    /// The run is over: a last neutral command and whatever undoes what the
    /// sink did (disarming what it armed).
    fn finish(&mut self) -> Result<()>;
}

/// The MAVLink link as a [`CommandSink`]: MANUAL_CONTROL every frame
/// (arming first when the link was asked to), and with `odometry` the
/// marker's relative pose as ODOMETRY and VISION_POSITION_ESTIMATE.
pub struct MavlinkSink {
    /// The link.
    pub link: Link,
    /// Send the pose too.
    pub odometry: bool,
}

fn volts(v: &Voltages) -> ThrusterVolts {
    let [surge, sway, heave, yaw] = v.0;
    ThrusterVolts {
        surge,
        sway,
        heave,
        yaw,
    }
}

impl CommandSink for MavlinkSink {
    fn send(
        &mut self,
        command: Option<&Voltages>,
        pose: Option<&MarkerPose>,
        capture_unix_s: Option<f64>,
    ) -> Result<bool> {
        self.link.arm_if_asked()?;
        let sent = self.link.send_manual_control(command.map(volts).as_ref())?;
        if let (true, Some(pose), Commanded::Sent(_)) = (self.odometry, pose, sent) {
            let usec = (capture_unix_s.unwrap_or(0.0).max(0.0) * 1e6).round() as u64;
            self.link.send_odometry(pose, usec)?;
            self.link.send_vision_position_estimate(pose, usec)?;
        }
        Ok(matches!(sent, Commanded::Sent(_)))
    }

    fn attitude_deg(&self) -> Option<[f64; 2]> {
        let a = self.link.vehicle().attitude_rad?;
        Some([f64::from(a[0]).to_degrees(), f64::from(a[1]).to_degrees()])
    }

    fn finish(&mut self) -> Result<()> {
        self.link.send_manual_control(None)?;
        self.link.disarm_if_armed()?;
        Ok(())
    }
}

/// How a live run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiveEnd {
    /// The rod is home (as the estimated pose sees it).
    Docked,
    /// The strategy gave up (the marker lost too often, or the timeout).
    Aborted(Failure),
    /// The video source ended.
    SourceEnded,
    /// The caller stopped it (Ctrl-C).
    Interrupted,
}

impl LiveEnd {
    /// The end's name as the summary writes it.
    pub fn name(self) -> &'static str {
        match self {
            LiveEnd::Docked => "docked",
            LiveEnd::Aborted(f) => f.name(),
            LiveEnd::SourceEnded => "source ended",
            LiveEnd::Interrupted => "interrupted",
        }
    }
}

/// What a live run did.
#[derive(Debug, Clone)]
pub struct LiveOutcome {
    /// How it ended.
    pub end: LiveEnd,
    /// The last stage reached.
    pub stage: Stage,
    /// Frames processed.
    pub frames: u64,
    /// Capture time of the last frame, s from the first.
    pub t_s: f64,
    /// Frames whose command reached the vehicle.
    pub commanded: u64,
    /// Each stage's start, s.
    pub stage_times_s: Vec<(Stage, f64)>,
    /// The frames' latencies, tallied.
    pub latency: LatencySummary,
    /// What the source left out.
    pub counters: SourceCounters,
}

impl std::fmt::Display for LiveOutcome {
    /// The one-line summary: the end, the stage, frames and latency.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at {:.2} s in stage {}; {} frames, {} commanded, {} dropped; {}",
            self.end.name(),
            self.t_s,
            self.stage.name(),
            self.frames,
            self.commanded,
            self.counters.dropped,
            self.latency
        )
    }
}

/// Each frame's latency as a CSV, the columns of `track --latency`, flushed
/// per row.
pub struct LatencyCsv {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl LatencyCsv {
    /// Creates `path` with its header.
    pub fn create(path: &Path) -> Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| DockError::io(path, e))?;
        let mut csv = LatencyCsv {
            path: path.to_path_buf(),
            out: std::io::BufWriter::new(file),
        };
        csv.line("frame,t_s,capture_to_decoded_ms,decoded_to_pose_ms,pose_to_command_ms,total_ms")?;
        Ok(csv)
    }

    fn line(&mut self, text: &str) -> Result<()> {
        writeln!(self.out, "{text}")
            .and_then(|()| self.out.flush())
            .map_err(|e| DockError::io(&self.path, e))
    }

    fn row(&mut self, frame: u64, t_s: f64, l: &FrameLatency) -> Result<()> {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
        self.line(&format!(
            "{frame},{t_s},{},{:.3},{},{:.3}",
            opt(l.capture_to_decoded_ms),
            l.decoded_to_pose_ms,
            opt(l.pose_to_command_ms),
            l.total_ms
        ))
    }
}

/// Where the live loop writes as it goes.
pub struct LiveLogs<'a> {
    /// One telemetry row per frame (the simulation's rows; what a vehicle
    /// cannot know, the true pose and the thrust, is NaN).
    pub telemetry: &'a mut dyn TelemetrySink,
    /// Each frame's latency, where asked.
    pub latency: Option<&'a mut LatencyCsv>,
    /// Each frame's overlay (both images, the pose, its health, the stage
    /// and the commands), where asked.
    pub overlay: Option<(&'a Overlay, &'a mut OverlayWriter)>,
}

/// Runs the docking on `source`'s frames with `estimator`, commanding
/// `sink` (a vehicle with `vehicle`'s dynamics and `thrusters`, for the
/// predictor), until docked, aborted, the source's end or `stop`.
#[allow(clippy::too_many_arguments)]
pub fn run_live<S>(
    config: &LiveConfig,
    vehicle: &crate::vehicle::VehicleParams,
    thrusters: crate::thruster::ThrusterConfig,
    estimator: &mut PoseEstimator,
    source: &mut S,
    sink: &mut dyn CommandSink,
    logs: LiveLogs<'_>,
    stop: &AtomicBool,
) -> Result<LiveOutcome>
where
    S: FrameSource,
    S::Error: Into<DockError>,
{
    let LiveLogs {
        telemetry,
        mut latency,
        mut overlay,
    } = logs;
    let mut controller = Controller::new(config.gains);
    let mut predictor = Predictor::new(vehicle, thrusters, config.predictor);
    let mut strategy = Strategy::new(config.strategy);
    let mut health = HealthMonitor::new(config.health);
    let mut cameras = CameraWatch::new();
    let mut latencies = LatencyTally::new();
    let (mut frames, mut commanded, mut home) = (0u64, 0u64, 0u32);
    let mut last_t: Option<f64> = None;
    let mut t = 0.0;
    let end = loop {
        if stop.load(Ordering::Relaxed) {
            break LiveEnd::Interrupted;
        }
        let SourcedFrame { frame, timing } = match source.next_frame() {
            None => break LiveEnd::SourceEnded,
            Some(frame) => frame.map_err(Into::into)?,
        };
        t = frame.t_s;
        let period = frames;
        let mut obs = observe_pair(
            estimator,
            config.generations,
            period,
            &frame.left,
            &frame.right,
            &mut cameras,
        )?;
        let pose_done = Instant::now();
        let state_health = health.update_with_cameras(t, obs.fitness, &obs.camera_faults);
        let usable = obs.camera_faults.is_none() && obs.fitness >= DETECTION_THRESHOLD;
        let dt = last_t.map_or(0.0, |l| (t - l).max(0.0));
        last_t = Some(t);
        // How old the frame is now: its capture (where the source knows it)
        // to this moment.
        let age_s = timing.as_ref().map_or(0.0, |tm| {
            tm.capture_to_decoded.unwrap_or_default().as_secs_f64()
                + tm.decoded.elapsed().as_secs_f64()
        });
        let capture_unix_s = timing
            .as_ref()
            .and_then(|tm| tm.capture_to_decoded)
            .map(|_| {
                let now = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .unwrap_or_default();
                now.as_secs_f64() - age_s
            });
        let action = strategy.step(t, dt, state_health, usable.then_some(&obs.pose));
        let now = t + age_s;
        let (command, set_x) = match action {
            Action::Servo(set) if config.compensate_latency => {
                let m = obs.pose.translation_mm();
                let measured = [m.x, m.y, m.z, yaw_deg(&obs.pose)];
                let (p, rate) = predictor.update(measured, t, now);
                (
                    Some(controller.voltages_from_state(p, rate, &set)),
                    Some(set.x_mm),
                )
            }
            Action::Servo(set) => (
                Some(controller.voltages(&obs.pose, &set, dt)),
                Some(set.x_mm),
            ),
            Action::BackOff => {
                controller.reset();
                predictor.reset();
                (Some(BACK_OFF), None)
            }
            Action::Pilot | Action::Neutral | Action::Stop => {
                controller.reset();
                predictor.reset();
                (None, None)
            }
        };
        predictor.commanded(command.unwrap_or(Voltages::NEUTRAL), now);
        let sent = sink.send(
            command.as_ref(),
            usable.then_some(&obs.pose),
            capture_unix_s,
        )?;
        let command_done = Instant::now();
        commanded += u64::from(sent);
        if let Some(timing) = &timing {
            let l = FrameLatency::new(timing, pose_done, sent.then_some(command_done));
            if let Some(csv) = latency.as_deref_mut() {
                csv.row(frame.index as u64, t, &l)?;
            }
            latencies.add(&l);
        }
        if let Some((drawer, writer)) = overlay.as_mut() {
            let shown = Shown {
                pose: obs.pose,
                fitness: obs.fitness,
                detected: usable,
                generations: obs.generations,
                elapsed_ms: timing.as_ref().map_or(f64::NAN, |tm| {
                    pose_done
                        .saturating_duration_since(tm.decoded)
                        .as_secs_f64()
                        * 1000.0
                }),
            };
            let caption = Caption {
                health: Some(state_health),
                camera_faults: obs.camera_faults,
                dock: Some(DockCaption {
                    stage: strategy.stage().name(),
                    volts: command.map(|v| v.0),
                }),
            };
            writer
                .write(frame.index, &drawer.draw(&frame, &shown, &caption))
                .map_err(DockError::Overlay)?;
        }
        let placement = config.geometry.placement(&obs.pose);
        let through = usable
            && placement.gap_mm <= config.home_gap_mm
            && placement.offset_mm <= config.geometry.clearance_mm();
        home = if through && strategy.stage() == Stage::Complete {
            home + 1
        } else {
            0
        };
        for g in &mut obs.genes {
            g.t_s = t;
        }
        let applied = command.unwrap_or(Voltages::NEUTRAL).0;
        let [roll, pitch] = sink.attitude_deg().unwrap_or([f64::NAN; 2]);
        let row = TelemetryRow {
            roll_deg: roll,
            pitch_deg: pitch,
            ..TelemetryRow::measured(
                period,
                t,
                &strategy,
                state_health,
                &obs,
                usable,
                set_x,
                applied,
                &placement,
            )
        };
        telemetry.record(&row, &obs.genes)?;
        frames += 1;
        if home >= config.home_frames {
            break LiveEnd::Docked;
        }
        if config.timeout_s.is_some_and(|limit| t >= limit) {
            strategy.fail(Failure::Timeout);
        }
        if let Some(f) = strategy.failure() {
            break LiveEnd::Aborted(f);
        }
    };
    sink.finish()?;
    Ok(LiveOutcome {
        end,
        stage: strategy.stage(),
        frames,
        t_s: t,
        commanded,
        stage_times_s: strategy
            .transitions()
            .iter()
            .map(|&(t, s)| (s, t))
            .collect(),
        latency: latencies.summary(),
        counters: source.counters(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{DockConfig, RenderedSensor, View};
    use crate::telemetry::Collect;
    use nalgebra::{UnitQuaternion, Vector3};
    use seadock_core::estimator::EstimatorConfig;
    use seadock_core::ga::RmGa;
    use seadock_core::marker::MarkerModel;
    use seadock_core::optim::SearchSpace;
    use seadock_core::sequence::{Frames, SequenceFrame};

    /// What the loop sent, frame by frame.
    #[derive(Default)]
    struct Recorded {
        sent: Vec<(Option<Voltages>, bool)>,
        finished: u32,
    }

    impl CommandSink for Recorded {
        fn send(
            &mut self,
            volts: Option<&Voltages>,
            pose: Option<&MarkerPose>,
            _: Option<f64>,
        ) -> Result<bool> {
            self.sent.push((volts.copied(), pose.is_some()));
            Ok(true)
        }

        fn attitude_deg(&self) -> Option<[f64; 2]> {
            None
        }

        fn finish(&mut self) -> Result<()> {
            self.finished += 1;
            Ok(())
        }
    }

    /// The marker 700 mm ahead, 40 mm to starboard, turned 3°, in clear
    /// water: `n` frames stamped `t_s[k]`, the marker hidden from frame
    /// `hide_from` on.
    fn frames(
        n: usize,
        hide_from: usize,
        t_s: &[f64],
    ) -> Frames<std::vec::IntoIter<Result<SequenceFrame>>> {
        let mut config = DockConfig::default();
        config.scenario.water = seadock_sim::WaterConfig::default();
        let seen = RenderedSensor::new(&config).unwrap();
        config.show_marker = false;
        let hidden = RenderedSensor::new(&config).unwrap();
        let pose = MarkerPose::from_parts(
            Vector3::new(700.0, 40.0, 10.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 3f64.to_radians()),
        );
        let view = View {
            down: [0.0, 0.0, 1.0],
            depth_mm: 1000.0,
        };
        let frames: Vec<_> = (0..n)
            .map(|k| {
                let sensor = if k < hide_from { &seen } else { &hidden };
                let pair = sensor.render(k as u64, &pose, &view)?;
                Ok(SequenceFrame {
                    index: k,
                    t_s: t_s[k],
                    left: pair.left,
                    right: pair.right,
                    truth: None,
                })
            })
            .collect();
        Frames::new(frames.into_iter())
    }

    /// Runs the live loop (RM-GA seeded `seed`, 40 generations a frame) on
    /// `source` into `sink` and `logs`.
    fn run<S>(
        seed: u64,
        source: &mut S,
        sink: &mut Recorded,
        logs: LiveLogs<'_>,
        stop: &AtomicBool,
    ) -> LiveOutcome
    where
        S: FrameSource,
        S::Error: Into<DockError>,
    {
        let config = DockConfig::default();
        let solver = RmGa::new(config.estimator.ga, SearchSpace::default(), seed).unwrap();
        let mut estimator = PoseEstimator::new(
            config.rig(),
            MarkerModel::default(),
            EstimatorConfig::default(),
            solver,
        )
        .unwrap();
        let live = LiveConfig {
            generations: 40,
            ..LiveConfig::default()
        };
        run_live(
            &live,
            &config.vehicle,
            config.thrusters,
            &mut estimator,
            source,
            sink,
            logs,
            stop,
        )
        .unwrap()
    }

    #[test]
    fn neutral_while_warming_up_servo_when_healthy_neutral_from_the_frame_the_marker_hides() {
        // Frames 0-11 see the marker, 12-17 do not, at 30 fps.
        let clock: Vec<f64> = (0..18).map(|k| k as f64 / 30.0).collect();
        let mut source = frames(18, 12, &clock);
        let (mut sink, mut telemetry) = (Recorded::default(), Collect::default());
        let dir = tempfile::tempdir().unwrap();
        let drawer = Overlay::new(DockConfig::default().rig(), MarkerModel::default());
        let mut writer =
            OverlayWriter::create(None, Some(dir.path()), drawer.size(), 30.0).unwrap();
        let logs = LiveLogs {
            telemetry: &mut telemetry,
            latency: None,
            overlay: Some((&drawer, &mut writer)),
        };
        let stop = AtomicBool::new(false);
        let outcome = run(3, &mut source, &mut sink, logs, &stop);
        assert_eq!(
            (outcome.end, outcome.frames, sink.finished),
            (LiveEnd::SourceEnded, 18, 1)
        );
        assert_eq!(telemetry.rows.len(), 18);
        assert!(telemetry.rows[0].true_x_mm.is_nan());
        // An overlay per frame, its banner's third line (the stage and the
        // voltages) drawn.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 18);
        let still = image::open(dir.path().join("000005.png"))
            .unwrap()
            .to_rgb8();
        let banner = seadock_io::overlay::BANNER_PX;
        let line3 = (0..400).flat_map(|x| (46..banner - 2).map(move |y| (x, y)));
        assert!(
            line3
                .filter(|&(x, y)| still.get_pixel(x, y).0[0] > 150)
                .count()
                > 100,
            "text on the third line"
        );
        // Warming up: detected, but neutral (no voltages) for the first
        // frames; then servoing: the marker beyond 600 mm and to starboard
        // asks for thrust forward and to starboard (below 2.5 V).
        assert_eq!(sink.sent[0], (None, true));
        let servo: Vec<_> = sink.sent[..12].iter().filter_map(|s| s.0).collect();
        assert!(servo.len() >= 8, "{:?}", sink.sent);
        assert!(
            servo.iter().all(|v| v.0[0] < 2.5 && v.0[1] < 2.5),
            "{servo:?}"
        );
        // From the first frame without the marker: no pose, neutral.
        assert!(
            sink.sent[12..].iter().all(|s| *s == (None, false)),
            "{:?}",
            &sink.sent[12..]
        );
        // Interrupted before the first frame: nothing sent, the sink finished.
        stop.store(true, Ordering::Relaxed);
        let mut none = Frames::new(std::iter::empty::<Result<SequenceFrame, DockError>>());
        let mut sink = Recorded::default();
        let logs = LiveLogs {
            telemetry: &mut telemetry,
            latency: None,
            overlay: None,
        };
        let outcome = run(3, &mut none, &mut sink, logs, &stop);
        assert_eq!(
            (outcome.end, sink.sent.len(), sink.finished),
            (LiveEnd::Interrupted, 0, 1)
        );
    }

    #[test]
    fn a_cpu_stall_and_clock_jumps_neither_stop_nor_upset_the_servoing() {
        // The marker seen throughout; the frames' clock: 30 fps, a stall of
        // 0.3 s before frame 10, a jump of +10 s before frame 14 and one of
        // -20 s before frame 18.
        let mut t = 0.0;
        let clock: Vec<f64> = (0..24)
            .map(|k| {
                t += match k {
                    0 => 0.0,
                    10 => 0.3,
                    14 => 10.0,
                    18 => -20.0,
                    _ => 1.0 / 30.0,
                };
                t
            })
            .collect();
        let mut source = frames(24, 24, &clock);
        let (mut sink, mut telemetry) = (Recorded::default(), Collect::default());
        let logs = LiveLogs {
            telemetry: &mut telemetry,
            latency: None,
            overlay: None,
        };
        let outcome = run(4, &mut source, &mut sink, logs, &AtomicBool::new(false));
        assert_eq!((outcome.end, outcome.frames), (LiveEnd::SourceEnded, 24));
        // Servoing from the warm-up on, through the stall and both jumps:
        // every command in range, toward the marker, none stale.
        let rows = &telemetry.rows;
        for (k, (row, sent)) in rows.iter().zip(&sink.sent).enumerate().skip(4) {
            assert_ne!(row.health, "stale", "frame {k}: {row:?}");
            let v = sent.0.unwrap_or_else(|| panic!("frame {k}: no command"));
            assert!(
                v.0.iter().all(|x| x.is_finite() && (0.0..=5.0).contains(x)),
                "frame {k}: {v:?}"
            );
            assert!(v.0[0] < 2.5, "frame {k}: forward, {v:?}");
        }
    }
}
