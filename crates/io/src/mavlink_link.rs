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
//! - [`Link::send_vision_position_estimate`] and [`Link::send_odometry`]
//!   send the marker's relative pose.
//! - [`Link::arm_if_asked`] arms the vehicle (COMMAND_LONG
//!   `MAV_CMD_COMPONENT_ARM_DISARM`) only when [`LinkConfig::arm`] is set,
//!   once its heartbeat is seen, and never again once it has been armed
//!   (a pilot who disarms stays in charge); [`Link::disarm_if_armed`] (and
//!   dropping the link) disarms it if seadock armed it.
//! - A dry run sends nothing and prints each message it would send.
//!
//! Without [`LinkConfig::arm`] seadock never arms the vehicle: no other
//! message here arms.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::ardupilotmega::{
    ATTITUDE_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA, MANUAL_CONTROL_DATA, MavAutopilot, MavCmd,
    MavFrame, MavMessage, MavModeFlag, MavState, MavType, ODOMETRY_DATA,
    VISION_POSITION_ESTIMATE_DATA,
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
    /// The vehicle's autopilot component, the target of the arm command
    /// (`MAV_COMP_ID_AUTOPILOT1`, 1).
    pub target_component: u8,
    /// Time between seadock's heartbeats (MAVLink's convention: 1 Hz).
    pub heartbeat_period: Duration,
    /// With no vehicle heartbeat for longer than this, commanding stops.
    /// 3 s: three missed heartbeats at MAVLink's 1 Hz.
    pub vehicle_timeout: Duration,
    /// Print each message instead of sending it.
    pub dry_run: bool,
    /// Arm the vehicle once its heartbeat is seen (`--arm`); without it
    /// seadock never sends an arm command.
    pub arm: bool,
}

impl LinkConfig {
    /// The defaults for `url`: system 1, component 191, target 1 (its
    /// autopilot component 1), 1 s heartbeats, a 3 s vehicle timeout,
    /// sending, never arming.
    pub fn new(url: impl Into<String>) -> Self {
        LinkConfig {
            url: url.into(),
            system_id: 1,
            component_id: 191,
            target_system: 1,
            target_component: 1,
            heartbeat_period: Duration::from_secs(1),
            vehicle_timeout: Duration::from_secs(3),
            dry_run: false,
            arm: false,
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
    /// the neutral 2.5 V, full scale at 0 and 5 V, clamped there, with the
    /// signs of `seadock-dock`'s thrusters (its `thruster` module): a voltage below 2.5 V
    /// pushes along the positive axis of Σ_H (forward, starboard, down,
    /// clockwise seen from above), which in MANUAL_CONTROL is x > 0
    /// (forward), y > 0 (right), z < 500 (down) and r > 0 (yaw right):
    ///
    /// x = (2.5 − surge)/2.5 · 1000, y = (2.5 − sway)/2.5 · 1000,
    /// r = (2.5 − yaw)/2.5 · 1000, z = 500 + (heave − 2.5)/2.5 · 500.
    ///
    /// A non-finite voltage is neutral on its axis.
    ///
    /// ```
    /// use seadock_io::mavlink_link::{ManualControl, ThrusterVolts};
    /// let v = ThrusterVolts { surge: 0.0, sway: 5.0, heave: 3.75, yaw: 2.5 };
    /// assert_eq!(ManualControl::from_volts(&v), ManualControl { x: 1000, y: -1000, z: 750, r: 0 });
    /// let wild = ThrusterVolts { surge: 9.0, sway: f64::NAN, heave: -1.0, yaw: 2.5 };
    /// assert_eq!(ManualControl::from_volts(&wild), ManualControl { x: -1000, y: 0, z: 0, r: 0 });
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
            x: (-unit(v.surge) * 1000.0).round() as i16,
            y: (-unit(v.sway) * 1000.0).round() as i16,
            z: (500.0 + unit(v.heave) * 500.0).round() as i16,
            r: (-unit(v.yaw) * 1000.0).round() as i16,
        }
    }

    /// The inverse of [`ManualControl::from_volts`], as a simulated vehicle
    /// applies a command: surge = 2.5 − x/1000 · 2.5, sway = 2.5 − y/1000 ·
    /// 2.5, yaw = 2.5 − r/1000 · 2.5, heave = 2.5 + (z − 500)/500 · 2.5, each
    /// axis first clamped to ArduSub's range (x, y, r: ±1000; z: 0..1000).
    ///
    /// ```
    /// use seadock_io::mavlink_link::{ManualControl, ThrusterVolts};
    /// let v = ThrusterVolts { surge: 1.0, sway: 3.5, heave: 2.0, yaw: 4.0 };
    /// assert_eq!(ManualControl::from_volts(&v).to_volts(), v);
    /// assert_eq!(ManualControl::NEUTRAL.to_volts().surge, 2.5);
    /// ```
    pub fn to_volts(&self) -> ThrusterVolts {
        let unit = |v: f64, scale: f64| (v / scale).clamp(-1.0, 1.0);
        ThrusterVolts {
            surge: NEUTRAL_VOLTS - unit(self.x.into(), 1000.0) * NEUTRAL_VOLTS,
            sway: NEUTRAL_VOLTS - unit(self.y.into(), 1000.0) * NEUTRAL_VOLTS,
            heave: NEUTRAL_VOLTS + unit(f64::from(self.z) - 500.0, 500.0) * NEUTRAL_VOLTS,
            yaw: NEUTRAL_VOLTS - unit(self.r.into(), 1000.0) * NEUTRAL_VOLTS,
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

/// Arm commands sent at most this often, s: a vehicle refusing to arm (its
/// pre-arm checks) is asked again after a second, not flooded.
const ARM_RETRY: Duration = Duration::from_secs(1);
/// Arm commands sent at most this many times in a run.
const ARM_ATTEMPTS: u32 = 3;

/// What seadock did about arming.
#[derive(Debug, Clone, Copy, Default)]
struct Arming {
    /// Arm commands sent.
    requests: u32,
    /// When the last was sent.
    last: Option<Instant>,
    /// The vehicle has reported itself armed: never ask again.
    seen_armed: bool,
    /// A disarm command has been sent.
    disarmed: bool,
}

/// The link: heartbeats on a thread, the vehicle's messages read on another.
pub struct Link {
    config: LinkConfig,
    conn: Option<Arc<dyn MavConnection<MavMessage> + Send + Sync>>,
    vehicle: Arc<Mutex<VehicleState>>,
    sequence: Arc<Mutex<u8>>,
    stop: Arc<Mutex<bool>>,
    dry: Arc<Mutex<Box<dyn Write + Send>>>,
    arming: Mutex<Arming>,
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
            arming: Mutex::new(Arming::default()),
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

/// COMMAND_LONG `MAV_CMD_COMPONENT_ARM_DISARM` to `target` (system,
/// component): param1 = 1 arms, 0 disarms.
pub fn arm_command(target: (u8, u8), arm: bool) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: if arm { 1.0 } else { 0.0 },
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: target.0,
        target_component: target.1,
        ..COMMAND_LONG_DATA::default()
    })
}

impl Link {
    /// Arms the vehicle if [`LinkConfig::arm`] asks: once its heartbeat is
    /// fresh and says disarmed, sends the arm command, again after a second
    /// while it stays disarmed, at most three times; never once the vehicle
    /// has reported itself armed (whoever disarms it afterwards is obeyed).
    /// Returns whether a command was sent now. Called every control period.
    pub fn arm_if_asked(&self) -> Result<bool, LinkError> {
        if !self.config.arm || !self.vehicle_alive() {
            return Ok(false);
        }
        let mut arming = lock(&self.arming);
        if self.vehicle().armed {
            arming.seen_armed = true;
        }
        let due = arming.last.is_none_or(|t| t.elapsed() >= ARM_RETRY);
        if arming.seen_armed || arming.disarmed || arming.requests >= ARM_ATTEMPTS || !due {
            return Ok(false);
        }
        let target = (self.config.target_system, self.config.target_component);
        self.sender()
            .send("COMMAND_LONG", &arm_command(target, true))?;
        arming.requests += 1;
        arming.last = Some(Instant::now());
        Ok(true)
    }

    /// Disarms the vehicle if seadock sent it an arm command (once; later
    /// calls and the link's drop do nothing more). Returns whether the
    /// disarm command was sent now.
    pub fn disarm_if_armed(&self) -> Result<bool, LinkError> {
        let mut arming = lock(&self.arming);
        if arming.requests == 0 || arming.disarmed {
            return Ok(false);
        }
        arming.disarmed = true;
        let target = (self.config.target_system, self.config.target_component);
        self.sender()
            .send("COMMAND_LONG", &arm_command(target, false))?;
        Ok(true)
    }

    /// Sends the vehicle's pose relative to the marker as ODOMETRY:
    /// `frame_id` `MAV_FRAME_LOCAL_FRD` is Σ_M, a forward-right-down frame
    /// for a vehicle docking (x_M along the docking axis into the station,
    /// the way an aligned vehicle faces; y_M to its starboard; z_M down),
    /// `child_frame_id` `MAV_FRAME_BODY_FRD` is Σ_H; position of Σ_H's origin in Σ_M in metres, `q` the rotation of
    /// Σ_H in Σ_M (w, x, y, z); velocities and covariances unknown (NaN, as
    /// MAVLink asks), at `usec` microseconds of the capture time.
    pub fn send_odometry(
        &self,
        marker_in_vehicle: &MarkerPose,
        usec: u64,
    ) -> Result<(), LinkError> {
        self.sender()
            .send("ODOMETRY", &odometry(marker_in_vehicle, usec))
    }
}

/// The ODOMETRY message of [`Link::send_odometry`].
pub fn odometry(marker_in_vehicle: &MarkerPose, usec: u64) -> MavMessage {
    let vehicle_in_marker = marker_in_vehicle.inverse();
    let p = vehicle_in_marker.translation_mm() / 1000.0;
    let q = vehicle_in_marker.rotation();
    let mut unknown = [0.0f32; 21];
    unknown[0] = f32::NAN;
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec: usec,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        vx: f32::NAN,
        vy: f32::NAN,
        vz: f32::NAN,
        rollspeed: f32::NAN,
        pitchspeed: f32::NAN,
        yawspeed: f32::NAN,
        pose_covariance: unknown,
        velocity_covariance: unknown,
        frame_id: MavFrame::MAV_FRAME_LOCAL_FRD,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
    })
}

impl Drop for Link {
    fn drop(&mut self) {
        // A run that ends by an error still leaves the vehicle as it found
        // it; a failed send here has no one left to tell.
        let _ = self.disarm_if_armed();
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

    /// A dry run's output, kept for reading.
    #[derive(Clone, Default)]
    struct Printed(Arc<Mutex<Vec<u8>>>);

    impl Write for Printed {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            lock(&self.0).extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn dry_link(arm: bool) -> (Link, Printed) {
        let mut config = LinkConfig::new("udpout:127.0.0.1:9");
        config.dry_run = true;
        config.arm = arm;
        config.heartbeat_period = Duration::from_secs(3600);
        let printed = Printed::default();
        let link = Link::open(config, Box::new(printed.clone())).unwrap();
        (link, printed)
    }

    fn commands(printed: &Printed) -> Vec<String> {
        String::from_utf8_lossy(&lock(&printed.0))
            .lines()
            .filter(|l| l.contains("COMMAND_LONG"))
            .map(str::to_string)
            .collect()
    }

    #[test]
    fn without_arm_nothing_arms_and_with_it_one_arm_and_one_disarm_are_sent() {
        let (link, printed) = dry_link(false);
        assert!(!link.arm_if_asked().unwrap());
        assert!(!link.disarm_if_armed().unwrap());
        drop(link);
        assert!(commands(&printed).is_empty());
        let (link, printed) = dry_link(true);
        assert!(link.arm_if_asked().unwrap());
        // Not again within a second.
        assert!(!link.arm_if_asked().unwrap());
        assert!(link.disarm_if_armed().unwrap());
        assert!(!link.disarm_if_armed().unwrap());
        // Once disarmed, never armed again.
        assert!(!link.arm_if_asked().unwrap());
        drop(link);
        let sent = commands(&printed);
        assert_eq!(sent.len(), 2, "{sent:?}");
        assert!(
            sent[0].contains("MAV_CMD_COMPONENT_ARM_DISARM") && sent[0].contains("param1: 1.0")
        );
        assert!(sent[1].contains("param1: 0.0"), "{sent:?}");
    }

    #[test]
    fn odometry_is_the_vehicle_in_the_marker_frame_in_metres() {
        use nalgebra::{UnitQuaternion, Vector3};
        let marker =
            MarkerPose::from_parts(Vector3::new(600.0, -50.0, 20.0), UnitQuaternion::identity());
        let MavMessage::ODOMETRY(o) = odometry(&marker, 7) else {
            panic!("odometry")
        };
        assert_eq!((o.x, o.y, o.z), (-0.6, 0.05, -0.02));
        assert_eq!(o.q, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(o.frame_id, MavFrame::MAV_FRAME_LOCAL_FRD);
        assert_eq!(o.child_frame_id, MavFrame::MAV_FRAME_BODY_FRD);
        assert!(o.pose_covariance[0].is_nan() && o.vx.is_nan());
        assert_eq!(o.time_usec, 7);
    }
}
