//! The visual-servoing law of Eqs. (2)–(5): each thruster's voltage is
//! 2.5 V plus a gain times the error between the desired and the estimated
//! relative pose (x, y, z and the yaw about z_H), saturated to 0–5 V. The
//! sign convention is [`crate::thruster`]'s.
//!
//! The paper's law is proportional, and its authors "were prepared to add
//! integration and derivative terms" (section 6.1.3). With the identified
//! BlueROV2's damping the proportional law alone is badly underdamped (in
//! sway, 6.22 N·s/m against 24 kg and a useful stiffness: ζ ≈ 0.1, resonant
//! with 3 s waves), so a derivative term on the measured pose, filtered over
//! a few frames, is available beside it; the tuning run chooses both.

use serde::{Deserialize, Serialize};

use seadock_core::geometry::MarkerPose;

use crate::thruster::{MAX_V, NEUTRAL_V, Voltages};

/// The gains: proportional in volts per millimetre (x, y, z) and per degree
/// (yaw: the paper's ε3 is `sin(ψ/2)`, degrees make the gain readable);
/// derivative in volts per mm/s and per °/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// k_p1 of Eq. (2), V/mm.
    pub x_v_per_mm: f64,
    /// The sway gain of Eq. (3), V/mm.
    pub y_v_per_mm: f64,
    /// k_p3 of Eq. (5), V/mm.
    pub z_v_per_mm: f64,
    /// k_p2 of Eq. (4), V/°.
    pub yaw_v_per_deg: f64,
    /// Derivative gain on the rate of x, V/(mm/s).
    pub x_v_per_mm_s: f64,
    /// Derivative gain on y, V/(mm/s).
    pub y_v_per_mm_s: f64,
    /// Derivative gain on z, V/(mm/s).
    pub z_v_per_mm_s: f64,
    /// Derivative gain on the yaw, V/(°/s).
    pub yaw_v_per_deg_s: f64,
}

impl Gains {
    /// These gains scaled by `factor` (the pilot's gentler hand).
    pub fn scaled(&self, factor: f64) -> Gains {
        Gains {
            x_v_per_mm: self.x_v_per_mm * factor,
            y_v_per_mm: self.y_v_per_mm * factor,
            z_v_per_mm: self.z_v_per_mm * factor,
            yaw_v_per_deg: self.yaw_v_per_deg * factor,
            x_v_per_mm_s: self.x_v_per_mm_s * factor,
            y_v_per_mm_s: self.y_v_per_mm_s * factor,
            z_v_per_mm_s: self.z_v_per_mm_s * factor,
            yaw_v_per_deg_s: self.yaw_v_per_deg_s * factor,
        }
    }

    fn proportional(&self) -> [f64; 4] {
        [
            self.x_v_per_mm,
            self.y_v_per_mm,
            self.z_v_per_mm,
            self.yaw_v_per_deg,
        ]
    }

    fn derivative(&self) -> [f64; 4] {
        [
            self.x_v_per_mm_s,
            self.y_v_per_mm_s,
            self.z_v_per_mm_s,
            self.yaw_v_per_deg_s,
        ]
    }
}

impl Default for Gains {
    /// The best of the tuning run documented in the README (`cargo run
    /// --release -p seadock-dock --example tune 30`): 48 gain sets scored
    /// over the same 30 seeded sea runs (waves, current, random starts) with
    /// the pose measured one frame late with 3 mm / 0.5° noise; these (the
    /// reference × 2 laterally with × 4 derivative, × 0.5 in surge) docked
    /// 30 of 30 with the shortest median time (18.6 s).
    fn default() -> Self {
        Gains {
            x_v_per_mm: 0.006,
            y_v_per_mm: 0.06,
            z_v_per_mm: 0.08,
            yaw_v_per_deg: 0.4,
            x_v_per_mm_s: 0.005,
            y_v_per_mm_s: 0.08,
            z_v_per_mm_s: 0.08,
            yaw_v_per_deg_s: 0.2,
        }
    }
}

/// The desired relative pose of the marker in Σ_H.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SetPoint {
    /// x_d, mm.
    pub x_mm: f64,
    /// y_d, mm.
    pub y_mm: f64,
    /// z_d, mm.
    pub z_mm: f64,
    /// The yaw of ε3d, degrees.
    pub yaw_deg: f64,
}

impl SetPoint {
    /// The servoing set point of section 6.2.1: x_d = 600 mm, y_d = z_d = 0,
    /// ε3d = 0.
    pub fn servo() -> Self {
        SetPoint {
            x_mm: 600.0,
            y_mm: 0.0,
            z_mm: 0.0,
            yaw_deg: 0.0,
        }
    }

    /// The servoing set point at another distance.
    pub fn at_distance(x_mm: f64) -> Self {
        SetPoint {
            x_mm,
            ..SetPoint::servo()
        }
    }
}

/// The yaw of a pose's rotation about z_H (ZYX), degrees.
pub fn yaw_deg(pose: &MarkerPose) -> f64 {
    pose.rotation().euler_angles().2.to_degrees()
}

/// Weight of the newest rate in the derivative's exponential filter: the
/// rate of a pose measured every 33 ms to a few millimetres is mostly noise
/// frame to frame; 0.3 averages over about three frames.
const RATE_FILTER: f64 = 0.3;

/// The controller, with the derivative's memory of the last measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    gains: Gains,
    last: Option<[f64; 4]>,
    rate: [f64; 4],
}

impl Controller {
    /// A controller with `gains` and no memory.
    pub fn new(gains: Gains) -> Self {
        Controller {
            gains,
            last: None,
            rate: [0.0; 4],
        }
    }

    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Forgets the last measurement (the pose was not usable: its rate
    /// would span the gap).
    pub fn reset(&mut self) {
        self.last = None;
        self.rate = [0.0; 4];
    }

    /// Eqs. (2)–(5): the voltages `[v1, v2, v4, v3]` (surge, sway, heave,
    /// yaw) for the estimated pose `pose`, the set point and the time `dt_s`
    /// since the previous call; the derivative acts on the measurement's
    /// rate, so that a moving set point (the docking ramp) gives no kick.
    pub fn voltages(&mut self, pose: &MarkerPose, set: &SetPoint, dt_s: f64) -> Voltages {
        let t = pose.translation_mm();
        let m = [t.x, t.y, t.z, yaw_deg(pose)];
        if let Some(last) = self.last.filter(|_| dt_s > 0.0) {
            for k in 0..4 {
                let r = (m[k] - last[k]) / dt_s;
                self.rate[k] += RATE_FILTER * (r - self.rate[k]);
            }
        }
        self.last = Some(m);
        self.voltages_from_state(m, self.rate, set)
    }

    /// Eqs. (2)–(5) with the same gains on a position `m` (x, y, z mm, yaw
    /// degrees) and rate `rate` (mm/s, °/s) that the caller estimated (the
    /// live loop's [`crate::predictor::Predictor`]): no memory is used or
    /// kept.
    pub fn voltages_from_state(&self, m: [f64; 4], rate: [f64; 4], set: &SetPoint) -> Voltages {
        let d = [set.x_mm, set.y_mm, set.z_mm, set.yaw_deg];
        let (kp, kd) = (self.gains.proportional(), self.gains.derivative());
        let mut v = [NEUTRAL_V; 4];
        for k in 0..4 {
            v[k] = (kp[k] * (d[k] - m[k]) - kd[k] * rate[k] + NEUTRAL_V).clamp(0.0, MAX_V);
        }
        Voltages(v)
    }
}
