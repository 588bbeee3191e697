//! The vehicle: a small ROV's 4-DOF (surge, sway, heave, yaw) rigid-body
//! dynamics with added mass and linear + quadratic damping on the velocity
//! relative to the water, and roll and pitch as lightly damped pendulums held
//! near level by the righting moment (the centre of buoyancy above the
//! centre of gravity, section 6.1.3), rocked by the waves' accelerations so
//! that the cameras move as on a real vehicle.
//!
//! State in the world frame W (x north, y east, z down, origin at the water
//! surface above the marker), SI units inside; poses leave in millimetres
//! and degrees. The parameters are a BlueROV2's, identified by Wu (2018).

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::environment::Fluid;
use crate::thruster::Wrench;

/// Standard gravity, m/s² (CGPM 1901, the conventional value).
pub const GRAVITY_M_S2: f64 = 9.80665;

/// A vehicle's mass, inertia, hydrodynamic coefficients and hydrostatics.
/// Coefficients are positive magnitudes (the damping opposes the motion).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Moments of inertia about x, y, z, kg·m².
    pub inertia_kg_m2: [f64; 3],
    /// Added mass in surge, sway, heave, kg (`-X_u̇`, `-Y_v̇`, `-Z_ẇ`).
    pub added_mass_kg: [f64; 3],
    /// Added inertia in roll, pitch, yaw, kg·m² (`-K_ṗ`, `-M_q̇`, `-N_ṙ`).
    pub added_inertia_kg_m2: [f64; 3],
    /// Linear damping in surge, sway, heave, N·s/m; roll, pitch, yaw, N·m·s.
    pub linear_damping: [f64; 6],
    /// Quadratic damping in surge, sway, heave, N·s²/m²; roll, pitch, yaw, N·m·s².
    pub quadratic_damping: [f64; 6],
    /// Height of the centre of buoyancy above the centre of gravity, mm.
    pub metacentric_height_mm: f64,
    /// Buoyancy minus weight, N (positive: the vehicle floats up).
    pub net_buoyancy_n: f64,
}

impl VehicleParams {
    /// A BlueROV2 (standard configuration) as identified by C.-J. Wu, *6-DoF
    /// Modelling and Control of a Remotely Operated Vehicle*, MEng thesis,
    /// Flinders University, 2018 (Tables of the identified model, as also
    /// used by von Benzon et al., *An Open-Source Benchmark Simulator:
    /// Control of a BlueROV2 Underwater Robot*, J. Mar. Sci. Eng. 10, 1898,
    /// 2022): m = 11.5 kg, I = 0.16 kg·m² about each axis, added mass
    /// X_u̇ = −5.5 kg, Y_v̇ = −12.7 kg, Z_ẇ = −14.57 kg, K_ṗ = M_q̇ = N_ṙ =
    /// −0.12 kg·m², linear damping X_u = −4.03, Y_v = −6.22, Z_w = −5.18,
    /// K_p = M_q = N_r = −0.07, quadratic damping X_u|u| = −18.18,
    /// Y_v|v| = −21.66, Z_w|w| = −36.99, K_p|p| = M_q|q| = N_r|r| = −1.55,
    /// centre of gravity 20 mm below the centre of buoyancy.
    ///
    /// Wu's vehicle is 2 N buoyant (W = 112.8 N, B = 114.8 N); a pilot trims
    /// a docking vehicle nearly neutral with ballast, so 0.5 N is left here.
    pub fn bluerov2() -> Self {
        VehicleParams {
            mass_kg: 11.5,
            inertia_kg_m2: [0.16, 0.16, 0.16],
            added_mass_kg: [5.5, 12.7, 14.57],
            added_inertia_kg_m2: [0.12, 0.12, 0.12],
            linear_damping: [4.03, 6.22, 5.18, 0.07, 0.07, 0.07],
            quadratic_damping: [18.18, 21.66, 36.99, 1.55, 1.55, 1.55],
            metacentric_height_mm: 20.0,
            net_buoyancy_n: 0.5,
        }
    }
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams::bluerov2()
    }
}

/// Where the vehicle is and how it moves: Σ_H's origin in W, its attitude,
/// and its velocities in Σ_H.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleState {
    /// Position of Σ_H's origin in W (x north, y east, z down), m.
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw (ZYX), rad.
    pub attitude_rad: [f64; 3],
    /// Surge, sway, heave velocity in Σ_H, m/s.
    pub velocity_m_s: [f64; 3],
    /// Roll, pitch, yaw rate, rad/s.
    pub rate_rad_s: [f64; 3],
}

impl VehicleState {
    /// At rest at `position_m` with heading `yaw_deg`, level.
    pub fn at_rest(position_m: [f64; 3], yaw_deg: f64) -> Self {
        VehicleState {
            position_m,
            attitude_rad: [0.0, 0.0, yaw_deg.to_radians()],
            velocity_m_s: [0.0; 3],
            rate_rad_s: [0.0; 3],
        }
    }

    /// The rotation from Σ_H to W.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        let [r, p, y] = self.attitude_rad;
        UnitQuaternion::from_euler_angles(r, p, y)
    }

    /// The world's downward direction in Σ_H.
    pub fn down_in_vehicle(&self) -> Vector3<f64> {
        self.rotation().inverse() * Vector3::z()
    }
}

/// The vehicle's dynamics.
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    state: VehicleState,
}

impl Vehicle {
    /// A vehicle in `state`.
    pub fn new(params: VehicleParams, state: VehicleState) -> Self {
        Vehicle { params, state }
    }

    /// The state now.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// The parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// Advances the state by `dt_s` (semi-implicit Euler) under the
    /// thrusters' `thrust` and the water's motion `fluid` at the vehicle
    /// (velocity and acceleration in W).
    pub fn step(&mut self, thrust: &Wrench, fluid: &Fluid, dt_s: f64) {
        let p = &self.params;
        let s = &mut self.state;
        let to_body = {
            let [_, _, yaw] = s.attitude_rad;
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw).inverse()
        };
        let water_v = to_body * Vector3::from(fluid.velocity_m_s);
        let water_a = to_body * Vector3::from(fluid.acceleration_m_s2);
        let [u, v, w] = s.velocity_m_s;
        let r = s.rate_rad_s[2];
        let rel = [u - water_v.x, v - water_v.y, w - water_v.z];
        let m = p.mass_kg;
        let ma = p.added_mass_kg;
        let damp = |k: usize, x: f64| (p.linear_damping[k] + p.quadratic_damping[k] * x.abs()) * x;
        // Froude–Krylov and added-mass force of an accelerating fluid on a
        // neutrally buoyant body (displaced mass ≈ m): (m + m_a) a_water.
        let tau = thrust.to_array();
        let du = (tau[0] + (m + ma[1]) * v * r - damp(0, rel[0]) + (m + ma[0]) * water_a.x)
            / (m + ma[0]);
        let dv = (tau[1] - (m + ma[0]) * u * r - damp(1, rel[1]) + (m + ma[1]) * water_a.y)
            / (m + ma[1]);
        let dw =
            (tau[2] - p.net_buoyancy_n - damp(2, rel[2]) + (m + ma[2]) * water_a.z) / (m + ma[2]);
        let dr = (tau[3] - damp(5, r)) / (p.inertia_kg_m2[2] + p.added_inertia_kg_m2[2]);
        // Roll and pitch: the righting moment W·BG·sin, rocked by the water's
        // acceleration acting on the offset centre of gravity.
        let bg_m = p.metacentric_height_mm / 1000.0;
        let weight_bg = m * GRAVITY_M_S2 * bg_m;
        let [phi, theta, _] = s.attitude_rad;
        let [pr, qr, _] = s.rate_rad_s;
        let dp = (-weight_bg * phi.sin() - damp(3, pr) - m * bg_m * water_a.y)
            / (p.inertia_kg_m2[0] + p.added_inertia_kg_m2[0]);
        let dq = (-weight_bg * theta.sin() - damp(4, qr) + m * bg_m * water_a.x)
            / (p.inertia_kg_m2[1] + p.added_inertia_kg_m2[1]);
        s.velocity_m_s = [u + du * dt_s, v + dv * dt_s, w + dw * dt_s];
        s.rate_rad_s = [pr + dp * dt_s, qr + dq * dt_s, r + dr * dt_s];
        let [u, v, w] = s.velocity_m_s;
        let yaw = s.attitude_rad[2];
        let (sy, cy) = yaw.sin_cos();
        s.position_m[0] += (cy * u - sy * v) * dt_s;
        s.position_m[1] += (sy * u + cy * v) * dt_s;
        s.position_m[2] += w * dt_s;
        for k in 0..3 {
            s.attitude_rad[k] += s.rate_rad_s[k] * dt_s;
        }
        s.attitude_rad[2] = wrap_pi(s.attitude_rad[2]);
    }
}

/// An angle in (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still() -> Fluid {
        Fluid::default()
    }

    #[test]
    fn full_surge_reaches_the_speed_its_damping_allows() {
        let mut v = Vehicle::new(
            VehicleParams::bluerov2(),
            VehicleState::at_rest([0.0; 3], 0.0),
        );
        let thrust = Wrench {
            surge_n: 9.8,
            ..Wrench::default()
        };
        for _ in 0..20_000 {
            v.step(&thrust, &still(), 0.001);
        }
        // 4.03 u + 18.18 u² = 9.8 N.
        let u = (-4.03 + (4.03f64.powi(2) + 4.0 * 18.18 * 9.8).sqrt()) / (2.0 * 18.18);
        assert!((v.state().velocity_m_s[0] - u).abs() < 1e-3);
        assert!((v.state().position_m[0] - 20.0 * u).abs() < 1.0);
    }

    #[test]
    fn the_righting_moment_levels_a_tilted_vehicle() {
        let mut s = VehicleState::at_rest([0.0; 3], 0.0);
        s.attitude_rad = [0.2, -0.2, 0.0];
        let mut v = Vehicle::new(VehicleParams::bluerov2(), s);
        for _ in 0..30_000 {
            v.step(&Wrench::default(), &still(), 0.001);
        }
        let [r, p, _] = v.state().attitude_rad;
        assert!(r.abs() < 0.01 && p.abs() < 0.01, "{r} {p}");
    }

    #[test]
    fn a_vehicle_without_thrust_drifts_with_the_current() {
        let mut v = Vehicle::new(
            VehicleParams::bluerov2(),
            VehicleState::at_rest([0.0; 3], 90.0),
        );
        let fluid = Fluid {
            velocity_m_s: [0.1, 0.0, 0.0],
            acceleration_m_s2: [0.0; 3],
        };
        for _ in 0..60_000 {
            v.step(&Wrench::default(), &fluid, 0.001);
        }
        // Heading east, the northward current is a sway to port in Σ_H.
        let s = v.state();
        assert!(
            (s.velocity_m_s[1] + 0.1).abs() < 2e-3,
            "{:?}",
            s.velocity_m_s
        );
        assert!(s.position_m[0] > 4.0);
    }

    #[test]
    fn angles_wrap_into_one_turn() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-12);
    }
}
