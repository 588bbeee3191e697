//! The image of a ball: the exact ellipse that a sphere projects to through
//! an ideal pinhole camera.

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Side, StereoRig};

/// The image of a ball: the ellipse a sphere projects to, as its centre and the
/// 2×2 matrix taking the unit circle onto it, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Silhouette {
    /// Centre, pixel column.
    pub u: f32,
    /// Centre, pixel row.
    pub v: f32,
    /// `[m11, m12, m21, m22]`: pixel offset of unit-circle point `(c, s)` is
    /// `(m11 c + m12 s, m21 c + m22 s)`.
    pub axes: [f32; 4],
    /// The minor semi-axis in pixels: the apparent radius ρ.
    pub rho_px: f32,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct CameraModel {
    /// Σ_H → optical rotation and translation (mm).
    pub(super) rotation: Matrix3<f64>,
    pub(super) translation: Vector3<f64>,
    pub(super) fx: f32,
    pub(super) fy: f32,
    pub(super) cx: f32,
    pub(super) cy: f32,
    pub(super) skew: f32,
    /// √(fx fy), to turn the normalised minor semi-axis into pixels.
    pub(super) f_mean: f32,
    pub(super) width: u32,
    pub(super) height: u32,
}

impl CameraModel {
    /// The ideal pinhole camera on `side` of `rig`, in Σ_H.
    pub(super) fn new(rig: &StereoRig, side: Side) -> Self {
        let cam = rig.camera(side);
        let k = cam.intrinsics();
        let pose = rig.camera_from_vehicle(side);
        CameraModel {
            rotation: pose.rotation_matrix(),
            translation: pose.translation_mm(),
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            skew: k.skew as f32,
            f_mean: (k.fx * k.fy).sqrt() as f32,
            width: cam.width(),
            height: cam.height(),
        }
    }
}

/// The exact image of a sphere (centre `p` in the optical frame, radius `r`):
/// an ellipse elongated along the radial direction from the principal point.
/// With `t = tan θ` (θ the centre's angle off the optical axis) and
/// `q = tan α` (α the sphere's angular radius), the semi-axes in normalised
/// coordinates are `q (1 + t²) / (1 − t² q²)` (radial) and
/// `q √(1 + t²) / √(1 − t² q²)` (tangential), centred at `(x, y)/z · (1 + q²)/(1 − t² q²)`.
// The negated comparisons are deliberate: NaN coordinates must give `None`.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub(super) fn silhouette(cam: &CameraModel, p: Vector3<f64>, r: f64) -> Option<Silhouette> {
    // Single precision is ample here (1e-4 px at 1000 px) and halves the
    // cost of the divisions and square roots on the hot path.
    let (x, y, z) = (p.x as f32, p.y as f32, p.z as f32);
    let r = r as f32;
    if !(z > r) {
        return None;
    }
    let rp2 = x * x + y * y;
    let q2 = r * r / (rp2 + z * z - r * r);
    let inv_z = 1.0 / z;
    let t2 = rp2 * inv_z * inv_z;
    let denom = 1.0 - t2 * q2;
    if !(denom > 1e-6) {
        return None;
    }
    let inv_denom = 1.0 / denom;
    let scale = (1.0 + q2) * inv_denom * inv_z;
    let (xn, yn) = (x * scale, y * scale);
    let q = q2.sqrt();
    let stretch = (1.0 + t2) * inv_denom;
    let major = q * stretch;
    let minor = q * stretch.sqrt();
    let (er_x, er_y) = if rp2 > 1e-12 {
        let inv = 1.0 / rp2.sqrt();
        (x * inv, y * inv)
    } else {
        (1.0, 0.0)
    };
    // Columns: the major axis along e_r, the minor along e_⊥ = (−e_r.y, e_r.x),
    // both through the camera matrix.
    let (ax, ay) = (major * er_x, major * er_y);
    let (bx, by) = (-minor * er_y, minor * er_x);
    Some(Silhouette {
        u: cam.fx * xn + cam.skew * yn + cam.cx,
        v: cam.fy * yn + cam.cy,
        axes: [
            cam.fx * ax + cam.skew * ay,
            cam.fx * bx + cam.skew * by,
            cam.fy * ay,
            cam.fy * by,
        ],
        rho_px: minor * cam.f_mean,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silhouette_matches_brute_force_tangent_rays() {
        let cam = &CameraModel::new(&StereoRig::paper(), Side::Left);
        // A ball well off-axis, where the ellipse is visibly elongated.
        let p = Vector3::new(180.0, -120.0, 380.0);
        let s = silhouette(cam, p, 20.0).unwrap();
        // Rays tangent to the sphere: directions at angle α from the centre direction.
        let c = p;
        let d = c.norm();
        let alpha = (20.0 / d).asin();
        let axis = c / d;
        let e1 = axis.cross(&Vector3::z()).normalize();
        let e2 = axis.cross(&e1);
        let mut max_err: f64 = 0.0;
        for k in 0..360 {
            let phi = (k as f64).to_radians();
            let ray = axis * alpha.cos() + (e1 * phi.cos() + e2 * phi.sin()) * alpha.sin();
            let (u, v) = (600.0 * ray.x / ray.z + 319.5, 600.0 * ray.y / ray.z + 239.5);
            // Map back through the ellipse matrix: it must land on the unit circle.
            let (du, dv) = (u - s.u as f64, v - s.v as f64);
            let [a, b, c2, d2] = s.axes.map(|x| x as f64);
            let det = a * d2 - b * c2;
            let (x, y) = ((d2 * du - b * dv) / det, (-c2 * du + a * dv) / det);
            max_err = max_err.max(((x * x + y * y).sqrt() - 1.0).abs());
        }
        assert!(max_err < 1e-4, "silhouette off by {max_err} of its radius");
        // And it is really an ellipse, not a circle: elongation above 5 %.
        let major = (s.axes[0].powi(2) + s.axes[2].powi(2)).sqrt();
        assert!(major / s.rho_px > 1.05, "{s:?}");
    }
}
