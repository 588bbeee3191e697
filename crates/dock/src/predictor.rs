//! The relative pose now from poses measured a latency ago: what the live
//! loop's controller acts on when the video reaches it 100–150 ms after its
//! capture (H.264 encoding, the network, decoding), long enough against the
//! vehicle's response to turn the simulation's P+D law into a limit cycle.
//!
//! Per axis (x, y, z of the marker in Σ_H, and its yaw) a Kalman filter on
//! position and rate, with the vehicle's own model as its input: the
//! thrust of the commands already sent (the thrusters' lag included, a
//! shadow of [`Thrusters`]) over the axis' mass with added mass, against its
//! linear and quadratic damping ([`VehicleParams`]). Each measurement updates
//! the filter at its capture time; the state is then carried to the present
//! through the commands sent since — a Smith predictor — and the
//! controller's unchanged gains act on that position and rate instead of a
//! stale pose and a finite-difference rate.
//!
//! The marker moves in Σ_H opposite to the vehicle: a force pushing the
//! vehicle along +y_H moves the marker toward −y_H. Waves, currents and the
//! coupling of yaw into sway are the filter's process noise.

use crate::thruster::{ThrusterConfig, Thrusters, Voltages, Wrench};
use crate::vehicle::VehicleParams;

/// Step of the filter's propagation and of the shadow thrusters, s.
const STEP_S: f64 = 0.005;
/// Seconds of thrust history kept: beyond any latency worth controlling on.
const HISTORY_S: f64 = 2.0;

/// The filter's noise: how far the model and the measurements are trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorNoise {
    /// σ of each measurement: x, y, z (mm) and yaw (degrees) — RM-GA's
    /// pose on compressed video at the docking distances.
    pub measurement: [f64; 4],
    /// σ of the unmodelled acceleration: x, y, z (mm/s²) and yaw (°/s²) —
    /// waves, current, the yaw's coupling into sway.
    pub acceleration: [f64; 4],
}

impl Default for PredictorNoise {
    fn default() -> Self {
        PredictorNoise {
            measurement: [8.0, 4.0, 4.0, 0.7],
            acceleration: [300.0, 300.0, 300.0, 30.0],
        }
    }
}

/// One axis: position and rate with their covariance.
#[derive(Debug, Clone, Copy)]
struct Axis {
    p: f64,
    v: f64,
    cov: [[f64; 2]; 2],
}

/// The pose predictor of the live loop.
#[derive(Debug, Clone)]
pub struct Predictor {
    noise: PredictorNoise,
    /// Effective mass per axis (kg; yaw: kg·m²).
    mass: [f64; 4],
    /// Linear and quadratic damping per axis.
    damping: [(f64, f64); 4],
    shadow: Thrusters,
    /// The command in force since `shadow_t`.
    command: Voltages,
    shadow_t: Option<f64>,
    /// (time, wrench) every [`STEP_S`] of the shadow.
    history: std::collections::VecDeque<(f64, Wrench)>,
    axes: Option<[Axis; 4]>,
    /// The time of `axes`.
    t: f64,
}

fn wrench_axis(w: &Wrench, k: usize) -> f64 {
    [w.surge_n, w.sway_n, w.heave_n, w.yaw_nm][k]
}

/// Unit conversions: metres (radians) to the axis' mm (degrees).
const SCALE: [f64; 4] = [1000.0, 1000.0, 1000.0, 180.0 / std::f64::consts::PI];

impl Predictor {
    /// A predictor of a vehicle with `params` and `thrusters`.
    pub fn new(params: &VehicleParams, thrusters: ThrusterConfig, noise: PredictorNoise) -> Self {
        let m = params.mass_kg;
        let a = params.added_mass_kg;
        let inertia = params.inertia_kg_m2[2] + params.added_inertia_kg_m2[2];
        let (l, q) = (params.linear_damping, params.quadratic_damping);
        Predictor {
            noise,
            mass: [m + a[0], m + a[1], m + a[2], inertia],
            damping: [(l[0], q[0]), (l[1], q[1]), (l[2], q[2]), (l[5], q[5])],
            shadow: Thrusters::new(thrusters),
            command: Voltages::NEUTRAL,
            shadow_t: None,
            history: Default::default(),
            axes: None,
            t: 0.0,
        }
    }

    /// Forgets the pose (it was lost): the next measurement starts afresh.
    /// The thrust history goes on.
    pub fn reset(&mut self) {
        self.axes = None;
    }

    /// Runs the shadow thrusters up to `t_s` under the command in force.
    fn advance_shadow(&mut self, t_s: f64) {
        let t0 = *self.shadow_t.get_or_insert(t_s);
        let mut t = t0;
        while t + STEP_S <= t_s {
            let w = self.shadow.step(&self.command, STEP_S);
            t += STEP_S;
            self.history.push_back((t, w));
        }
        self.shadow_t = Some(t);
        while self
            .history
            .front()
            .is_some_and(|&(h, _)| h < t_s - HISTORY_S)
        {
            self.history.pop_front();
        }
    }

    /// The wrench at `t_s`: the shadow's sample at or before it.
    fn wrench_at(&self, t_s: f64) -> Wrench {
        let i = self.history.partition_point(|&(h, _)| h <= t_s);
        match i {
            0 => self.history.front().map(|h| h.1).unwrap_or_default(),
            i => self.history[i - 1].1,
        }
    }

    /// The marker's acceleration on axis `k` at rate `v`, under `force`.
    fn acceleration(&self, k: usize, v: f64, force: f64) -> f64 {
        let (d1, d2) = self.damping[k];
        let vs = v / SCALE[k];
        -SCALE[k] * (force + d1 * vs + d2 * vs.abs() * vs) / self.mass[k]
    }

    /// Carries `axes` from `from_s` to `to_s`, with their covariance when
    /// `covariance`.
    fn propagate(&self, axes: &mut [Axis; 4], from_s: f64, to_s: f64, covariance: bool) {
        let mut t = from_s;
        while t < to_s - 1e-9 {
            let dt = STEP_S.min(to_s - t);
            let w = self.wrench_at(t);
            for (k, a) in axes.iter_mut().enumerate() {
                let acc = self.acceleration(k, a.v, wrench_axis(&w, k));
                a.p += a.v * dt + 0.5 * acc * dt * dt;
                a.v += acc * dt;
                if covariance {
                    let (d1, _) = self.damping[k];
                    let f = [[1.0, dt], [0.0, 1.0 - d1 * dt / self.mass[k]]];
                    let c = a.cov;
                    // F C Fᵀ.
                    let fc = [
                        [
                            f[0][0] * c[0][0] + f[0][1] * c[1][0],
                            f[0][0] * c[0][1] + f[0][1] * c[1][1],
                        ],
                        [f[1][1] * c[1][0], f[1][1] * c[1][1]],
                    ];
                    let mut n = [
                        [fc[0][0] * f[0][0] + fc[0][1] * f[0][1], fc[0][1] * f[1][1]],
                        [fc[1][0] * f[0][0] + fc[1][1] * f[0][1], fc[1][1] * f[1][1]],
                    ];
                    // White acceleration noise over dt.
                    let s2 = self.noise.acceleration[k].powi(2);
                    n[0][0] += s2 * dt.powi(3) / 3.0;
                    n[0][1] += s2 * dt.powi(2) / 2.0;
                    n[1][0] += s2 * dt.powi(2) / 2.0;
                    n[1][1] += s2 * dt;
                    a.cov = n;
                }
            }
            t += dt;
        }
    }

    /// Takes the measurement `m` (x, y, z mm, yaw degrees) captured at
    /// `capture_s` and returns the position and rate per axis at `now_s`
    /// (the same clock, `now_s` ≥ `capture_s`).
    pub fn update(&mut self, m: [f64; 4], capture_s: f64, now_s: f64) -> ([f64; 4], [f64; 4]) {
        self.advance_shadow(now_s);
        let mut axes = match self.axes {
            Some(mut axes) if capture_s >= self.t => {
                self.propagate(&mut axes, self.t, capture_s, true);
                for (k, a) in axes.iter_mut().enumerate() {
                    let r = self.noise.measurement[k].powi(2);
                    let s = a.cov[0][0] + r;
                    let gain = [a.cov[0][0] / s, a.cov[1][0] / s];
                    let innovation = m[k] - a.p;
                    a.p += gain[0] * innovation;
                    a.v += gain[1] * innovation;
                    let c = a.cov;
                    a.cov = [
                        [(1.0 - gain[0]) * c[0][0], (1.0 - gain[0]) * c[0][1]],
                        [c[1][0] - gain[1] * c[0][0], c[1][1] - gain[1] * c[0][1]],
                    ];
                }
                axes
            }
            // A first measurement (or one out of order): at rest, the rate
            // unknown within a tenth of a metre (10°) per second.
            _ => std::array::from_fn(|k| Axis {
                p: m[k],
                v: 0.0,
                cov: [
                    [self.noise.measurement[k].powi(2), 0.0],
                    [0.0, (0.1 * SCALE[k]).powi(2)],
                ],
            }),
        };
        self.axes = Some(axes);
        self.t = capture_s;
        self.propagate(&mut axes, capture_s, now_s.max(capture_s), false);
        (axes.map(|a| a.p), axes.map(|a| a.v))
    }

    /// The command sent at `t_s`, in force from then on.
    pub fn commanded(&mut self, command: Voltages, t_s: f64) {
        self.advance_shadow(t_s);
        self.command = command;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn predictor() -> Predictor {
        Predictor::new(
            &VehicleParams::bluerov2(),
            ThrusterConfig::default(),
            PredictorNoise::default(),
        )
    }

    #[test]
    fn a_steady_pose_is_predicted_where_it_was_at_rest() {
        let mut p = predictor();
        let mut out = ([0.0; 4], [0.0; 4]);
        for k in 0..30 {
            let t = k as f64 / 30.0;
            out = p.update([600.0, 10.0, -5.0, 2.0], t, t + 0.12);
            p.commanded(Voltages::NEUTRAL, t + 0.12);
        }
        for k in 0..4 {
            assert!(
                (out.0[k] - [600.0, 10.0, -5.0, 2.0][k]).abs() < 0.5,
                "{out:?}"
            );
            assert!(out.1[k].abs() < 1.0, "{out:?}");
        }
    }

    #[test]
    fn thrust_already_commanded_moves_the_prediction_the_way_the_vehicle_goes() {
        let mut p = predictor();
        // Full sway thrust to starboard (below 2.5 V: +y_H) since 0.1 s:
        // the vehicle moves right, the marker toward −y_H.
        p.update([600.0, 0.0, 0.0, 0.0], 0.0, 0.0);
        p.commanded(Voltages([2.5, 0.0, 2.5, 2.5]), 0.0);
        p.update([600.0, 0.0, 0.0, 0.0], 0.2, 0.2);
        let (pos, rate) = p.update([600.0, 0.0, 0.0, 0.0], 0.2, 0.35);
        assert!(rate[1] < -5.0 && pos[1] < 0.0, "{pos:?} {rate:?}");
        assert!(rate[0].abs() < 1e-9 && rate[3].abs() < 1e-9);
    }
}
