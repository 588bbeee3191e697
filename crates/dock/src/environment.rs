//! The sea around the vehicle (section 6.1.2): linear (Airy) waves in the
//! paper's 2.1 m of water, whose orbital velocities and accelerations act on
//! the vehicle, and a slow uniform current.
//!
//! World frame W: x north, y east, z down from the still water surface.

use serde::{Deserialize, Serialize};

use crate::vehicle::GRAVITY_M_S2;

/// The paper's water depth from surface to sea bottom, mm (section 6.1.2).
pub const PAPER_WATER_DEPTH_MM: f64 = 2100.0;

/// One train of linear waves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waves {
    /// Crest-to-trough height, mm (0: calm).
    pub height_mm: f64,
    /// Period, s.
    pub period_s: f64,
    /// Direction the waves travel toward, degrees from north (x) toward east (y).
    pub direction_deg: f64,
    /// Phase at the origin at t = 0, rad.
    pub phase_rad: f64,
    /// Water depth, mm.
    pub water_depth_mm: f64,
}

impl Waves {
    /// No waves.
    pub fn calm() -> Self {
        Waves {
            height_mm: 0.0,
            ..Waves::default()
        }
    }

    /// The wave number k (rad/m) of the linear dispersion relation
    /// ω² = g k tanh(k h), by Newton's method from the deep-water guess.
    pub fn wave_number(&self) -> f64 {
        let omega = std::f64::consts::TAU / self.period_s;
        let h = self.water_depth_mm / 1000.0;
        let mut k = omega * omega / GRAVITY_M_S2;
        for _ in 0..50 {
            let t = (k * h).tanh();
            let f = GRAVITY_M_S2 * k * t - omega * omega;
            let df = GRAVITY_M_S2 * (t + k * h * (1.0 - t * t));
            let next = k - f / df;
            if (next - k).abs() < 1e-12 {
                return next;
            }
            k = next;
        }
        k
    }
}

impl Default for Waves {
    /// A short harbour chop at the paper's site: 6 cm high, 2.5 s period,
    /// travelling across the docking line.
    fn default() -> Self {
        Waves {
            height_mm: 60.0,
            period_s: 2.5,
            direction_deg: 60.0,
            phase_rad: 0.0,
            water_depth_mm: PAPER_WATER_DEPTH_MM,
        }
    }
}

/// A uniform current.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Current {
    /// Speed, mm/s.
    pub speed_mm_s: f64,
    /// Direction it flows toward, degrees from north toward east.
    pub direction_deg: f64,
}

/// The water's motion at a point: velocity and acceleration in W.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Fluid {
    /// m/s.
    pub velocity_m_s: [f64; 3],
    /// m/s².
    pub acceleration_m_s2: [f64; 3],
}

/// Waves and current.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sea {
    /// The wave train.
    pub waves: Waves,
    /// The current.
    pub current: Current,
}

impl Sea {
    /// The water's motion at `position_m` (W) at time `t_s`: the current
    /// plus Airy's orbital velocity and acceleration at that depth,
    /// `u = a ω cosh(k(h−d))/sinh(kh) cos(θ)`, `w = −a ω sinh(k(h−d))/sinh(kh)
    /// sin(θ)` (z down), `θ = k·x − ω t + φ` (Dean & Dalrymple, *Water Wave
    /// Mechanics for Engineers and Scientists*, 1991, ch. 4).
    pub fn fluid_at(&self, position_m: [f64; 3], t_s: f64) -> Fluid {
        let c = &self.current;
        let (cs, cc) = c.direction_deg.to_radians().sin_cos();
        let speed = c.speed_mm_s / 1000.0;
        let mut fluid = Fluid {
            velocity_m_s: [speed * cc, speed * cs, 0.0],
            acceleration_m_s2: [0.0; 3],
        };
        let w = &self.waves;
        if !(w.height_mm > 0.0 && w.period_s > 0.0 && w.water_depth_mm > 0.0) {
            return fluid;
        }
        let a = w.height_mm / 2000.0;
        let omega = std::f64::consts::TAU / w.period_s;
        let k = w.wave_number();
        let h = w.water_depth_mm / 1000.0;
        let depth = position_m[2].clamp(0.0, h);
        let (ds, dc) = w.direction_deg.to_radians().sin_cos();
        let theta = k * (dc * position_m[0] + ds * position_m[1]) - omega * t_s + w.phase_rad;
        let (st, ct) = theta.sin_cos();
        let horizontal = a * omega * (k * (h - depth)).cosh() / (k * h).sinh();
        let vertical = a * omega * (k * (h - depth)).sinh() / (k * h).sinh();
        let uh = horizontal * ct;
        // Up is −z: the surface rises where the horizontal flow is forward.
        let uz = -vertical * st;
        fluid.velocity_m_s[0] += uh * dc;
        fluid.velocity_m_s[1] += uh * ds;
        fluid.velocity_m_s[2] += uz;
        let ah = horizontal * omega * st;
        let az = vertical * omega * ct;
        fluid.acceleration_m_s2 = [ah * dc, ah * ds, az];
        fluid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wave_number_solves_the_dispersion_relation() {
        let w = Waves::default();
        let k = w.wave_number();
        let omega = std::f64::consts::TAU / w.period_s;
        let residual = GRAVITY_M_S2 * k * (k * w.water_depth_mm / 1000.0).tanh() - omega * omega;
        assert!(residual.abs() < 1e-9);
        // 2.5 s in 2.1 m is intermediate water: the bottom shortens the wave
        // (a larger k than the deep-water ω²/g).
        assert!(k > omega * omega / GRAVITY_M_S2);
    }

    #[test]
    fn orbits_shrink_with_depth_and_accelerations_are_the_velocitys_rate() {
        let sea = Sea::default();
        let near = sea.fluid_at([0.0, 0.0, 0.2], 0.0);
        let deep = sea.fluid_at([0.0, 0.0, 1.8], 0.0);
        let speed = |f: &Fluid| f.velocity_m_s.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(speed(&near) > speed(&deep));
        let dt = 1e-5;
        let (a, b) = (
            sea.fluid_at([0.3, 0.1, 1.0], 1.0),
            sea.fluid_at([0.3, 0.1, 1.0], 1.0 + dt),
        );
        for k in 0..3 {
            let rate = (b.velocity_m_s[k] - a.velocity_m_s[k]) / dt;
            assert!((rate - a.acceleration_m_s2[k]).abs() < 1e-3, "{k}: {rate}");
        }
    }

    #[test]
    fn a_calm_sea_is_the_current_alone() {
        let sea = Sea {
            waves: Waves::calm(),
            current: Current {
                speed_mm_s: 50.0,
                direction_deg: 90.0,
            },
        };
        let f = sea.fluid_at([1.0, 2.0, 1.0], 3.0);
        assert!(f.velocity_m_s[0].abs() < 1e-12 && (f.velocity_m_s[1] - 0.05).abs() < 1e-12);
        assert_eq!(f.acceleration_m_s2, [0.0; 3]);
    }
}
