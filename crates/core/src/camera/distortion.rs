//! Lens distortion models, in OpenCV's conventions.
//!
//! Both models map *normalised* image coordinates `(x, y) = (X/Z, Y/Z)` of an
//! ideal pinhole camera to the distorted normalised coordinates that the camera
//! matrix then turns into pixels.

use nalgebra::{Matrix3, Vector3};

use crate::error::CameraError;

/// A lens distortion model.
#[derive(Debug, Clone, PartialEq)]
// Cameras are few and the model is read per pixel: no box.
#[allow(clippy::large_enum_variant)]
pub enum Distortion {
    /// An ideal pinhole lens.
    None,
    /// OpenCV's radial-tangential model (ROS `plumb_bob` and
    /// `rational_polynomial`) with its thin-prism and tilted-sensor extensions.
    RadialTangential(RadialTangential),
    /// OpenCV's fisheye model (ROS `equidistant`): `θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`.
    Equidistant([f64; 4]),
}

/// The coefficients of OpenCV's radial-tangential model, in OpenCV's order
/// `k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 τx τy` (missing ones are zero).
#[derive(Debug, Clone, PartialEq)]
pub struct RadialTangential {
    coefficients: [f64; 14],
    /// The tilted-sensor projection and its inverse, when τx or τy is non-zero.
    tilt: Option<(Matrix3<f64>, Matrix3<f64>)>,
}

impl RadialTangential {
    /// The model with OpenCV's 4, 5, 8, 12 or 14 coefficients.
    pub fn new(coefficients: &[f64]) -> Result<Self, CameraError> {
        if ![4, 5, 8, 12, 14].contains(&coefficients.len()) {
            return Err(CameraError::CoefficientCount {
                model: "OpenCV",
                accepted: "4, 5, 8, 12 or 14",
                got: coefficients.len(),
            });
        }
        if coefficients.iter().any(|c| !c.is_finite()) {
            return Err(CameraError::NonFiniteCoefficient);
        }
        let mut all = [0.0; 14];
        all[..coefficients.len()].copy_from_slice(coefficients);
        let tilt = (all[12] != 0.0 || all[13] != 0.0).then(|| {
            let m = tilt_projection(all[12], all[13]);
            // A tilt of a few degrees is always invertible; fall back to the
            // identity rather than store a singular matrix for absurd angles.
            (m, m.try_inverse().unwrap_or_else(Matrix3::identity))
        });
        Ok(RadialTangential {
            coefficients: all,
            tilt,
        })
    }

    /// All 14 coefficients in OpenCV's order.
    pub fn coefficients(&self) -> &[f64; 14] {
        &self.coefficients
    }

    /// The coefficients up to the last non-zero one, padded to a length OpenCV
    /// accepts (4, 5, 8, 12 or 14).
    pub fn coefficients_trimmed(&self) -> Vec<f64> {
        let last = self
            .coefficients
            .iter()
            .rposition(|c| *c != 0.0)
            .map_or(0, |i| i + 1);
        let len = [4, 5, 8, 12, 14]
            .into_iter()
            .find(|&n| n >= last)
            .unwrap_or(14);
        self.coefficients[..len].to_vec()
    }

    fn distort_untilted(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, _, _] = self.coefficients;
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4;
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4;
        (xd, yd)
    }

    fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let (xd, yd) = self.distort_untilted(x, y);
        match &self.tilt {
            None => (xd, yd),
            Some((m, _)) => apply_homography(m, xd, yd),
        }
    }

    fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        let (xd, yd) = match &self.tilt {
            None => (xd, yd),
            Some((_, inv)) => apply_homography(inv, xd, yd),
        };
        newton_2d(|x, y| self.distort_untilted(x, y), xd, yd)
    }
}

/// OpenCV's matrix for the trapezoidal distortion of a sensor tilted by τx, τy
/// (radians), as in its `computeTiltProjectionMatrix`.
fn tilt_projection(tau_x: f64, tau_y: f64) -> Matrix3<f64> {
    let (sx, cx) = tau_x.sin_cos();
    let (sy, cy) = tau_y.sin_cos();
    let rot_x = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
    let rot_y = Matrix3::new(cy, 0.0, -sy, 0.0, 1.0, 0.0, sy, 0.0, cy);
    let rot_xy = rot_y * rot_x;
    let proj_z = Matrix3::new(
        rot_xy[(2, 2)],
        0.0,
        -rot_xy[(0, 2)],
        0.0,
        rot_xy[(2, 2)],
        -rot_xy[(1, 2)],
        0.0,
        0.0,
        1.0,
    );
    proj_z * rot_xy
}

fn apply_homography(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let v = m * Vector3::new(x, y, 1.0);
    let w = if v.z != 0.0 { 1.0 / v.z } else { 1.0 };
    (v.x * w, v.y * w)
}

/// Solves `f(x, y) = (tx, ty)` by Newton's method with a finite-difference
/// Jacobian, starting from `(tx, ty)`; `None` if it does not converge.
fn newton_2d(f: impl Fn(f64, f64) -> (f64, f64), tx: f64, ty: f64) -> Option<(f64, f64)> {
    const H: f64 = 1e-7;
    let (mut x, mut y) = (tx, ty);
    for _ in 0..50 {
        let (fx, fy) = f(x, y);
        let (ex, ey) = (fx - tx, fy - ty);
        if ex.abs() < 1e-13 && ey.abs() < 1e-13 {
            return Some((x, y));
        }
        let (fxh, fyh) = f(x + H, y);
        let (fxv, fyv) = f(x, y + H);
        let (j11, j21) = ((fxh - fx) / H, (fyh - fy) / H);
        let (j12, j22) = ((fxv - fx) / H, (fyv - fy) / H);
        let det = j11 * j22 - j12 * j21;
        if !det.is_finite() || det.abs() < 1e-12 {
            return None;
        }
        x -= (j22 * ex - j12 * ey) / det;
        y -= (-j21 * ex + j11 * ey) / det;
        if !x.is_finite() || !y.is_finite() {
            return None;
        }
    }
    let (fx, fy) = f(x, y);
    ((fx - tx).abs() < 1e-9 && (fy - ty).abs() < 1e-9).then_some((x, y))
}

impl Distortion {
    /// The model for OpenCV's coefficient vector (`distCoeffs`); an empty or
    /// all-zero vector is [`Distortion::None`].
    pub fn from_opencv(coefficients: &[f64]) -> Result<Self, CameraError> {
        if coefficients.is_empty() {
            return Ok(Distortion::None);
        }
        let model = RadialTangential::new(coefficients)?;
        Ok(if coefficients.iter().all(|c| *c == 0.0) {
            Distortion::None
        } else {
            Distortion::RadialTangential(model)
        })
    }

    /// The fisheye model with coefficients `k1..k4`.
    pub fn equidistant(k: &[f64]) -> Result<Self, CameraError> {
        let k: [f64; 4] = k.try_into().map_err(|_| CameraError::CoefficientCount {
            model: "equidistant",
            accepted: "4",
            got: k.len(),
        })?;
        if k.iter().any(|c| !c.is_finite()) {
            return Err(CameraError::NonFiniteCoefficient);
        }
        Ok(Distortion::Equidistant(k))
    }

    /// Whether the model is the ideal pinhole.
    pub fn is_none(&self) -> bool {
        matches!(self, Distortion::None)
    }

    /// Distorts normalised coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        match self {
            Distortion::None => (x, y),
            Distortion::RadialTangential(m) => m.distort(x, y),
            Distortion::Equidistant(k) => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-15 {
                    return (x, y);
                }
                let scale = equidistant_theta_d(k, r.atan()) / r;
                (x * scale, y * scale)
            }
        }
    }

    /// Inverts [`Distortion::distort`]: the ideal normalised coordinates that
    /// distort to `(xd, yd)`; `None` where the model cannot be inverted (far
    /// outside the calibrated field).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        match self {
            Distortion::None => Some((xd, yd)),
            Distortion::RadialTangential(m) => m.undistort(xd, yd),
            Distortion::Equidistant(k) => {
                let theta_d = (xd * xd + yd * yd).sqrt();
                if theta_d < 1e-15 {
                    return Some((xd, yd));
                }
                let mut theta = theta_d;
                for _ in 0..50 {
                    let f = equidistant_theta_d(k, theta) - theta_d;
                    let t2 = theta * theta;
                    let df = 1.0
                        + 3.0 * k[0] * t2
                        + 5.0 * k[1] * t2 * t2
                        + 7.0 * k[2] * t2 * t2 * t2
                        + 9.0 * k[3] * t2 * t2 * t2 * t2;
                    if df.abs() < 1e-12 {
                        return None;
                    }
                    theta -= f / df;
                    if f.abs() < 1e-14 {
                        break;
                    }
                }
                if !(0.0..std::f64::consts::FRAC_PI_2).contains(&theta)
                    || (equidistant_theta_d(k, theta) - theta_d).abs() > 1e-9
                {
                    return None;
                }
                let scale = theta.tan() / theta_d;
                Some((xd * scale, yd * scale))
            }
        }
    }
}

fn equidistant_theta_d(k: &[f64; 4], theta: f64) -> f64 {
    let t2 = theta * theta;
    theta * (1.0 + k[0] * t2 + k[1] * t2 * t2 + k[2] * t2 * t2 * t2 + k[3] * t2 * t2 * t2 * t2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radial_tangential_matches_hand_computed_value() {
        // x = 0.2, y = -0.1: r² = 0.05.
        let d = Distortion::from_opencv(&[-0.3, 0.1, 0.001, -0.002, 0.01]).unwrap();
        let (xd, yd) = d.distort(0.2, -0.1);
        let r2: f64 = 0.05;
        let radial = 1.0 - 0.3 * r2 + 0.1 * r2 * r2 + 0.01 * r2 * r2 * r2;
        let ex = 0.2 * radial + 2.0 * 0.001 * 0.2 * -0.1 + -0.002 * (r2 + 2.0 * 0.04);
        let ey = -0.1 * radial + 0.001 * (r2 + 2.0 * 0.01) + 2.0 * -0.002 * 0.2 * -0.1;
        assert!((xd - ex).abs() < 1e-15 && (yd - ey).abs() < 1e-15);
        // The same numbers written out: radial = 0.985251250, so
        // xd = 0.197050250 - 0.000040 - 0.000260 = 0.196750250.
        assert!((xd - 0.196_750_25).abs() < 1e-9, "{xd}");
    }

    #[test]
    fn rational_and_thin_prism_terms_enter_as_opencv_defines_them() {
        let c = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.01, 0.0, 0.0, 0.02];
        let d = Distortion::from_opencv(&c).unwrap();
        let (xd, yd) = d.distort(0.3, 0.4); // r² = 0.25
        assert!((xd - (0.3 / 1.125 + 0.01 * 0.25)).abs() < 1e-15);
        assert!((yd - (0.4 / 1.125 + 0.02 * 0.0625)).abs() < 1e-15);
    }

    #[test]
    fn every_model_inverts() {
        let models = [
            Distortion::from_opencv(&[-0.28, 0.09, 0.0012, -0.0008, -0.012]).unwrap(),
            Distortion::from_opencv(&[
                0.1, -0.05, 0.001, 0.002, 0.0, 0.02, 0.001, 0.0, 0.001, 0.0, -0.001, 0.0, 0.01,
                -0.02,
            ])
            .unwrap(),
            Distortion::equidistant(&[0.05, -0.01, 0.002, -0.0004]).unwrap(),
        ];
        for d in &models {
            for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.45, 0.35), (0.01, 0.5)] {
                let (xd, yd) = d.distort(x, y);
                let (xu, yu) = d.undistort(xd, yd).expect("inverts");
                assert!(
                    (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                    "{d:?} at ({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn equidistant_matches_hand_computed_value() {
        let d = Distortion::equidistant(&[0.1, 0.0, 0.0, 0.0]).unwrap();
        // r = 1: θ = π/4, θ_d = π/4 (1 + 0.1 π²/16), scaled onto x.
        let (xd, yd) = d.distort(1.0, 0.0);
        let theta = std::f64::consts::FRAC_PI_4;
        assert!((xd - theta * (1.0 + 0.1 * theta * theta)).abs() < 1e-15);
        assert_eq!(yd, 0.0);
    }

    #[test]
    fn coefficient_counts_follow_opencv() {
        assert!(Distortion::from_opencv(&[0.1, 0.2, 0.3]).is_err());
        assert!(Distortion::from_opencv(&[0.1; 6]).is_err());
        assert!(Distortion::from_opencv(&[f64::NAN, 0.0, 0.0, 0.0]).is_err());
        assert_eq!(
            Distortion::from_opencv(&[0.0; 5]).unwrap(),
            Distortion::None
        );
    }
}
