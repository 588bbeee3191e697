//! The four thrusters of the paper's ROV (section 6.1.3, Eqs. 2–5): a command
//! voltage per axis, 0–5 V with 2.5 V neutral, turned into a force (a moment
//! for yaw) with saturation, a deadband around neutral and a first-order lag.
//!
//! # Sign convention (one for all four axes)
//!
//! A voltage below 2.5 V pushes the vehicle along the **positive** axis of
//! Σ_H (x forward, y starboard, z down, yaw clockwise seen from above), a
//! voltage above 2.5 V along the negative one; 0 V gives the full positive
//! force, 5 V the full negative one:
//!
//! `F = F_max (2.5 V − v) / 2.5 V`.
//!
//! With the paper's law `v = k (d − m) + 2.5` and a positive gain, a marker
//! measured beyond its set point (`m > d`: too far, too far right, too low,
//! turned clockwise) gives `v < 2.5 V` and a push along the positive axis,
//! toward it, which is what closes the loop (the module's tests prove it per axis).
//!
//! The paper's text has slips that this resolves physically: Eq. (3) reuses
//! `k_p1` and names X_H for the sway thruster (it is its own gain along
//! Y_H); Eq. (5) states 0 V → −4.9 N on Z_H, which with `v = k (z_d − z) +
//! 2.5` and a positive gain would drive the vehicle away from a marker below
//! it — the mapping here is the one for which Eqs. (2)–(5) all converge, as
//! they did at sea.

use serde::Serialize;

/// The paper's neutral command voltage, V (Eqs. 2–5).
pub const NEUTRAL_V: f64 = 2.5;
/// The highest command voltage, V (Eqs. 2–5).
pub const MAX_V: f64 = 5.0;

/// Command voltages `[surge, sway, heave, yaw]`, V.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Voltages(pub [f64; 4]);

impl Voltages {
    /// All four thrusters at 2.5 V: no thrust.
    pub const NEUTRAL: Voltages = Voltages([NEUTRAL_V; 4]);
}

/// Forces and moment on the vehicle in Σ_H: surge, sway, heave in newtons
/// and yaw in newton-metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Wrench {
    /// Force along x_H, N.
    pub surge_n: f64,
    /// Force along y_H, N.
    pub sway_n: f64,
    /// Force along z_H, N.
    pub heave_n: f64,
    /// Moment about z_H, N·m.
    pub yaw_nm: f64,
}

impl Wrench {
    /// `[surge, sway, heave, yaw]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.surge_n, self.sway_n, self.heave_n, self.yaw_nm]
    }
}

/// The thrusters' limits and response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThrusterConfig {
    /// Full force at 0 V (and its negative at 5 V) per axis, N: surge
    /// 9.8 N, sway and heave 4.9 N, yaw 0.882 N (Eqs. 2–5).
    pub max_force_n: [f64; 4],
    /// Moment arm of the yaw thrusters' 0.882 N, m. The paper does not give
    /// it; 0.2 m is half the 0.46 m length of a BlueROV2-class frame (Blue
    /// Robotics' published dimensions, 457 mm).
    pub yaw_arm_m: f64,
    /// Half-width of the band around 2.5 V in which a thruster gives no
    /// thrust, V (propeller start-up).
    pub deadband_v: f64,
    /// Time constant of the first-order lag from command to thrust, s.
    pub time_constant_s: f64,
}

impl Default for ThrusterConfig {
    fn default() -> Self {
        ThrusterConfig {
            max_force_n: [9.8, 4.9, 4.9, 0.882],
            yaw_arm_m: 0.2,
            // A few per cent of the range: the start-up band of small
            // brushless thrusters' ESCs (Blue Robotics T200: ±25 µs of 400 µs).
            deadband_v: 0.15,
            // Thrust settles within about a tenth of a second (the T200's
            // step response; a tenth of a second is three control periods).
            time_constant_s: 0.1,
        }
    }
}

/// The thrusters' state: the lagged force on each axis.
#[derive(Debug, Clone)]
pub struct Thrusters {
    config: ThrusterConfig,
    force: [f64; 4],
}

impl Thrusters {
    /// Thrusters at rest.
    pub fn new(config: ThrusterConfig) -> Self {
        Thrusters {
            config,
            force: [0.0; 4],
        }
    }

    /// The settings.
    pub fn config(&self) -> &ThrusterConfig {
        &self.config
    }

    /// The steady force each voltage commands, N (yaw: the thrusters' force,
    /// before the arm): saturated to 0–5 V, zero inside the deadband.
    pub fn commanded_force_n(&self, v: &Voltages) -> [f64; 4] {
        let mut f = [0.0; 4];
        for (k, out) in f.iter_mut().enumerate() {
            let volts = if v.0[k].is_finite() {
                v.0[k].clamp(0.0, MAX_V)
            } else {
                NEUTRAL_V
            };
            let off = NEUTRAL_V - volts;
            if off.abs() > self.config.deadband_v {
                *out = self.config.max_force_n[k] * off / NEUTRAL_V;
            }
        }
        f
    }

    /// Advances the lag by `dt_s` toward the force `v` commands and returns
    /// the wrench on the vehicle.
    pub fn step(&mut self, v: &Voltages, dt_s: f64) -> Wrench {
        let target = self.commanded_force_n(v);
        let tau = self.config.time_constant_s;
        // Exact discretisation of the first-order lag: stable for any step.
        let a = if tau > 0.0 { (-dt_s / tau).exp() } else { 0.0 };
        for (f, t) in self.force.iter_mut().zip(target) {
            *f = t + (*f - t) * a;
        }
        self.wrench()
    }

    /// The wrench the thrusters give now.
    pub fn wrench(&self) -> Wrench {
        Wrench {
            surge_n: self.force[0],
            sway_n: self.force[1],
            heave_n: self.force[2],
            yaw_nm: self.force[3] * self.config.yaw_arm_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{Controller, Gains, SetPoint};
    use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};

    fn steady(v: Voltages) -> [f64; 4] {
        Thrusters::new(ThrusterConfig::default()).commanded_force_n(&v)
    }

    fn command(x: f64, y: f64, z: f64, yaw_deg: f64) -> Voltages {
        let pose = MarkerPose::from_parts(
            nalgebra::Vector3::new(x, y, z),
            rotation_from_rpy_deg(0.0, 0.0, yaw_deg),
        );
        Controller::new(Gains::default()).voltages(&pose, &SetPoint::servo(), 0.033)
    }

    #[test]
    fn too_far_gives_forward_thrust_and_too_near_backward() {
        assert!(steady(command(900.0, 0.0, 0.0, 0.0))[0] > 0.0);
        assert!(steady(command(400.0, 0.0, 0.0, 0.0))[0] < 0.0);
    }

    #[test]
    fn a_marker_to_starboard_gives_starboard_thrust() {
        assert!(steady(command(600.0, 80.0, 0.0, 0.0))[1] > 0.0);
        assert!(steady(command(600.0, -80.0, 0.0, 0.0))[1] < 0.0);
    }

    #[test]
    fn a_marker_below_gives_downward_thrust() {
        // z_H points down: a marker below the vehicle has z > 0.
        assert!(steady(command(600.0, 0.0, 80.0, 0.0))[2] > 0.0);
        assert!(steady(command(600.0, 0.0, -80.0, 0.0))[2] < 0.0);
    }

    #[test]
    fn a_marker_turned_clockwise_gives_a_clockwise_moment() {
        // The marker yawed +20° in Σ_H: the vehicle must yaw +20° to face it.
        assert!(steady(command(600.0, 0.0, 0.0, 20.0))[3] > 0.0);
        assert!(steady(command(600.0, 0.0, 0.0, -20.0))[3] < 0.0);
    }

    #[test]
    fn voltages_saturate_at_the_papers_limits_and_neutral_is_still() {
        let f = steady(Voltages([-3.0, 9.0, 0.0, 5.0]));
        assert_eq!(f, [9.8, -4.9, 4.9, -0.882]);
        assert_eq!(steady(Voltages::NEUTRAL), [0.0; 4]);
        assert_eq!(steady(Voltages([2.6, 2.4, f64::NAN, 2.5])), [0.0; 4]);
    }

    #[test]
    fn thrust_lags_the_command() {
        let mut t = Thrusters::new(ThrusterConfig::default());
        let full = Voltages([0.0, 2.5, 2.5, 2.5]);
        let first = t.step(&full, 0.033).surge_n;
        assert!(first > 0.0 && first < 9.8 * 0.5, "{first}");
        for _ in 0..100 {
            t.step(&full, 0.033);
        }
        assert!((t.wrench().surge_n - 9.8).abs() < 1e-6);
    }
}
