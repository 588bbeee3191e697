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
//! gathers eight sample points at a time (`kernel/avx2.rs`). A test checks
//! both builds against a plain computation of Eq. (1) without any of this.
//!
//! The stages, one module each: `pattern` ([`SamplePattern`], the rings of
//! sample points), `silhouette` (the ellipse a ball images to) and `kernel`
//! (the hot path that places the pattern on each silhouette and counts the
//! hits, with its AVX2 build). This module holds the model they share and
//! the [`Objective`] a solver sees.

mod kernel;
mod pattern;
mod silhouette;

pub use pattern::{Region, Ring, SamplePattern};

use nalgebra::Vector3;

use crate::camera::{Side, StereoRig};
use crate::geometry::PoseParams;
use crate::marker::MarkerModel;
use crate::optim::Objective;
use crate::vision::StereoFrame;
use silhouette::CameraModel;

#[derive(Debug, Clone, Copy)]
struct BallModel {
    /// The centre in Σ_M, millimetres.
    center: Vector3<f64>,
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
    ///
    /// ```
    /// use nalgebra::Vector3;
    /// use seadock_core::camera::{Pixel, Side, StereoRig};
    /// use seadock_core::fitness::{FitnessModel, SamplePattern};
    /// use seadock_core::geometry::{MarkerPose, PoseParams, rotation_from_rpy_deg};
    /// use seadock_core::marker::MarkerModel;
    /// use seadock_core::vision::{HueClassMap, StereoFrame};
    ///
    /// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    /// let model = FitnessModel::new(&rig, &marker, SamplePattern::default());
    /// let pose = MarkerPose::from_parts(
    ///     Vector3::new(600.0, 20.0, -30.0),
    ///     rotation_from_rpy_deg(4.0, -6.0, 15.0),
    /// );
    /// // What a perfect camera sees: each pixel whose ray meets a ball has its bit.
    /// let image = |side| {
    ///     let cam = rig.camera(side);
    ///     let centres = marker.centres_in(&(rig.camera_from_vehicle(side) * pose));
    ///     let mut data = Vec::new();
    ///     for v in 0..cam.height() {
    ///         for u in 0..cam.width() {
    ///             let ray = cam.ray(Pixel { u: u as f64, v: v as f64 }).unwrap();
    ///             let mut classes = 0u8;
    ///             for (bit, (c, ball)) in centres.iter().zip(marker.balls()).enumerate() {
    ///                 let c = c.mm().coords;
    ///                 let miss = (c - ray * ray.dot(&c)).norm();
    ///                 classes |= ((miss <= ball.radius_mm()) as u8) << bit;
    ///             }
    ///             data.push(classes);
    ///         }
    ///     }
    ///     HueClassMap::from_data(cam.width(), cam.height(), data).unwrap()
    /// };
    /// let frame = StereoFrame { left: image(Side::Left), right: image(Side::Right) };
    ///
    /// let truth = PoseParams::from_pose(&pose);
    /// assert!(model.evaluate(&frame, &truth) > 0.97);
    /// // 5 mm off in depth scores clearly less; a blank frame scores 0.
    /// let mut off = truth;
    /// off.position_mm[0] += 5.0;
    /// assert!(model.evaluate(&frame, &off) < 0.9);
    /// assert_eq!(model.evaluate(&StereoFrame::for_rig(&rig), &truth), 0.0);
    /// ```
    pub fn new(rig: &StereoRig, marker: &MarkerModel, pattern: SamplePattern) -> Self {
        let balls: Vec<BallModel> = marker
            .balls()
            .iter()
            .enumerate()
            .map(|(i, b)| BallModel {
                center: b.center.mm().coords,
                radius: b.radius_mm(),
                bit: i as u32,
            })
            .collect();
        let points_per_image = (balls.len() * pattern.points_per_ball()) as f64;
        let avx2 = crate::cpu::has_avx2_fma();
        let pattern_blocks_of_8 =
            pattern.inner.is_multiple_of(8) && pattern.points_per_ball().is_multiple_of(8);
        FitnessModel {
            cameras: [
                CameraModel::new(rig, Side::Left),
                CameraModel::new(rig, Side::Right),
            ],
            balls,
            pattern,
            points_per_image,
            avx2_pattern: avx2 && pattern_blocks_of_8,
            avx2,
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

    /// The balls (bit `i` for ball `i` of the marker) that fall on at least
    /// one image at `phi` but that no image shows there: their sample
    /// points sum to 0 or less, as Eq. (1) counts them, in every camera
    /// they fall on. A pose with such a ball places it on nothing; the
    /// other two leave the marker's rotation about their line free, so the
    /// images do not determine it.
    pub fn unseen_balls(&self, frame: &StereoFrame, phi: &PoseParams) -> u32 {
        let Some(r) = phi.rotation_matrix() else {
            return 0;
        };
        let t = Vector3::from(phi.position_mm);
        let (mut on_image, mut shown) = (0u32, 0u32);
        for (cam, map) in self.cameras.iter().zip([&frame.left, &frame.right]) {
            let (rc, tc) = (cam.rotation * r, cam.rotation * t + cam.translation);
            for (i, ball) in self.balls.iter().enumerate() {
                if let Some(score) = self.score_ball(cam, map, ball, rc * ball.center + tc, 0.0) {
                    on_image |= 1 << i;
                    shown |= u32::from(score > 0) << i;
                }
            }
        }
        on_image & !shown
    }

    /// Eq. (1) at a coarser scale: on maps dilated by a square of half-width
    /// `dilation_px` (see [`crate::vision::HueClassMap::dilated`]), with each ball's rings
    /// grown to the dilated blob. At 0 it is [`FitnessModel::evaluate`].
    pub fn evaluate_dilated(&self, frame: &StereoFrame, phi: &PoseParams, dilation_px: f32) -> f64 {
        let [fl, fr] = self.evaluate_per_camera_dilated(frame, phi, dilation_px);
        (fl + fr) / 2.0
    }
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
    use crate::vision::HueClassMap;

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
    fn a_ball_no_image_shows_is_unseen_and_balls_off_both_images_are_not() {
        let model = paper_model();
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 20.0, -30.0),
            rotation_from_rpy_deg(4.0, -6.0, 15.0),
        );
        let mut frame = painted_frame(&model, &pose);
        let phi = PoseParams::from_pose(&pose);
        assert_eq!(model.unseen_balls(&frame, &phi), 0);
        // The blue ball (bit 2) gone from the right image only: the left
        // one still shows it.
        let blue_gone = |map: &HueClassMap| {
            let data = map.data().iter().map(|&c| c & !0b100).collect();
            HueClassMap::from_data(map.width(), map.height(), data).unwrap()
        };
        frame.right = blue_gone(&frame.right);
        assert_eq!(model.unseen_balls(&frame, &phi), 0);
        frame.left = blue_gone(&frame.left);
        assert_eq!(model.unseen_balls(&frame, &phi), 0b100);
        // Far to the side, every ball off both images: nothing contradicts
        // the pose (there is nothing to see), and nothing is unseen.
        let mut aside = phi;
        aside.position_mm[1] += 2000.0;
        assert_eq!(model.unseen_balls(&frame, &aside), 0);
    }

    /// Eq. (1) written plainly from its definition, without the hot path's
    /// shortcuts (no bounding box, no unchecked reads, no sentinel, no SIMD):
    /// every sample point of every ball in both images, read with a bounds
    /// check, +1 for an inner point on the ball's hue or an outer point off
    /// it, −1 otherwise. The geometry (the pose in each camera, the
    /// silhouette, the ring radii) is computed as the definition says, in the
    /// same floating-point operations as the hot path, so that the two must
    /// agree exactly.
    fn reference_fitness(
        model: &FitnessModel,
        frame: &StereoFrame,
        phi: &PoseParams,
        dilation_px: f32,
    ) -> f64 {
        let Some(r) = phi.rotation_matrix() else {
            return -1.0;
        };
        let t = Vector3::from(phi.position_mm);
        let pattern = &model.pattern;
        let mut f = 0.0;
        for (cam, map) in model.cameras.iter().zip([&frame.left, &frame.right]) {
            let mut score = 0i32;
            for ball in &model.balls {
                let p = cam.rotation * r * ball.center + (cam.rotation * t + cam.translation);
                let s = silhouette::silhouette(cam, p, ball.radius);
                for j in 0..pattern.points_per_ball() {
                    let inner = j < pattern.inner;
                    let hit = s.is_some_and(|s| {
                        let inv_rho = 1.0 / s.rho_px;
                        let grow = if inner {
                            1.0 + dilation_px * inv_rho
                        } else {
                            1.0 + std::f32::consts::SQRT_2 * dilation_px * inv_rho
                        };
                        let radius =
                            (pattern.relative[j] * grow + pattern.pixels[j] * inv_rho).max(0.0);
                        let [m11, m12, m21, m22] = s.axes;
                        let (c, sn) = (pattern.cos[j], pattern.sin[j]);
                        // +0.5 and floor: the nearest pixel centre.
                        let u = (s.u + 0.5) + radius * (m11 * c + m12 * sn);
                        let v = (s.v + 0.5) + radius * (m21 * c + m22 * sn);
                        u.is_finite()
                            && v.is_finite()
                            && map.get(u.floor() as i64, v.floor() as i64) >> ball.bit & 1 == 1
                    });
                    score += if hit == inner { 1 } else { -1 };
                }
            }
            f += score as f64 / model.points_per_image / 2.0;
        }
        f
    }

    #[test]
    fn the_kernels_agree_with_a_plain_computation_of_eq1() {
        let model = paper_model();
        let pose = MarkerPose::from_parts(
            Vector3::new(450.0, 60.0, 40.0),
            rotation_from_rpy_deg(4.0, -6.0, 15.0),
        );
        let frame = painted_frame(&model, &pose);
        let coarse = frame.dilated(8);
        let mut scalar = model.clone();
        scalar.avx2 = false;
        scalar.avx2_pattern = false;
        let mut seed = 12345u64;
        let mut uniform = |lo: f64, hi: f64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (seed >> 11) as f64 / (1u64 << 53) as f64 * (hi - lo)
        };
        let truth = PoseParams::from_pose(&pose);
        let (mut partial, mut off_image) = (0, 0);
        for k in 0..3000 {
            let phi = if k % 3 == 0 {
                // Close to the truth: the model half on the balls.
                let mut p = truth;
                for (x, e) in p.position_mm.iter_mut().zip(&mut p.epsilon) {
                    *x += uniform(-30.0, 30.0);
                    *e += uniform(-0.05, 0.05);
                }
                p
            } else if k % 3 == 1 {
                // Near the truth: whole patterns on the image, and some across its border.
                let mut p = truth;
                p.position_mm[1] += uniform(-200.0, 200.0);
                p.position_mm[2] += uniform(-150.0, 150.0);
                p
            } else {
                // Anywhere in the paper's search space: mostly off the balls,
                // some off the image or behind the cameras.
                PoseParams {
                    position_mm: [
                        uniform(-100.0, 1000.0),
                        uniform(-400.0, 400.0),
                        uniform(-400.0, 400.0),
                    ],
                    epsilon: [uniform(-0.2, 0.2), uniform(-0.2, 0.2), uniform(-0.5, 0.5)],
                }
            };
            for (maps, d) in [(&frame, 0.0), (&coarse, 8.0)] {
                let want = reference_fitness(&model, maps, &phi, d);
                assert_eq!(
                    scalar.evaluate_dilated(maps, &phi, d),
                    want,
                    "scalar at {phi:?}, dilation {d}"
                );
                // On a CPU without AVX2 `model` is the scalar path again.
                assert_eq!(
                    model.evaluate_dilated(maps, &phi, d),
                    want,
                    "AVX2 at {phi:?}, dilation {d}"
                );
                partial += (want.abs() > 0.05 && want < 0.95) as u32;
                off_image += (want == 0.0) as u32;
            }
        }
        // The poses exercise both the marker's edges and the empty image.
        assert!(partial > 1000 && off_image > 1000, "{partial} {off_image}");
        assert!(reference_fitness(&model, &frame, &truth, 0.0) > 0.97);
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
}
