//! The hot path of Eq. (1): for each camera and ball, the silhouette, its
//! bounding box against the image, and the sample points read from the map,
//! eight at a time on CPUs with AVX2 (`avx2.rs`). It allocates nothing.

#[cfg(target_arch = "x86_64")]
mod avx2;

use nalgebra::Vector3;

use super::pattern::SamplePattern;
use super::silhouette::{CameraModel, Silhouette, silhouette};
use super::{BallModel, FitnessModel};
use crate::geometry::PoseParams;
use crate::vision::{HueClassMap, StereoFrame};

impl FitnessModel {
    /// `[F_L, F_R]` at the scale of maps dilated by `dilation_px`, by the
    /// AVX2 build where the CPU has it.
    pub(super) fn evaluate_per_camera_dilated(
        &self,
        frame: &StereoFrame,
        phi: &PoseParams,
        dilation_px: f32,
    ) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2, FMA and POPCNT.
            return unsafe { self.evaluate_avx2(frame, phi, dilation_px) };
        }
        self.evaluate_scalar(frame, phi, dilation_px)
    }

    /// The same code compiled for AVX2, FMA and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,popcnt")]
    unsafe fn evaluate_avx2(
        &self,
        frame: &StereoFrame,
        phi: &PoseParams,
        dilation_px: f32,
    ) -> [f64; 2] {
        self.evaluate_scalar(frame, phi, dilation_px)
    }

    #[inline(always)]
    fn evaluate_scalar(&self, frame: &StereoFrame, phi: &PoseParams, dilation_px: f32) -> [f64; 2] {
        let Some(r) = phi.rotation_matrix() else {
            return [-1.0, -1.0];
        };
        let t = Vector3::from(phi.position_mm);
        let maps = [&frame.left, &frame.right];
        // A ball with no point on the image matches nowhere: −n_in + n_out.
        let n_in = self.pattern.inner as i32;
        let n_out = self.pattern.points_per_ball() as i32 - n_in;
        let off_image = n_out - n_in;
        let mut out = [0.0; 2];
        for ((cam, map), f) in self.cameras.iter().zip(maps).zip(&mut out) {
            // The candidate pose of Σ_M in this camera's optical frame.
            let rc = cam.rotation * r;
            let tc = cam.rotation * t + cam.translation;
            let mut score = 0i32;
            for ball in &self.balls {
                let p = rc * ball.center + tc;
                score += self
                    .score_ball(cam, map, ball, p, dilation_px)
                    .unwrap_or(off_image);
            }
            *f = score as f64 / self.points_per_image;
        }
        out
    }

    /// Σ p over one ball's points in one image; `None` for a ball with no
    /// point on the image (or behind the camera).
    #[inline(always)]
    pub(super) fn score_ball(
        &self,
        cam: &CameraModel,
        map: &HueClassMap,
        ball: &BallModel,
        p: Vector3<f64>,
        dilation_px: f32,
    ) -> Option<i32> {
        let pattern = &self.pattern;
        let n = pattern.points_per_ball();
        let n_in = pattern.inner as i32;
        let n_out = n as i32 - n_in;
        let s = silhouette(cam, p, ball.radius)?;
        let inv_rho = 1.0 / s.rho_px;
        // On a map dilated by a square of half-width d, a ball's blob holds the
        // disc of radius ρ + d and lies within ρ + √2 d: inner rings scale
        // with the first, outer rings with the second.
        let grow = [
            1.0 + dilation_px * inv_rho,
            1.0 + std::f32::consts::SQRT_2 * dilation_px * inv_rho,
        ];
        let reach = pattern.reach.0 * grow[1] + pattern.reach.1.max(0.0) * inv_rho;
        // |m11 c + m12 s| ≤ |m11| + |m12|: a box around the ellipse, no square root.
        let half_u = reach * (s.axes[0].abs() + s.axes[1].abs()) + 0.01;
        let half_v = reach * (s.axes[2].abs() + s.axes[3].abs()) + 0.01;
        let (w, h) = (cam.width as f32, cam.height as f32);
        let inside = s.u - half_u >= 0.0
            && s.v - half_v >= 0.0
            && s.u + half_u <= w - 1.0
            && s.v + half_v <= h - 1.0;
        let outside = !(s.u + half_u >= -0.5
            && s.v + half_v >= -0.5
            && s.u - half_u < w - 0.5
            && s.v - half_v < h - 0.5);
        if outside {
            return None;
        }
        let (hits_in, hits_out) = if inside {
            self.hits::<false>(map, &s, inv_rho, grow, ball.bit)
        } else {
            self.hits::<true>(map, &s, inv_rho, grow, ball.bit)
        };
        Some((2 * hits_in as i32 - n_in) + (n_out - 2 * hits_out as i32))
    }

    /// Inner and outer hits of one ball; unless `CHECKED`, its whole pattern
    /// must lie on the image.
    #[inline(always)]
    fn hits<const CHECKED: bool>(
        &self,
        map: &HueClassMap,
        s: &Silhouette,
        inv_rho: f32,
        grow: [f32; 2],
        bit: u32,
    ) -> (u32, u32) {
        let pattern = &self.pattern;
        let (inner, outer) = (0..pattern.inner, pattern.inner..pattern.points_per_ball());
        #[cfg(target_arch = "x86_64")]
        if self.avx2_pattern {
            // SAFETY: set only where the CPU has AVX2, FMA and POPCNT and both
            // pattern regions are whole 8-point blocks; unless CHECKED the
            // caller checked that every point lies on the image.
            return unsafe {
                (
                    avx2::hits::<CHECKED>(map, pattern, s, inv_rho, grow[0], inner, bit),
                    avx2::hits::<CHECKED>(map, pattern, s, inv_rho, grow[1], outer, bit),
                )
            };
        }
        (
            hits_scalar::<CHECKED>(map, pattern, s, inv_rho, grow[0], inner, bit),
            hits_scalar::<CHECKED>(map, pattern, s, inv_rho, grow[1], outer, bit),
        )
    }
}

/// How many sample points `range` of the pattern, their relative radii
/// scaled by `grow`, land on pixels of ball `bit`. Unless `CHECKED`, every
/// point must lie on the image.
#[inline(always)]
fn hits_scalar<const CHECKED: bool>(
    map: &HueClassMap,
    pattern: &SamplePattern,
    s: &Silhouette,
    inv_rho: f32,
    grow: f32,
    range: std::ops::Range<usize>,
    bit: u32,
) -> u32 {
    let [m11, m12, m21, m22] = s.axes;
    // +0.5 turns truncation into rounding to the nearest pixel centre.
    let (cu, cv) = (s.u + 0.5, s.v + 0.5);
    let (w, h) = (map.width() as f32, map.height() as f32);
    let stride = map.width() as usize;
    let data = map.padded_data();
    let mask = 1u8 << bit;
    let mut hits = 0u32;
    for j in range {
        let r = (pattern.relative[j] * grow + pattern.pixels[j] * inv_rho).max(0.0);
        let (c, sn) = (pattern.cos[j], pattern.sin[j]);
        let u = cu + r * (m11 * c + m12 * sn);
        let v = cv + r * (m21 * c + m22 * sn);
        let byte = if CHECKED {
            if !(u >= 0.0 && v >= 0.0 && u < w && v < h) {
                continue;
            }
            data[v as usize * stride + u as usize]
        } else {
            debug_assert!(u >= 0.0 && v >= 0.0 && u < w && v < h);
            // SAFETY: the caller checked that the pattern's bounding box lies
            // in [0, width − 1] × [0, height − 1], so u, v are finite, in
            // range, and index the map's data.
            unsafe {
                *data.get_unchecked(
                    v.to_int_unchecked::<usize>() * stride + u.to_int_unchecked::<usize>(),
                )
            }
        };
        hits += (byte & mask) as u32;
    }
    hits >> bit
}
