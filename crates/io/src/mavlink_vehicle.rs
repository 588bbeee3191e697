//! The vehicle's end of the MAVLink link, answering a companion computer as
//! an ArduSub vehicle does (for `seadock sim-vehicle`, a simulated vehicle to
//! test `seadock dock --mavlink` against without hardware).
//!
//! - [`VehicleEndpoint::send_status`] sends HEARTBEAT as ArduSub does
//!   (`MAV_TYPE_SUBMARINE`, `MAV_AUTOPILOT_ARDUPILOTMEGA`, custom mode 19 =
//!   MANUAL, `MAV_MODE_FLAG_SAFETY_ARMED` exactly while armed), ATTITUDE and
//!   SYS_STATUS.
//! - It reads MANUAL_CONTROL addressed to it and keeps the newest with its
//!   arrival time; [`VehicleEndpoint::command`] gives it only while fresh.
//! - It obeys COMMAND_LONG `MAV_CMD_COMPONENT_ARM_DISARM` addressed to it
//!   (param1 1 arms, 0 disarms) and acknowledges it with COMMAND_ACK.
//!
//! Nothing is sent before the companion has been heard from: on a `udpin:`
//! link the peer's address is learnt from its first packet.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::ardupilotmega::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMessage, MavModeFlag,
    MavResult, MavState, MavType, SYS_STATUS_DATA,
};
use mavlink::{MavConnection, MavHeader};

use crate::mavlink_link::{LinkError, ManualControl};

/// ArduSub's MANUAL flight mode number (its `custom_mode`).
pub const ARDUSUB_MANUAL: u32 = 19;

/// What the vehicle has received.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inbox {
    /// The newest MANUAL_CONTROL and when it came.
    pub manual: Option<(ManualControl, Instant)>,
    /// Whether the vehicle is armed.
    pub armed: bool,
    /// Arm commands received.
    pub arm_commands: u32,
    /// Disarm commands received.
    pub disarm_commands: u32,
    /// When the companion was last heard from.
    pub companion_seen: Option<Instant>,
}

/// The vehicle's end of the link.
pub struct VehicleEndpoint {
    url: String,
    conn: Arc<dyn MavConnection<MavMessage> + Send + Sync>,
    system_id: u8,
    inbox: Arc<Mutex<Inbox>>,
    sequence: Arc<Mutex<u8>>,
    stop: Arc<Mutex<bool>>,
}

fn lock<T: ?Sized>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Sends `message` from (`system`, autopilot component 1) on `conn`.
fn send(
    conn: &(dyn MavConnection<MavMessage> + Send + Sync),
    sequence: &Mutex<u8>,
    system: u8,
    message: &MavMessage,
) -> std::io::Result<()> {
    let sequence = {
        let mut s = lock(sequence);
        *s = s.wrapping_add(1);
        *s
    };
    let header = MavHeader {
        system_id: system,
        component_id: 1,
        sequence,
    };
    conn.send(&header, message)
        .map(|_| ())
        .map_err(|e| std::io::Error::other(e.to_string()))
}

impl VehicleEndpoint {
    /// Opens `url` (`udpin:0.0.0.0:14550` as a BlueROV2's autopilot
    /// listens) as vehicle `system_id` and starts reading.
    pub fn open(url: &str, system_id: u8) -> Result<VehicleEndpoint, LinkError> {
        let conn = mavlink::connect::<MavMessage>(url).map_err(|source| LinkError::Connect {
            url: url.to_string(),
            source,
        })?;
        let endpoint = VehicleEndpoint {
            url: url.to_string(),
            conn: Arc::from(conn),
            system_id,
            inbox: Arc::new(Mutex::new(Inbox::default())),
            sequence: Arc::new(Mutex::new(0)),
            stop: Arc::new(Mutex::new(false)),
        };
        endpoint.start_reader();
        Ok(endpoint)
    }

    fn start_reader(&self) {
        let conn = Arc::clone(&self.conn);
        let (inbox, stop) = (Arc::clone(&self.inbox), Arc::clone(&self.stop));
        let sequence = Arc::clone(&self.sequence);
        let own = self.system_id;
        std::thread::spawn(move || {
            while !*lock(&stop) {
                let Ok((header, message)) = conn.recv() else {
                    std::thread::sleep(Duration::from_millis(5));
                    continue;
                };
                if header.system_id == own && header.component_id == 1 {
                    continue;
                }
                let now = Instant::now();
                let mut ack = None;
                {
                    let mut inbox = lock(&inbox);
                    inbox.companion_seen = Some(now);
                    match message {
                        MavMessage::MANUAL_CONTROL(m) if m.target == own => {
                            let axes = ManualControl {
                                x: m.x,
                                y: m.y,
                                z: m.z,
                                r: m.r,
                            };
                            inbox.manual = Some((axes, now));
                        }
                        MavMessage::COMMAND_LONG(c)
                            if c.target_system == own
                                && c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM =>
                        {
                            let arm = c.param1 == 1.0;
                            inbox.armed = arm;
                            if arm {
                                inbox.arm_commands += 1;
                            } else {
                                inbox.disarm_commands += 1;
                            }
                            ack = Some(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                                command: c.command,
                                result: MavResult::MAV_RESULT_ACCEPTED,
                            }));
                        }
                        _ => {}
                    }
                }
                if let Some(ack) = ack {
                    // A lost acknowledgement is the companion's to retry.
                    let _ = send(&*conn, &sequence, own, &ack);
                }
            }
        });
    }

    /// What has been received so far.
    pub fn inbox(&self) -> Inbox {
        *lock(&self.inbox)
    }

    /// The newest MANUAL_CONTROL if it is at most `max_age` old: ArduSub's
    /// pilot-input failsafe treats an older one as none.
    pub fn command(&self, max_age: Duration) -> Option<ManualControl> {
        self.inbox()
            .manual
            .filter(|(_, at)| at.elapsed() <= max_age)
            .map(|(axes, _)| axes)
    }

    /// Sends HEARTBEAT, ATTITUDE (`attitude_rad` roll, pitch, yaw and their
    /// `rates_rad_s`, at `time_boot_ms`) and SYS_STATUS (`battery_mv`),
    /// once the companion has been heard from. Returns whether they were
    /// sent.
    pub fn send_status(
        &self,
        time_boot_ms: u32,
        attitude_rad: [f32; 3],
        rates_rad_s: [f32; 3],
        battery_mv: u16,
    ) -> Result<bool, LinkError> {
        let inbox = self.inbox();
        if inbox.companion_seen.is_none() {
            return Ok(false);
        }
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
        if inbox.armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: ARDUSUB_MANUAL,
            mavtype: MavType::MAV_TYPE_SUBMARINE,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode,
            system_status: if inbox.armed {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        });
        let attitude = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms,
            roll: attitude_rad[0],
            pitch: attitude_rad[1],
            yaw: attitude_rad[2],
            rollspeed: rates_rad_s[0],
            pitchspeed: rates_rad_s[1],
            yawspeed: rates_rad_s[2],
        });
        let status = MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            voltage_battery: battery_mv,
            current_battery: -1,
            battery_remaining: -1,
            ..SYS_STATUS_DATA::default()
        });
        for (name, m) in [
            ("HEARTBEAT", &heartbeat),
            ("ATTITUDE", &attitude),
            ("SYS_STATUS", &status),
        ] {
            send(&*self.conn, &self.sequence, self.system_id, m).map_err(|e| LinkError::Send {
                url: self.url.clone(),
                message: name,
                reason: e.to_string(),
            })?;
        }
        Ok(true)
    }
}

impl Drop for VehicleEndpoint {
    fn drop(&mut self) {
        *lock(&self.stop) = true;
    }
}
