//! A simulated vehicle in real time, for docking across processes without
//! hardware (`seadock sim-vehicle`): the simulation's vehicle dynamics,
//! thrusters, sea and station run on the wall clock; the commands come from
//! a [`VehicleIo`] (MAVLink as an ArduSub vehicle: [`MavlinkVehicle`]) and
//! the cameras' rendered pairs go side by side to a [`FrameOut`] (FFmpeg
//! streaming them live).
//!
//! - Dynamics at 1 ms steps, caught up to the wall clock between frames.
//!   Each command applies from the moment it arrived, never earlier; a
//!   command older than [`SimVehicleConfig::failsafe_s`] is neutral
//!   (ArduSub's pilot-input failsafe), and so is every command while the
//!   vehicle is disarmed (ArduSub gives no thrust disarmed).
//! - Frames at [`SimVehicleConfig::fps`], rendered from the true relative
//!   pose (the renderer of [`crate::sim`], its light following the vehicle's
//!   depth and attitude); a frame late by more than a period is skipped, not
//!   queued.
//! - Once the rod enters the hole (or strikes the face) the vehicle is held
//!   there, as the rod is in the station; the run ends when it is then
//!   disarmed, [`SimVehicleConfig::linger_s`] later, at
//!   [`SimVehicleConfig::duration_s`], or when the caller's stop flag is
//!   raised.
//! - Its true state is logged every frame as a JSON line
//!   ([`StateRow`]), with an event line when the rod enters or strikes and
//!   a last line with the outcome ([`SimVehicleOutcome`]).

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use image::RgbImage;
use serde::Serialize;

use seadock_io::ffmpeg::Encoder;
use seadock_io::mavlink_link::ManualControl;
use seadock_io::mavlink_vehicle::VehicleEndpoint;

use crate::controller::yaw_deg;
use crate::error::{DockError, Result};
use crate::sim::{DockConfig, RenderedSensor, View, relative_pose, start_state};
use crate::station::Contact;
use crate::thruster::{Thrusters, Voltages};
use crate::vehicle::Vehicle;

/// The simulated vehicle's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimVehicleConfig {
    /// The vehicle, thrusters, sea, water, start, station and the rig's
    /// image scale of the simulation (its estimator settings beyond the
    /// rig and the noise are unused).
    pub dock: DockConfig,
    /// Frames per second streamed.
    pub fps: f64,
    /// A command older than this is neutral, s (ArduSub's pilot-input
    /// failsafe, `FS_PILOT_TIMEOUT`, defaults to 1 s).
    pub failsafe_s: f64,
    /// Wall seconds after which the run ends.
    pub duration_s: f64,
    /// Wall seconds the run goes on after the rod entered or struck.
    pub linger_s: f64,
    /// Seconds between status reports (heartbeat, attitude, battery).
    pub status_period_s: f64,
}

impl Default for SimVehicleConfig {
    /// Clear water, calm sea, half resolution, 1 m in front of the station
    /// facing it, 30 fps.
    fn default() -> Self {
        let mut dock = DockConfig::default();
        dock.scenario.water = seadock_sim::WaterConfig::Clear(Default::default());
        dock.scenario.sea.waves.height_mm = 0.0;
        dock.scenario.sea.current.speed_mm_s = 0.0;
        dock.scenario.start = crate::sim::StartPose {
            distance_mm: 1000.0,
            lateral_mm: 0.0,
            depth_mm: 0.0,
            heading_deg: 0.0,
        };
        SimVehicleConfig {
            dock,
            fps: 30.0,
            failsafe_s: 1.0,
            duration_s: 120.0,
            linger_s: 3.0,
            status_period_s: 0.25,
        }
    }
}

/// The vehicle's side of its link.
pub trait VehicleIo {
    /// The newest command and how long ago it arrived, if any came.
    fn command(&self) -> Option<(Voltages, Duration)>;
    /// Whether the vehicle is armed.
    fn armed(&self) -> bool;
    /// Reports the vehicle's attitude (roll, pitch, yaw, rad) and rates
    /// (rad/s) `t_ms` after the start.
    fn report(&mut self, t_ms: u32, attitude_rad: [f64; 3], rates_rad_s: [f64; 3]) -> Result<()>;
    /// Arm and disarm commands received so far.
    fn arm_commands(&self) -> (u32, u32);
}

/// A BlueROV2's battery, mV, as SYS_STATUS reports it: four cells of
/// Blue Robotics' 14.8 V Li-ion pack at nominal voltage.
const BATTERY_MV: u16 = 14_800;

/// [`VehicleEndpoint`] as the vehicle's link: MANUAL_CONTROL mapped back to
/// voltages by [`ManualControl::to_volts`].
pub struct MavlinkVehicle(pub VehicleEndpoint);

impl VehicleIo for MavlinkVehicle {
    fn command(&self) -> Option<(Voltages, Duration)> {
        let (axes, at): (ManualControl, Instant) = self.0.inbox().manual?;
        let v = axes.to_volts();
        Some((Voltages([v.surge, v.sway, v.heave, v.yaw]), at.elapsed()))
    }

    fn armed(&self) -> bool {
        self.0.inbox().armed
    }

    fn report(&mut self, t_ms: u32, a: [f64; 3], r: [f64; 3]) -> Result<()> {
        let f = |v: [f64; 3]| v.map(|x| x as f32);
        self.0.send_status(t_ms, f(a), f(r), BATTERY_MV)?;
        Ok(())
    }

    fn arm_commands(&self) -> (u32, u32) {
        let inbox = self.0.inbox();
        (inbox.arm_commands, inbox.disarm_commands)
    }
}

/// Where the rendered side-by-side frames go.
pub trait FrameOut {
    /// Sends one frame.
    fn write(&mut self, frame: &RgbImage) -> Result<()>;
}

impl FrameOut for Encoder {
    fn write(&mut self, frame: &RgbImage) -> Result<()> {
        Ok(Encoder::write(self, frame)?)
    }
}

/// The vehicle's true state in one frame, a JSON line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateRow {
    /// Frame index.
    pub frame: u64,
    /// Wall time since the start, s.
    pub t_s: f64,
    /// Whether the vehicle is armed.
    pub armed: bool,
    /// Whether a fresh command is applied (not the failsafe's neutral).
    pub commanded: bool,
    /// The voltages applied `[surge, sway, heave, yaw]`, V.
    pub volts: [f64; 4],
    /// Σ_H's origin in W, mm.
    pub position_mm: [f64; 3],
    /// Heading, degrees.
    pub heading_deg: f64,
    /// The marker in Σ_H: x, y, z, mm.
    pub marker_mm: [f64; 3],
    /// The marker's yaw in Σ_H, degrees.
    pub marker_yaw_deg: f64,
    /// The rod's tip in front of the face, mm.
    pub rod_gap_mm: f64,
    /// The rod's axis from the hole's, mm.
    pub rod_offset_mm: f64,
    /// Whether the rod is in the hole.
    pub docked: bool,
}

/// How the simulated vehicle's run ended, its log's last line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimVehicleOutcome {
    /// Always "end".
    pub event: &'static str,
    /// Whether the rod entered the hole.
    pub docked: bool,
    /// Whether it struck the face outside.
    pub struck: bool,
    /// Wall time of the entry or strike, s from the start.
    pub contact_t_s: Option<f64>,
    /// The rod's axis from the hole's at the face, mm.
    pub insertion_error_mm: Option<f64>,
    /// Frames streamed.
    pub frames: u64,
    /// Frames skipped because rendering fell behind.
    pub skipped: u64,
    /// Wall seconds run.
    pub t_s: f64,
    /// Arm commands received.
    pub arm_commands: u32,
    /// Disarm commands received.
    pub disarm_commands: u32,
    /// Median rendering time per frame, ms.
    pub render_p50_ms: Option<f64>,
}

/// The command applied over time: each from its arrival.
struct Applied {
    previous: Voltages,
    current: Voltages,
    /// Arrival of `current`, s of simulated (= wall) time.
    since_s: f64,
}

impl Applied {
    fn at(&self, t_s: f64, failsafe_s: f64) -> (Voltages, bool) {
        if t_s < self.since_s {
            (self.previous, true)
        } else if t_s - self.since_s > failsafe_s {
            (Voltages::NEUTRAL, false)
        } else {
            (self.current, true)
        }
    }
}

fn write_line(out: &mut dyn Write, value: &impl Serialize) -> Result<()> {
    let io = |e: std::io::Error| DockError::io("<vehicle log>", e);
    serde_json::to_writer(&mut *out, value).map_err(|e| io(e.into()))?;
    out.write_all(b"\n").and_then(|()| out.flush()).map_err(io)
}

/// Runs the vehicle in real time until the stop flag, the duration or the
/// end of its linger after a contact, streaming frames to `frames`, obeying
/// `io`, logging to `log`.
pub fn run_vehicle(
    config: &SimVehicleConfig,
    io: &mut dyn VehicleIo,
    frames: &mut dyn FrameOut,
    log: &mut dyn Write,
    stop: &AtomicBool,
) -> Result<SimVehicleOutcome> {
    let dock = &config.dock;
    dock.validate()?;
    let positive = |name: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(seadock_core::error::ConfigError::new(
                name,
                format!("must be positive, got {v}"),
            ))
        }
    };
    positive("fps", config.fps)?;
    positive("duration_s", config.duration_s)?;
    let sensor = RenderedSensor::new(dock)?;
    let mut vehicle = Vehicle::new(dock.vehicle, start_state(&dock.scenario.start));
    let mut thrusters = Thrusters::new(dock.thrusters);
    let geometry = &dock.geometry;
    let step_s = 0.001;
    let mut applied = Applied {
        previous: Voltages::NEUTRAL,
        current: Voltages::NEUTRAL,
        since_s: f64::NEG_INFINITY,
    };
    let start = Instant::now();
    let frame_s = 1.0 / config.fps;
    let (mut t_sim, mut next_frame_s, mut next_status_s) = (0.0, 0.0, 0.0);
    let (mut frame, mut skipped) = (0u64, 0u64);
    let mut placement = geometry.placement(&relative_pose(vehicle.state()));
    let mut contact: Option<(Contact, f64, f64)> = None;
    let mut render_ms = Vec::new();
    let mut commanded = false;
    let mut volts = Voltages::NEUTRAL;
    loop {
        let now_s = start.elapsed().as_secs_f64();
        // After a contact the run ends once the companion disarms the
        // vehicle (its run is over) or the linger has passed.
        let settled = contact.is_some_and(|(_, t, _)| now_s >= t + config.linger_s)
            || (contact.is_some() && !io.armed());
        if stop.load(Ordering::Relaxed) || now_s >= config.duration_s || settled {
            break;
        }
        // Newest command, applied from its arrival (a message read again
        // is the same arrival, give or take the reading's microseconds).
        if let Some((v, age)) = io.command() {
            let arrived = now_s - age.as_secs_f64();
            if arrived > applied.since_s + 0.001 {
                applied.previous = applied.current;
                applied.current = v;
                applied.since_s = arrived.max(t_sim);
            }
        }
        let armed = io.armed();
        while t_sim + step_s <= now_s && contact.is_none() {
            let (v, fresh) = applied.at(t_sim, config.failsafe_s);
            (volts, commanded) = if armed {
                (v, fresh)
            } else {
                (Voltages::NEUTRAL, false)
            };
            let wrench = thrusters.step(&volts, step_s);
            let fluid = dock
                .scenario
                .sea
                .fluid_at(vehicle.state().position_m, t_sim);
            vehicle.step(&wrench, &fluid, step_s);
            t_sim += step_s;
            let pose = relative_pose(vehicle.state());
            let after = geometry.placement(&pose);
            match geometry.contact(&placement, &after, &pose) {
                Contact::Free => {}
                c => {
                    contact = Some((c, t_sim, after.offset_mm));
                    let event = serde_json::json!({
                        "event": if c == Contact::Entered { "docked" } else { "struck" },
                        "t_s": t_sim,
                        "insertion_error_mm": after.offset_mm,
                    });
                    write_line(log, &event)?;
                }
            }
            placement = after;
        }
        if contact.is_some() {
            // Held in the station: the clock goes on, the vehicle does not.
            t_sim = now_s;
        }
        let state = *vehicle.state();
        if now_s >= next_status_s {
            let t_ms = (now_s * 1000.0) as u32;
            io.report(t_ms, state.attitude_rad, state.rate_rad_s)?;
            next_status_s = now_s + config.status_period_s;
        }
        if now_s >= next_frame_s {
            let truth = relative_pose(&state);
            let down = state.down_in_vehicle();
            let view = View {
                down: [down.x as f32, down.y as f32, down.z as f32],
                depth_mm: (state.position_m[2] * 1000.0) as f32,
            };
            let rendered = Instant::now();
            let pair = sensor.render(frame, &truth, &view)?;
            let (w, h) = pair.left.dimensions();
            let mut sbs = RgbImage::new(w * 2, h);
            image::imageops::replace(&mut sbs, &pair.left, 0, 0);
            image::imageops::replace(&mut sbs, &pair.right, i64::from(w), 0);
            render_ms.push(rendered.elapsed().as_secs_f64() * 1000.0);
            frames.write(&sbs)?;
            let t = truth.translation_mm();
            let row = StateRow {
                frame,
                t_s: now_s,
                armed,
                commanded,
                volts: volts.0,
                position_mm: state.position_m.map(|p| p * 1000.0),
                heading_deg: state.attitude_rad[2].to_degrees(),
                marker_mm: [t.x, t.y, t.z],
                marker_yaw_deg: yaw_deg(&truth),
                rod_gap_mm: placement.gap_mm,
                rod_offset_mm: placement.offset_mm,
                docked: matches!(contact, Some((Contact::Entered, _, _))),
            };
            write_line(log, &row)?;
            frame += 1;
            next_frame_s += frame_s;
            let late = start.elapsed().as_secs_f64() - next_frame_s;
            if late > frame_s {
                let behind = (late / frame_s).floor();
                skipped += behind as u64;
                next_frame_s += behind * frame_s;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let (arms, disarms) = io.arm_commands();
    let outcome = SimVehicleOutcome {
        event: "end",
        docked: matches!(contact, Some((Contact::Entered, _, _))),
        struck: matches!(contact, Some((Contact::Struck, _, _))),
        contact_t_s: contact.map(|c| c.1),
        insertion_error_mm: contact.map(|c| c.2),
        frames: frame,
        skipped,
        t_s: start.elapsed().as_secs_f64(),
        arm_commands: arms,
        disarm_commands: disarms,
        render_p50_ms: seadock_core::stats::quantile(&render_ms, 0.5),
    };
    write_line(log, &outcome)?;
    Ok(outcome)
}
