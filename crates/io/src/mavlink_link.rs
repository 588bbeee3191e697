//! The MAVLink link to an ArduSub vehicle (ardupilotmega dialect), with
//! seadock as the vehicle's companion computer.
//!
//! - It sends a HEARTBEAT every period as an onboard controller:
//!   `MAV_TYPE_ONBOARD_CONTROLLER`, `MAV_AUTOPILOT_INVALID` (it is not an
//!   autopilot), `base_mode` empty (in particular never
//!   `MAV_MODE_FLAG_SAFETY_ARMED`: nothing of seadock claims the vehicle is
//!   armed), `custom_mode` 0, `MAV_STATE_ACTIVE`, MAVLink version 3.
//! - It reads the vehicle's HEARTBEAT (mode, armed), ATTITUDE and SYS_STATUS
//!   into a [`VehicleState`].
//! - [`Link::send_manual_control`] sends MANUAL_CONTROL from the thruster
//!   voltages of the paper's Eqs. (2)–(5), mapped as [`ManualControl::from_volts`]
//!   documents; neutral when there is no fresh, healthy command; nothing at
//!   all once the vehicle's heartbeat has been missing longer than
//!   [`LinkConfig::vehicle_timeout`] (ArduSub's own failsafe then holds the
//!   vehicle), as ArduSub's pilot-input failsafe expects.
//! - [`Link::send_vision_position_estimate`] sends the marker's relative pose.
//! - A dry run sends nothing and prints each message it would send.
//!
//! seadock never arms the vehicle: no message here arms.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::ardupilotmega::{
    ATTITUDE_DATA, HEARTBEAT_DATA, MANUAL_CONTROL_DATA, MavAutopilot, MavMessage, MavModeFlag,
    MavState, MavType, VISION_POSITION_ESTIMATE_DATA,
};
use mavlink::{MavConnection, MavHeader};
use seadock_core::geometry::MarkerPose;

/// What went wrong with the link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The URL could not be opened.
    #[error("{url}: cannot open the MAVLink link: {source}")]
    Connect {
        /// The URL (`udpout:127.0.0.1:14550`, `serial:/dev/ttyACM0:115200`).
        url: String,
        /// What the connection said.
        source: std::io::Error,
    },
    /// A message could not be sent.
    #[error("{url}: cannot send {message}: {reason}")]
    Send {
        /// The URL.
        url: String,
        /// The message's name.
        message: &'static str,
        /// What failed.
        reason: String,
    },
}

/// How the link behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// The connection: `udpout:HOST:PORT`, `udpin:HOST:PORT`, `tcpout:…`,
    /// `serial:/dev/ttyACM0:115200`.
    pub url: String,
    /// seadock's MAVLink system id: the vehicle's (1 on a BlueROV2), as a
    /// component of that vehicle.
    pub system_id: u8,
    /// seadock's component id: `MAV_COMP_ID_ONBOARD_COMPUTER` (191).
    pub component_id: u8,
    /// The vehicle's system id, the target of MANUAL_CONTROL.
    pub target_system: u8,
    /// Time between seadock's heartbeats (MAVLink's convention: 1 Hz).
    pub heartbeat_period: Duration,
    /// With no vehicle heartbeat for longer than this, commanding stops.
    /// 3 s: three missed heartbeats at MAVLink's 1 Hz.
    pub vehicle_timeout: Duration,
    /// Print each message instead of sending it.
    pub dry_run: bool,
}

impl LinkConfig {
    /// The defaults for `url`: system 1, component 191, target 1, 1 s
    /// heartbeats, a 3 s vehicle timeout, sending.
    pub fn new(url: impl Into<String>) -> Self {
        LinkConfig {
            url: url.into(),
            system_id: 1,
            component_id: 191,
            target_system: 1,
            heartbeat_period: Duration::from_secs(1),
            vehicle_timeout: Duration::from_secs(3),
            dry_run: false,
        }
    }
}

/// What the link knows of the vehicle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleState {
    /// When its last HEARTBEAT came.
    pub last_heartbeat: Option<Instant>,
    /// Its `custom_mode` (ArduSub's flight mode number).
    pub mode: u32,
    /// Whether its heartbeat says it is armed.
    pub armed: bool,
    /// Its attitude: roll, pitch, yaw, radians.
    pub attitude_rad: Option<[f32; 3]>,
    /// Its battery voltage, millivolts (SYS_STATUS).
    pub battery_mv: Option<u16>,
}

impl VehicleState {
    /// Takes in one message as the link's reader received it (the header and
    /// message the mavlink crate parsed from the vehicle's bytes) at `now`.
    /// Messages from `own` (seadock's system and component ids: its own
    /// echoes) are ignored, as are heartbeats that are not a vehicle's.
    pub fn observe(
        &mut self,
        own: (u8, u8),
        header: &MavHeader,
        message: &MavMessage,
        now: Instant,
    ) {
        if (header.system_id, header.component_id) == own {
            return;
        }
        match message {
            // Only a vehicle's heartbeat: not a ground station's, not
            // another companion's.
            MavMessage::HEARTBEAT(h)
                if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
                    && h.mavtype != MavType::MAV_TYPE_GCS =>
            {
                self.last_heartbeat = Some(now);
                self.mode = h.custom_mode;
                self.armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                roll, pitch, yaw, ..
            }) => self.attitude_rad = Some([*roll, *pitch, *yaw]),
            MavMessage::SYS_STATUS(s) => self.battery_mv = Some(s.voltage_battery),
            _ => {}
        }
    }
}

/// The paper's four thruster voltages, Eqs. (2)–(5): 0–5 V, 2.5 V neutral.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrusterVolts {
    /// Forward/backward, V.
    pub surge: f64,
    /// Left/right, V.
    pub sway: f64,
    /// Up/down, V.
    pub heave: f64,
    /// Turning, V.
    pub yaw: f64,
}

/// The paper's neutral voltage, V (Eqs. (2)–(5): 2.5 V stops a thruster).
pub const NEUTRAL_VOLTS: f64 = 2.5;

/// MANUAL_CONTROL's four axes in ArduSub's ranges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ManualControl {
    /// Forward, −1000..1000.
    pub x: i16,
    /// Lateral, −1000..1000.
    pub y: i16,
    /// Throttle, 0..1000, 500 neutral.
    pub z: i16,
    /// Yaw, −1000..1000.
    pub r: i16,
}

impl ManualControl {
    /// Neutral: no thrust on any axis (ArduSub's z neutral is 500).
    pub const NEUTRAL: ManualControl = ManualControl {
        x: 0,
        y: 0,
        z: 500,
        r: 0,
    };

    /// The mapping of the paper's voltages to ArduSub's axes: linear about
    /// the neutral 2.5 V, full scale at 0 and 5 V, clamped there.
    /// x = (surge − 2.5)/2.5 · 1000, y = (sway − 2.5)/2.5 · 1000,
    /// r = (yaw − 2.5)/2.5 · 1000, z = 500 + (heave − 2.5)/2.5 · 500. A
    /// non-finite voltage is neutral on its axis.
    ///
    /// ```
    /// use seadock_io::mavlink_link::{ManualControl, ThrusterVolts};
    /// let v = ThrusterVolts { surge: 5.0, sway: 0.0, heave: 3.75, yaw: 2.5 };
    /// assert_eq!(ManualControl::from_volts(&v), ManualControl { x: 1000, y: -1000, z: 750, r: 0 });
    /// let wild = ThrusterVolts { surge: 9.0, sway: f64::NAN, heave: -1.0, yaw: 2.5 };
    /// assert_eq!(ManualControl::from_volts(&wild), ManualControl { x: 1000, y: 0, z: 0, r: 0 });
    /// ```
    pub fn from_volts(v: &ThrusterVolts) -> Self {
        let unit = |volts: f64| {
            if volts.is_finite() {
                ((volts - NEUTRAL_VOLTS) / NEUTRAL_VOLTS).clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        ManualControl {
            x: (unit(v.surge) * 1000.0).round() as i16,
            y: (unit(v.sway) * 1000.0).round() as i16,
            z: (500.0 + unit(v.heave) * 500.0).round() as i16,
            r: (unit(v.yaw) * 1000.0).round() as i16,
        }
    }
}

/// What [`Link::send_manual_control`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Commanded {
    /// Sent these axes.
    Sent(ManualControl),
    /// Sent nothing: the vehicle's heartbeat is missing.
    Stopped,
}

/// The link: heartbeats on a thread, the vehicle's messages read on another.
pub struct Link {
    config: LinkConfig,
    conn: Option<Arc<dyn MavConnection<MavMessage> + Send + Sync>>,
    vehicle: Arc<Mutex<VehicleState>>,
    sequence: Arc<Mutex<u8>>,
    stop: Arc<Mutex<bool>>,
    dry: Arc<Mutex<Box<dyn Write + Send>>>,
}

fn lock<T: ?Sized>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// seadock's heartbeat: an onboard controller, not an autopilot, not armed.
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

impl Link {
    /// Opens the link (nothing is opened for a dry run, whose messages go to
    /// `dry_out`) and starts heartbeats and the reader.
    pub fn open(config: LinkConfig, dry_out: Box<dyn Write + Send>) -> Result<Link, LinkError> {
        let conn: Option<Arc<dyn MavConnection<MavMessage> + Send + Sync>> = if config.dry_run {
            None
        } else {
            let c = mavlink::connect::<MavMessage>(&config.url).map_err(|source| {
                LinkError::Connect {
                    url: config.url.clone(),
                    source,
                }
            })?;
            Some(Arc::from(c))
        };
        let link = Link {
            config,
            conn,
            vehicle: Arc::new(Mutex::new(VehicleState::default())),
            sequence: Arc::new(Mutex::new(0)),
            stop: Arc::new(Mutex::new(false)),
            dry: Arc::new(Mutex::new(dry_out)),
        };
        link.start_heartbeats();
        link.start_reader();
        Ok(link)
    }

    fn start_heartbeats(&self) {
        let sender = self.sender();
        let (stop, period) = (Arc::clone(&self.stop), self.config.heartbeat_period);
        std::thread::spawn(move || {
            while !*lock(&stop) {
                // A lost heartbeat is retried next period; the link stays up.
                let _ = sender.send("HEARTBEAT", &heartbeat());
                std::thread::sleep(period);
            }
        });
    }

    fn start_reader(&self) {
        let Some(conn) = self.conn.clone() else {
            return;
        };
        let (vehicle, stop) = (Arc::clone(&self.vehicle), Arc::clone(&self.stop));
        let own = (self.config.system_id, self.config.component_id);
        std::thread::spawn(move || {
            while !*lock(&stop) {
                let Ok((header, message)) = conn.recv() else {
                    std::thread::sleep(Duration::from_millis(5));
                    continue;
                };
                lock(&vehicle).observe(own, &header, &message, Instant::now());
            }
        });
    }

    fn sender(&self) -> Sender {
        Sender {
            url: self.config.url.clone(),
            conn: self.conn.clone(),
            header: (self.config.system_id, self.config.component_id),
            sequence: Arc::clone(&self.sequence),
            dry: Arc::clone(&self.dry),
        }
    }

    /// What is known of the vehicle.
    pub fn vehicle(&self) -> VehicleState {
        *lock(&self.vehicle)
    }

    /// Whether the vehicle's heartbeat is fresh: seen within the timeout
    /// (never seen is not fresh; a dry run has no vehicle and is).
    pub fn vehicle_alive(&self) -> bool {
        self.config.dry_run
            || self
                .vehicle()
                .last_heartbeat
                .is_some_and(|t| t.elapsed() <= self.config.vehicle_timeout)
    }

    /// Sends MANUAL_CONTROL for `volts`, or neutral for `None` (a stale or
    /// unhealthy pose); sends nothing while the vehicle's heartbeat is
    /// missing.
    pub fn send_manual_control(
        &self,
        volts: Option<&ThrusterVolts>,
    ) -> Result<Commanded, LinkError> {
        if !self.vehicle_alive() {
            return Ok(Commanded::Stopped);
        }
        let axes = volts.map_or(ManualControl::NEUTRAL, ManualControl::from_volts);
        let message = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
            x: axes.x,
            y: axes.y,
            z: axes.z,
            r: axes.r,
            buttons: 0,
            target: self.config.target_system,
        });
        self.sender().send("MANUAL_CONTROL", &message)?;
        Ok(Commanded::Sent(axes))
    }

    /// Sends the vehicle's pose relative to the marker as
    /// VISION_POSITION_ESTIMATE: the inverse of `marker_in_vehicle` (Σ_H in
    /// Σ_M), in metres and radians (roll, pitch, yaw about Σ_M's axes), at
    /// `usec` microseconds of the capture time.
    pub fn send_vision_position_estimate(
        &self,
        marker_in_vehicle: &MarkerPose,
        usec: u64,
    ) -> Result<(), LinkError> {
        let vehicle_in_marker = marker_in_vehicle.inverse();
        let p = vehicle_in_marker.translation_mm() / 1000.0;
        let (roll, pitch, yaw) = vehicle_in_marker.rotation().euler_angles();
        let message = MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
            usec,
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: yaw as f32,
        });
        self.sender().send("VISION_POSITION_ESTIMATE", &message)
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        *lock(&self.stop) = true;
    }
}

/// Sends messages with seadock's header, or prints them in a dry run.
struct Sender {
    url: String,
    conn: Option<Arc<dyn MavConnection<MavMessage> + Send + Sync>>,
    header: (u8, u8),
    sequence: Arc<Mutex<u8>>,
    dry: Arc<Mutex<Box<dyn Write + Send>>>,
}

impl Sender {
    fn send(&self, name: &'static str, message: &MavMessage) -> Result<(), LinkError> {
        let sequence = {
            let mut s = lock(&self.sequence);
            *s = s.wrapping_add(1);
            *s
        };
        let header = MavHeader {
            system_id: self.header.0,
            component_id: self.header.1,
            sequence,
        };
        let err = |reason: String| LinkError::Send {
            url: self.url.clone(),
            message: name,
            reason,
        };
        match &self.conn {
            Some(conn) => conn
                .send(&header, message)
                .map(|_| ())
                .map_err(|e| err(e.to_string())),
            None => {
                let mut out = lock(&self.dry);
                writeln!(out, "mavlink dry run: {message:?}")
                    .and_then(|()| out.flush())
                    .map_err(|e| err(e.to_string()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_heartbeat_claims_nothing_armed_and_no_autopilot() {
        let MavMessage::HEARTBEAT(h) = heartbeat() else {
            panic!("a heartbeat")
        };
        assert!(
            !h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(h.base_mode, MavModeFlag::empty());
        assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        assert_eq!(h.custom_mode, 0);
    }

    #[test]
    fn neutral_volts_are_neutral_axes_and_a_dry_run_needs_no_vehicle() {
        let n = ThrusterVolts {
            surge: 2.5,
            sway: 2.5,
            heave: 2.5,
            yaw: 2.5,
        };
        assert_eq!(ManualControl::from_volts(&n), ManualControl::NEUTRAL);
        let mut config = LinkConfig::new("udpout:127.0.0.1:9");
        config.dry_run = true;
        config.heartbeat_period = Duration::from_secs(3600);
        let link = Link::open(config, Box::new(std::io::sink())).unwrap();
        assert_eq!(
            link.send_manual_control(None).unwrap(),
            Commanded::Sent(ManualControl::NEUTRAL)
        );
    }
}
