//! The fitness of Eq. (1): how well the marker model at a candidate pose φ
//! matches both hue-class maps of a stereo frame.
//!
//! For each camera and ball the model ball is projected, exactly, as the
//! ellipse that a sphere images to, and sample points are read: *inner* points
//! (S_in, inside the silhouette) score +1 where the pixel shows the ball's hue
//! and −1 where it does not; *outer* points (S_out, the background envelope)
//! score +1 where it does not and −1 where it does. Points off the image count
//! as "no match". `F_L` and `F_R` are each the sum over all balls divided by the
//! number of points, and `F = (F_L + F_R) / 2 ∈ [−1, 1]`: 1 when model and image
//! coincide, 0 when the marker is absent (inner and outer points are equally
//! many, so a blank image scores exactly 0), which keeps the paper's thresholds
//! meaningful (0.2 = detected, 0.6 = good).
//!
//! The sample points lie on rings whose radius is `relative · ρ + pixels`, ρ the
//! apparent radius. Rings a fraction of a pixel inside and outside the edge make
//! the fitness fall as soon as the model slides off the ball, so there is no flat
//! plateau at the top (a plateau a pixel wide costs ≈3 mm of depth at 600 mm);
//! rings deep inside and far outside keep a wide basin for the search.
//! `docs/sample-pattern.png` shows the shipped pattern.
//!
//! [`FitnessModel::evaluate`] is the hot path: it allocates nothing, skips balls
//! whose points all fall off the image, reads the map without bounds checks
//! when the whole pattern is known to lie inside it, sends points off the image
//! to a sentinel byte instead of branching, and on CPUs with AVX2 computes and
//! gathers eight sample points at a time (`avx2.rs`; the portable code gives
//! the same counts, which a test checks).

#[cfg(target_arch = "x86_64")]
mod avx2;

use crate::camera::{Side, StereoRig};
use crate::error::ConfigError;
use crate::geometry::PoseParams;
use crate::marker::MarkerModel;
use crate::optim::Objective;
use crate::vision::{HueClassMap, StereoFrame};

/// Which part of the ball model a sample point belongs to (Fig. 4c).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// S_in: should show the ball's hue.
    Inner,
    /// S_out: the background envelope, should not.
    Outer,
}

/// A ring of sample points at radius `relative · ρ + pixels`, ρ the ball's
/// apparent radius in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ring {
    /// Inner or outer.
    pub region: Region,
    /// Radius as a fraction of ρ.
    pub relative: f32,
    /// Radius offset in pixels (negative: inward).
    pub pixels: f32,
    /// Number of points, evenly spaced in angle.
    pub points: u16,
    /// Angular offset of the first point, as a fraction of the spacing.
    pub phase: f32,
}

/// The sample points of one ball model (Fig. 4c), as rings.
///
/// Stored point by point, inner points first, as separate arrays of
/// direction and radius terms, so that the hot path computes all of a ball's
/// pixel indices in one vectorisable pass.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplePattern {
    cos: Vec<f32>,
    sin: Vec<f32>,
    relative: Vec<f32>,
    pixels: Vec<f32>,
    inner: usize,
    /// Largest ring radius as `(relative, pixels)`, for the bounding box.
    reach: (f32, f32),
}

impl SamplePattern {
    /// A pattern from its rings. Inner and outer points must be equally many,
    /// so that an image without the marker scores 0; a bad pattern is a
    /// [`ConfigError`] of the estimator's `pattern`.
    pub fn new(rings: &[Ring]) -> Result<Self, ConfigError> {
        let mut pattern = SamplePattern {
            cos: Vec::new(),
            sin: Vec::new(),
            relative: Vec::new(),
            pixels: Vec::new(),
            inner: 0,
            reach: (0.0, 0.0),
        };
        for ring in rings {
            if ring.points == 0
                || !(ring.relative.is_finite() && ring.pixels.is_finite() && ring.phase.is_finite())
            {
                return Err(ConfigError::new(
                    "pattern",
                    format!("ring {ring:?} needs points and finite radii"),
                ));
            }
            if ring.relative < 0.0 || (ring.region == Region::Inner && ring.relative > 1.0) {
                return Err(ConfigError::new(
                    "pattern",
                    format!("ring {ring:?}: relative radii lie in 0.. ρ, inner ones in 0..1 ρ"),
                ));
            }
            pattern.reach = (
                pattern.reach.0.max(ring.relative),
                pattern.reach.1.max(ring.pixels),
            );
        }
        for region in [Region::Inner, Region::Outer] {
            for ring in rings.iter().filter(|r| r.region == region) {
                let step = std::f32::consts::TAU / ring.points as f32;
                for k in 0..ring.points {
                    let theta = (k as f32 + ring.phase) * step;
                    pattern.cos.push(theta.cos());
                    pattern.sin.push(theta.sin());
                    pattern.relative.push(ring.relative);
                    pattern.pixels.push(ring.pixels);
                }
            }
            if region == Region::Inner {
                pattern.inner = pattern.cos.len();
            }
        }
        let outer = pattern.cos.len() - pattern.inner;
        if pattern.inner == 0 || pattern.inner != outer {
            return Err(ConfigError::new(
                "pattern",
                format!(
                    "a pattern needs as many inner as outer points (has {} and {outer})",
                    pattern.inner
                ),
            ));
        }
        Ok(pattern)
    }

    /// Sample points per ball.
    pub fn points_per_ball(&self) -> usize {
        self.cos.len()
    }

    /// The points for a circular ball image of radius `rho_px` centred at the
    /// origin, in pixels: what [`FitnessModel::evaluate`] reads.
    pub fn points(&self, rho_px: f64) -> Vec<(Region, f64, f64)> {
        (0..self.cos.len())
            .map(|j| {
                let region = if j < self.inner {
                    Region::Inner
                } else {
                    Region::Outer
                };
                let r = (self.relative[j] as f64 * rho_px + self.pixels[j] as f64).max(0.0);
                (region, r * self.cos[j] as f64, r * self.sin[j] as f64)
            })
            .collect()
    }
}

impl Default for SamplePattern {
    /// The shipped pattern: 24 inner and 24 outer points per ball. Rings of
    /// 12 points 0.6 px inside and outside the edge make the fitness fall as
    /// soon as the model slides a fraction of a pixel off the ball; rings 2 px
    /// inside and outside steepen the slope around them; sparse rings at 0.4 ρ
    /// and 1.5 ρ give partial credit to poses up to about a ball radius off.
    /// Both regions are whole 8-point blocks for the AVX2 kernel.
    fn default() -> Self {
        let ring = |region, relative, pixels, points, phase| Ring {
            region,
            relative,
            pixels,
            points,
            phase,
        };
        use Region::{Inner, Outer};
        SamplePattern::new(&[
            ring(Inner, 0.4, 0.0, 4, 0.0),
            ring(Inner, 1.0, -2.0, 8, 0.5),
            ring(Inner, 1.0, -0.6, 12, 0.0),
            ring(Outer, 1.0, 0.6, 12, 0.5),
            ring(Outer, 1.0, 2.0, 8, 0.0),
            ring(Outer, 1.5, 0.0, 4, 0.5),
        ])
        .expect("the shipped pattern is balanced")
    }
}

/// The image of a ball: the ellipse a sphere projects to, as its centre and the
/// 2×2 matrix taking the unit circle onto it, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Silhouette {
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
struct CameraModel {
    /// Σ_H → optical rotation, row-major, and translation (mm).
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    skew: f32,
    /// √(fx fy), to turn the normalised minor semi-axis into pixels.
    f_mean: f32,
    width: u32,
    height: u32,
}

#[derive(Debug, Clone, Copy)]
struct BallModel {
    center: [f64; 3],
    radius: f64,
    bit: u32,
}

/// Everything about Eq. (1) that stays fixed from frame to frame: the rig's
/// ideal cameras, the marker's balls and the sample pattern.
#[derive(Debug, Clone)]
pub struct FitnessModel {
    cameras: [CameraModel; 2],
    balls: Vec<BallModel>,
    pattern: SamplePattern,
    points_per_image: f64,
    /// Whether this CPU runs the AVX2 build of the hot path.
    avx2: bool,
    /// Whether, besides, the pattern suits the AVX2 gather kernel.
    avx2_pattern: bool,
}

impl FitnessModel {
    /// The model for a rig (its undistorted cameras; see [`crate::vision`]),
    /// a marker and a sample pattern.
    pub fn new(rig: &StereoRig, marker: &MarkerModel, pattern: SamplePattern) -> Self {
        let camera = |side| {
            let cam = rig.camera(side);
            let k = cam.intrinsics();
            let pose = rig.camera_from_vehicle(side);
            let m = pose.rotation_matrix();
            let t = pose.translation_mm();
            CameraModel {
                rotation: [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)])),
                translation: [t.x, t.y, t.z],
                fx: k.fx as f32,
                fy: k.fy as f32,
                cx: k.cx as f32,
                cy: k.cy as f32,
                skew: k.skew as f32,
                f_mean: (k.fx * k.fy).sqrt() as f32,
                width: cam.width(),
                height: cam.height(),
            }
        };
        let balls: Vec<BallModel> = marker
            .balls()
            .iter()
            .enumerate()
            .map(|(i, b)| BallModel {
                center: b.center.to_array(),
                radius: b.radius_mm(),
                bit: i as u32,
            })
            .collect();
        let points_per_image = (balls.len() * pattern.points_per_ball()) as f64;
        let pattern_blocks_of_8 =
            pattern.inner.is_multiple_of(8) && pattern.points_per_ball().is_multiple_of(8);
        FitnessModel {
            cameras: [camera(Side::Left), camera(Side::Right)],
            balls,
            pattern,
            points_per_image,
            avx2_pattern: cpu_has_avx2_fma() && pattern_blocks_of_8,
            avx2: cpu_has_avx2_fma(),
        }
    }

    /// The fitness `F(φ)` of Eq. (1) on `frame`, in [−1, 1]; −1 (the lowest)
    /// for a gene whose ε is not the vector part of a unit quaternion.
    pub fn evaluate(&self, frame: &StereoFrame, phi: &PoseParams) -> f64 {
        let [fl, fr] = self.evaluate_per_camera(frame, phi);
        (fl + fr) / 2.0
    }

    /// `[F_L, F_R]`, each in [−1, 1].
    pub fn evaluate_per_camera(&self, frame: &StereoFrame, phi: &PoseParams) -> [f64; 2] {
        self.evaluate_per_camera_dilated(frame, phi, 0.0)
    }

    /// Eq. (1) at a coarser scale: on maps dilated by a square of half-width
    /// `dilation_px` (see [`HueClassMap::dilated`]), with each ball's rings
    /// grown to the dilated blob. At 0 it is [`FitnessModel::evaluate`].
    pub fn evaluate_dilated(&self, frame: &StereoFrame, phi: &PoseParams, dilation_px: f32) -> f64 {
        let [fl, fr] = self.evaluate_per_camera_dilated(frame, phi, dilation_px);
        (fl + fr) / 2.0
    }

    fn evaluate_per_camera_dilated(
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
        let Some(r) = phi.rotation_rows() else {
            return [-1.0, -1.0];
        };
        let t = phi.position_mm;
        let maps = [&frame.left, &frame.right];
        let mut out = [0.0; 2];
        for ((cam, map), f) in self.cameras.iter().zip(maps).zip(&mut out) {
            // The candidate pose of Σ_M in this camera's optical frame.
            let rc = mat_mul(&cam.rotation, &r);
            let tc = add(&mat_vec(&cam.rotation, &t), &cam.translation);
            let mut score = 0i32;
            for ball in &self.balls {
                let p = add(&mat_vec(&rc, &ball.center), &tc);
                score += self.score_ball(cam, map, ball, p, dilation_px);
            }
            *f = score as f64 / self.points_per_image;
        }
        out
    }

    /// Σ p over one ball's points in one image.
    #[inline(always)]
    fn score_ball(
        &self,
        cam: &CameraModel,
        map: &HueClassMap,
        ball: &BallModel,
        p: [f64; 3],
        dilation_px: f32,
    ) -> i32 {
        let pattern = &self.pattern;
        let n = pattern.points_per_ball();
        let n_in = pattern.inner as i32;
        let n_out = n as i32 - n_in;
        // A ball with no point on the image matches nowhere: −n_in + n_out.
        let off_image = n_out - n_in;
        let Some(s) = silhouette(cam, p, ball.radius) else {
            return off_image;
        };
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
            return off_image;
        }
        let (hits_in, hits_out) = if inside {
            self.hits::<false>(map, &s, inv_rho, grow, ball.bit)
        } else {
            self.hits::<true>(map, &s, inv_rho, grow, ball.bit)
        };
        (2 * hits_in as i32 - n_in) + (n_out - 2 * hits_out as i32)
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

/// The exact image of a sphere (centre `p` in the optical frame, radius `r`):
/// an ellipse elongated along the radial direction from the principal point.
/// With `t = tan θ` (θ the centre's angle off the optical axis) and
/// `q = tan α` (α the sphere's angular radius), the semi-axes in normalised
/// coordinates are `q (1 + t²) / (1 − t² q²)` (radial) and
/// `q √(1 + t²) / √(1 − t² q²)` (tangential), centred at `(x, y)/z · (1 + q²)/(1 − t² q²)`.
// The negated comparisons are deliberate: NaN coordinates must give `None`.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
fn silhouette(cam: &CameraModel, p: [f64; 3], r: f64) -> Option<Silhouette> {
    // Single precision is ample here (1e-4 px at 1000 px) and halves the
    // cost of the divisions and square roots on the hot path.
    let (x, y, z) = (p[0] as f32, p[1] as f32, p[2] as f32);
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

fn cpu_has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[inline(always)]
fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

#[inline(always)]
fn mat_vec(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    let row = |r: &[f64; 3]| r[0] * v[0] + r[1] * v[1] + r[2] * v[2];
    [row(&a[0]), row(&a[1]), row(&a[2])]
}

#[inline(always)]
fn add(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The fitness of one frame, as an [`Objective`] for a solver: Eq. (1), or
/// Eq. (1) at a coarser scale on maps dilated by `dilation_px`.
#[derive(Debug, Clone, Copy)]
pub struct FrameFitness<'a> {
    model: &'a FitnessModel,
    frame: &'a StereoFrame,
    dilation_px: f32,
}

impl<'a> FrameFitness<'a> {
    /// The objective "Eq. (1) on `frame`".
    pub fn new(model: &'a FitnessModel, frame: &'a StereoFrame) -> Self {
        FrameFitness {
            model,
            frame,
            dilation_px: 0.0,
        }
    }

    /// The objective "Eq. (1) at the scale of `frame`, which is a frame
    /// dilated by `dilation_px`" (see [`FitnessModel::evaluate_dilated`]).
    pub fn dilated(model: &'a FitnessModel, frame: &'a StereoFrame, dilation_px: u32) -> Self {
        FrameFitness {
            model,
            frame,
            dilation_px: dilation_px as f32,
        }
    }
}

impl Objective for FrameFitness<'_> {
    fn fitness(&self, phi: &PoseParams) -> f64 {
        self.model
            .evaluate_dilated(self.frame, phi, self.dilation_px)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{MarkerPose, rotation_from_rpy_deg};
    use nalgebra::Vector3;

    fn paper_model() -> FitnessModel {
        FitnessModel::new(
            &StereoRig::paper(),
            &MarkerModel::default(),
            SamplePattern::default(),
        )
    }

    /// Paints each ball's exact silhouette into the maps, as a perfect camera would.
    fn painted_frame(model: &FitnessModel, pose: &MarkerPose) -> StereoFrame {
        let rig = StereoRig::paper();
        let mut frame = StereoFrame::for_rig(&rig);
        for side in Side::BOTH {
            let cam = rig.camera(side);
            let to_cam = rig.camera_from_vehicle(side) * *pose;
            let mut map = HueClassMap::new(cam.width(), cam.height());
            let mut data = map.data().to_vec();
            for (i, ball) in MarkerModel::default().balls().iter().enumerate() {
                let c = to_cam.apply(&ball.center);
                for v in 0..cam.height() {
                    for u in 0..cam.width() {
                        let ray = cam
                            .ray(crate::camera::Pixel {
                                u: u as f64,
                                v: v as f64,
                            })
                            .unwrap();
                        // Distance from the sphere centre to the ray through the pixel centre.
                        let along = ray.dot(&c.mm().coords);
                        let miss = (c.mm().coords - ray * along).norm();
                        if along > 0.0 && miss <= ball.radius_mm() {
                            data[(v * cam.width() + u) as usize] |= 1 << i;
                        }
                    }
                }
            }
            map = HueClassMap::from_data(cam.width(), cam.height(), data).unwrap();
            match side {
                Side::Left => frame.left = map,
                Side::Right => frame.right = map,
            }
            let _ = model;
        }
        frame
    }

    #[test]
    fn silhouette_matches_brute_force_tangent_rays() {
        let model = paper_model();
        let cam = &model.cameras[0];
        // A ball well off-axis, where the ellipse is visibly elongated.
        let p = [180.0, -120.0, 380.0];
        let s = silhouette(cam, p, 20.0).unwrap();
        // Rays tangent to the sphere: directions at angle α from the centre direction.
        let c = Vector3::new(p[0], p[1], p[2]);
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

    #[test]
    fn fitness_is_one_at_the_true_pose_and_zero_on_a_blank_frame() {
        let model = paper_model();
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 20.0, -30.0),
            rotation_from_rpy_deg(4.0, -6.0, 15.0),
        );
        let frame = painted_frame(&model, &pose);
        let phi = PoseParams::from_pose(&pose);
        let f = model.evaluate(&frame, &phi);
        assert!(f > 0.97, "F at the true pose = {f}");
        let blank = StereoFrame::for_rig(&StereoRig::paper());
        assert_eq!(model.evaluate(&blank, &phi), 0.0);
        // A pose 5 mm off in depth scores clearly less: no plateau at the top.
        let mut off = phi;
        off.position_mm[0] += 5.0;
        let g = model.evaluate(&frame, &off);
        assert!(g < f - 0.05, "F 5 mm off = {g}, at truth {f}");
    }

    #[test]
    fn simd_and_scalar_kernels_agree() {
        let model = paper_model();
        let pose = MarkerPose::from_parts(
            Vector3::new(450.0, 60.0, 40.0),
            rotation_from_rpy_deg(4.0, -6.0, 15.0),
        );
        let frame = painted_frame(&model, &pose);
        let mut scalar = model.clone();
        scalar.avx2 = false;
        scalar.avx2_pattern = false;
        let space = crate::ga::SearchSpace::default();
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 52) as u16
        };
        let truth = PoseParams::from_pose(&pose);
        for k in 0..2000 {
            let phi = if k % 2 == 0 {
                // Near the truth: whole patterns on the image, and some across its border.
                let mut p = truth;
                p.position_mm[1] += next() as f64 / 4095.0 * 400.0 - 200.0;
                p.position_mm[2] += next() as f64 / 4095.0 * 300.0 - 150.0;
                p
            } else {
                space.decode(
                    crate::ga::Chromosome::from_genes(std::array::from_fn(|_| next())),
                    crate::ga::GeneCoding::Gray,
                )
            };
            assert_eq!(
                model.evaluate(&frame, &phi),
                scalar.evaluate(&frame, &phi),
                "{phi:?}"
            );
        }
    }

    #[test]
    fn invalid_genes_get_the_lowest_fitness() {
        let model = paper_model();
        let frame = StereoFrame::for_rig(&StereoRig::paper());
        let phi = PoseParams {
            position_mm: [600.0, 0.0, 0.0],
            epsilon: [0.9, 0.9, 0.0],
        };
        assert_eq!(model.evaluate(&frame, &phi), -1.0);
    }

    #[test]
    fn balls_off_the_image_or_behind_count_as_no_match() {
        let model = paper_model();
        let mut frame = StereoFrame::for_rig(&StereoRig::paper());
        // Every pixel matches every ball: a ball on the image scores +1 inside
        // and −1 outside (0 in all), a ball off it scores 0 too.
        frame.left = HueClassMap::from_data(640, 480, vec![0xff; 640 * 480]).unwrap();
        frame.right = frame.left.clone();
        let far_left = PoseParams {
            position_mm: [300.0, -2000.0, 0.0],
            epsilon: [0.0; 3],
        };
        assert_eq!(model.evaluate(&frame, &far_left), 0.0);
        let behind = PoseParams {
            position_mm: [-500.0, 0.0, 0.0],
            epsilon: [0.0; 3],
        };
        assert_eq!(model.evaluate(&frame, &behind), 0.0);
    }

    #[test]
    fn pattern_must_balance_inner_and_outer_points() {
        let ring = |region, points| Ring {
            region,
            relative: 0.5,
            pixels: 0.0,
            points,
            phase: 0.0,
        };
        assert!(SamplePattern::new(&[ring(Region::Inner, 8), ring(Region::Outer, 6)]).is_err());
        assert!(SamplePattern::new(&[ring(Region::Inner, 8), ring(Region::Outer, 8)]).is_ok());
        assert_eq!(SamplePattern::default().points_per_ball(), 48);
    }
}
