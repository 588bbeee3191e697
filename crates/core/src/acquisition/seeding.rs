//! Pose hypotheses from colour blobs, to seed RM-GA when it has no fix.
//!
//! Eq. (1) rewards a model ball only where it overlaps its image, so its basin
//! is at most about two ball radii wide in each image, a small target in the
//! search space of Table 2; from a random population RM-GA needs hundreds of
//! generations to find it (see the README's measurements). seadock therefore
//! proposes candidates every frame: the blobs of each ball's hue in each
//! image are paired across the cameras where their rays meet (the epipolar
//! constraint) at a depth that fits their size, the pairs are triangulated,
//! and the combinations of one pair per ball whose centres fit the marker's
//! shape best are aligned to the model (Kabsch). A ball's blob is found two
//! ways: as a connected component (its centroid), and as the largest disc
//! inside its class ([`DiscFinder`]), which stays on the ball when the ball
//! touches something of its colour (green growth, a float behind it) and
//! the component's centroid does not. Blobs are ranked by how much they look
//! like a ball's image (filled inside, clear of their class around), not by
//! size: growth, hoses and floats of a ball's colour make larger ones.
//! While the marker is acquired, two balls that fit the marker's distance
//! are completed too: a third ball hidden, or lost in something of its
//! colour, leaves the marker on a circle round their axis, sampled in steps. The estimator scores the whole
//! pool by Eq. (1) and seeds the best few into the population, where the GA
//! keeps what Eq. (1) scores best and refines it from there.

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};

use crate::camera::{Pixel, Side, StereoRig};
use crate::geometry::{Marker, MarkerPose, Point, Transform, Vehicle};
use crate::marker::MarkerModel;
use crate::vision::{DiscFinder, HueClassMap, Labeller, StereoFrame};

/// Blobs smaller than this many pixels are taken for noise.
const MIN_BLOB_PX: usize = 6;
/// Rays farther apart than this at their closest do not meet at one ball.
const MAX_RAY_GAP_MM: f64 = 12.0;
/// A hypothesis whose worst ball lies farther than this from its triangulated
/// centre does not fit the marker's shape.
const MAX_FIT_RESIDUAL_MM: f64 = 15.0;
/// The blobs of one colour considered in each image, largest first.
const BLOBS_PER_IMAGE: usize = 12;
/// The discs of one colour considered in each image, largest first.
const DISCS_PER_IMAGE: usize = 30;
/// The detections of one colour kept per image, the most ball-like first.
const DETECTIONS_PER_IMAGE: usize = 12;
/// The smallest disc radius, pixels, that can be a ball rather than noise.
const MIN_DISC_RADIUS_PX: f64 = 2.0;
/// The left/right pairs of one ball considered, those whose sizes fit
/// their depth best first.
const PAIRS_PER_BALL: usize = 16;
/// Two pairs of one ball triangulated closer than this are one candidate.
const SAME_CANDIDATE_MM: f64 = 4.0;
/// The hypotheses a frame seeds into the search, best by Eq. (1) first.
pub const HYPOTHESES: usize = 4;
/// The combinations of all three balls that Eq. (1) chooses the
/// [`HYPOTHESES`] from, with the completions of two ([`Seeder::ranked`]).
pub const HYPOTHESIS_POOL: usize = 32;
/// The two-ball matches completed to poses while the marker is acquired.
const COMPLETION_PAIRS: usize = 24;
/// The turns about two balls' axis tried per two-ball match: 15° apart,
/// within the basin of Eq. (1) for the third ball at its distance.
const COMPLETION_STEPS: usize = 24;
/// Two hypotheses whose balls all lie closer than this are one.
const SAME_HYPOTHESIS_MM: f64 = 6.0;
/// A blob's area against the disc a ball at the triangulated depth images
/// to: below the first a speck of noise, above the second a flood. Loose, so
/// that a ball cut by an occluder or shaded to half its disc still counts.
const AREA_RATIO: (f64, f64) = (0.1, 4.0);

/// A connected region of pixels of one ball's hue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Centroid, pixel column.
    pub u: f64,
    /// Centroid, pixel row.
    pub v: f64,
    /// Area, pixels.
    pub area: usize,
}

/// Proposes marker poses from the blobs of a stereo frame.
#[derive(Debug, Clone)]
pub struct Seeder {
    rig: StereoRig,
    model_points: Vec<Point<Marker>>,
    radii_mm: Vec<f64>,
    labels: Labeller,
    discs: DiscFinder,
}

impl Seeder {
    /// A seeder for a rig (its ideal cameras) and marker.
    pub fn new(rig: &StereoRig, marker: &MarkerModel) -> Self {
        Seeder {
            rig: rig.clone(),
            model_points: marker.balls().iter().map(|b| b.center).collect(),
            radii_mm: marker.balls().iter().map(|b| b.radius_mm()).collect(),
            labels: Labeller::default(),
            discs: DiscFinder::default(),
        }
    }

    /// The `most` largest 8-connected blobs of ball `bit` in `map` that are
    /// big enough to be a ball, largest first (equal areas in scan order).
    pub fn blobs(&mut self, map: &HueClassMap, bit: u32, most: usize) -> Vec<Blob> {
        let w = map.width() as usize;
        let mut found: Vec<Blob> = Vec::new();
        self.labels.for_each(map, bit, MIN_BLOB_PX, |pixels| {
            let (mut su, mut sv) = (0.0f64, 0.0f64);
            for &i in pixels {
                su += (i as usize % w) as f64;
                sv += (i as usize / w) as f64;
            }
            let area = pixels.len();
            found.push(Blob {
                u: su / area as f64,
                v: sv / area as f64,
                area,
            });
        });
        // Stable: equal areas keep their scan order.
        found.sort_by_key(|b| std::cmp::Reverse(b.area));
        found.truncate(most);
        found
    }

    /// The blobs of ball `bit` in `map` from both detectors, the most
    /// ball-like first ([`ball_likeness`]): the largest components
    /// (centroid, area) and the largest inscribed discs (centre, the disc's
    /// area).
    fn detections(&mut self, map: &HueClassMap, bit: u32) -> Vec<(Blob, f64)> {
        let mut blobs = self.blobs(map, bit, BLOBS_PER_IMAGE);
        let components = blobs.len();
        for d in self
            .discs
            .largest(map, bit, MIN_DISC_RADIUS_PX, DISCS_PER_IMAGE)
        {
            // A disc at a component's centroid is that component, a ball
            // on its own: its centroid, which shading does not bias toward
            // the lit side as much, stands for it.
            let alone = blobs[..components]
                .iter()
                .any(|b| (b.u - d.u).hypot(b.v - d.v) < 0.5 * d.radius_px);
            if !alone {
                blobs.push(Blob {
                    u: d.u,
                    v: d.v,
                    area: (std::f64::consts::PI * d.radius_px * d.radius_px).round() as usize,
                });
            }
        }
        let mut scored: Vec<(Blob, f64)> = blobs
            .into_iter()
            .map(|b| (b, ball_likeness(map, bit, &b)))
            .collect();
        // Stable: equal scores keep the detectors' order.
        scored.sort_by(|a, b| b.1.total_cmp(&a.1));
        scored.truncate(DETECTIONS_PER_IMAGE);
        scored
    }

    /// Each ball's candidate centres: its blobs paired across the cameras
    /// where the rays meet at a depth that fits the blobs' sizes, the pairs
    /// whose sizes fit best first (not the largest: growth of a ball's
    /// colour makes larger blobs than the ball), pairs that meet at one
    /// point counted once.
    fn candidates(&mut self, frame: &StereoFrame, bit: u32) -> Vec<Point<Vehicle>> {
        let left = self.detections(&frame.left, bit);
        let right = self.detections(&frame.right, bit);
        let mut pairs: Vec<(f64, Point<Vehicle>)> = Vec::new();
        for (l, like_l) in &left {
            for (r, like_r) in &right {
                if let Some(p) = self.triangulate(*l, *r)
                    && let Some(misfit_l) = self.size_misfit(bit as usize, &p, l.area)
                    && let Some(misfit_r) = self.size_misfit(bit as usize, &p, r.area)
                {
                    // Both in log units: a pair of discs that fit their
                    // depth, each clear of its class around it, first.
                    let unlike = -(like_l * like_r).max(1e-6).ln();
                    pairs.push((misfit_l + misfit_r + unlike, p));
                }
            }
        }
        // Stable: equal misfits keep the detectors' order.
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut points: Vec<Point<Vehicle>> = Vec::new();
        for (_, p) in pairs {
            if points.len() == PAIRS_PER_BALL {
                break;
            }
            if points.iter().all(|q| q.distance(&p) > SAME_CANDIDATE_MM) {
                points.push(p);
            }
        }
        points
    }

    /// How far a blob of `area` pixels is from the size ball `ball` images
    /// to at the point `p` (by the left camera, the one with the reference
    /// depth), as |ln(area / disc)|; `None` outside [`AREA_RATIO`].
    fn size_misfit(&self, ball: usize, p: &Point<Vehicle>, area: usize) -> Option<f64> {
        let depth = self.rig.left_from_vehicle().apply(p).mm().z;
        let k = self.rig.camera(Side::Left).intrinsics();
        let rho = (k.fx * k.fy).sqrt() * self.radii_mm[ball] / depth;
        let ratio = area as f64 / (std::f64::consts::PI * rho * rho);
        (depth > 0.0 && (AREA_RATIO.0..=AREA_RATIO.1).contains(&ratio)).then(|| ratio.ln().abs())
    }

    /// The marker pose that best explains the blobs of every ball in both
    /// images: of the combinations of one candidate centre per ball whose
    /// distances match the marker's, the one the model fits best. `None` when
    /// a ball has no candidate or no combination fits the marker's shape.
    pub fn hypothesis(&mut self, frame: &StereoFrame) -> Option<MarkerPose> {
        self.hypotheses(frame, 1).into_iter().next()
    }

    /// Up to `most` distinct marker poses that explain the blobs of all
    /// three balls, best fit to the marker's shape first.
    pub fn hypotheses(&mut self, frame: &StereoFrame, most: usize) -> Vec<MarkerPose> {
        let candidates = self.all_candidates(frame);
        let fits = self.fits(&candidates);
        self.distinct(fits, most)
    }

    /// Up to `most` distinct marker poses, best by `score` (Eq. (1), for the
    /// estimator) first, from the combinations of all three balls (up to
    /// [`HYPOTHESIS_POOL`], best fit first) and, with `complete`, the
    /// completions of two (`Seeder::completions`, a few hundred poses):
    /// where clutter of a ball's colour makes more than one combination fit,
    /// or hides a ball, the image decides, not the shape alone.
    pub fn ranked(
        &mut self,
        frame: &StereoFrame,
        most: usize,
        complete: bool,
        mut score: impl FnMut(&MarkerPose) -> f64,
    ) -> Vec<MarkerPose> {
        let candidates = self.all_candidates(frame);
        let completions = if complete {
            self.completions(&candidates)
        } else {
            Vec::new()
        };
        let mut pool: Vec<(f64, MarkerPose)> = self
            .fits(&candidates)
            .into_iter()
            .take(HYPOTHESIS_POOL)
            .chain(completions)
            .map(|pose| (score(&pose), pose))
            .collect();
        // Stable: equal scores keep the pool's order.
        pool.sort_by(|a, b| b.0.total_cmp(&a.0));
        self.distinct(pool.into_iter().map(|(_, pose)| pose), most)
    }

    /// Every ball's candidate centres (nothing for a marker of fewer than
    /// three balls).
    fn all_candidates(&mut self, frame: &StereoFrame) -> Vec<Vec<Point<Vehicle>>> {
        let n = self.model_points.len();
        if n < 3 {
            return Vec::new();
        }
        (0..n as u32)
            .map(|bit| self.candidates(frame, bit))
            .collect()
    }

    /// The combinations of one candidate per ball that fit the marker's
    /// shape, best fit first.
    fn fits(&self, candidates: &[Vec<Point<Vehicle>>]) -> Vec<MarkerPose> {
        let mut fits: Vec<(f64, MarkerPose)> = Vec::new();
        if !candidates.is_empty() && candidates.iter().all(|c| !c.is_empty()) {
            let mut chosen = Vec::with_capacity(candidates.len());
            self.combine(candidates, &mut chosen, &mut fits);
        }
        // Stable: equal fits keep the order of the more ball-like blobs.
        fits.sort_by(|a, b| a.0.total_cmp(&b.0));
        fits.into_iter().map(|(_, pose)| pose).collect()
    }

    /// The first `most` of `poses` that are distinct: a pose is dropped
    /// when a kept one has every ball within [`SAME_HYPOTHESIS_MM`] of its.
    fn distinct(
        &self,
        poses: impl IntoIterator<Item = MarkerPose>,
        most: usize,
    ) -> Vec<MarkerPose> {
        let mut kept: Vec<MarkerPose> = Vec::new();
        for pose in poses {
            if kept.len() == most {
                break;
            }
            let distinct = kept.iter().all(|k| {
                self.model_points
                    .iter()
                    .any(|m| k.apply(m).distance(&pose.apply(m)) > SAME_HYPOTHESIS_MM)
            });
            if distinct {
                kept.push(pose);
            }
        }
        kept
    }

    /// Poses from two balls' candidates whose distance matches the model's,
    /// best match first, each turned about the two balls' axis in
    /// [`COMPLETION_STEPS`] steps: a ball hidden or lost in a flood of its
    /// colour leaves the marker on a circle round the other two's axis.
    fn completions(&self, candidates: &[Vec<Point<Vehicle>>]) -> Vec<MarkerPose> {
        // (misfit, ball i, ball j, i's centre, j's centre)
        type Match = (f64, usize, usize, Point<Vehicle>, Point<Vehicle>);
        let mut pairs: Vec<Match> = Vec::new();
        for i in 0..candidates.len() {
            for j in i + 1..candidates.len() {
                let model = self.model_points[i].distance(&self.model_points[j]);
                for p in &candidates[i] {
                    for q in &candidates[j] {
                        let misfit = (p.distance(q) - model).abs();
                        if misfit <= MAX_FIT_RESIDUAL_MM {
                            pairs.push((misfit, i, j, *p, *q));
                        }
                    }
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        pairs.truncate(COMPLETION_PAIRS);
        let mut poses = Vec::with_capacity(pairs.len() * COMPLETION_STEPS);
        for (_, i, j, p, q) in pairs {
            let (mi, mj) = (self.model_points[i].mm(), self.model_points[j].mm());
            let measured = q.mm() - p.mm();
            let Some(align) = UnitQuaternion::rotation_between(&(mj - mi), &measured) else {
                continue;
            };
            let axis = nalgebra::Unit::new_normalize(measured);
            let (model_mid, measured_mid) = (
                Point3::from((mi.coords + mj.coords) / 2.0),
                Point3::from((p.mm().coords + q.mm().coords) / 2.0),
            );
            for step in 0..COMPLETION_STEPS {
                let angle = std::f64::consts::TAU * step as f64 / COMPLETION_STEPS as f64;
                let rotation = UnitQuaternion::from_axis_angle(&axis, angle) * align;
                let translation = measured_mid.coords - rotation * model_mid.coords;
                poses.push(Transform::from_parts(translation, rotation));
            }
        }
        poses
    }

    /// Extends `chosen` by a candidate of the next ball whose distances to
    /// the chosen ones match the model's, and at full length adds the
    /// combination to `fits` with its worst residual if the model fits it.
    fn combine(
        &self,
        candidates: &[Vec<Point<Vehicle>>],
        chosen: &mut Vec<Point<Vehicle>>,
        fits: &mut Vec<(f64, MarkerPose)>,
    ) {
        let k = chosen.len();
        if k == candidates.len() {
            if let Some(pose) = kabsch(&self.model_points, chosen) {
                let worst = self
                    .model_points
                    .iter()
                    .zip(chosen.iter())
                    .map(|(m, p)| pose.apply(m).distance(p))
                    .fold(0.0, f64::max);
                if worst <= MAX_FIT_RESIDUAL_MM {
                    fits.push((worst, pose));
                }
            }
            return;
        }
        for p in &candidates[k] {
            let fits_shape = chosen.iter().enumerate().all(|(j, q)| {
                let model = self.model_points[k].distance(&self.model_points[j]);
                (p.distance(q) - model).abs() <= 2.0 * MAX_FIT_RESIDUAL_MM
            });
            if fits_shape {
                chosen.push(*p);
                self.combine(candidates, chosen, fits);
                chosen.pop();
            }
        }
    }

    /// The point of Σ_H nearest to both cameras' rays through the blob centroids.
    fn triangulate(&self, left: Blob, right: Blob) -> Option<Point<Vehicle>> {
        let ray = |side: Side, blob: Blob| {
            let cam = self.rig.camera(side);
            let (x, y) = cam.intrinsics().to_normalized(Pixel {
                u: blob.u,
                v: blob.v,
            });
            let to_vehicle = self.rig.camera_from_vehicle(side).inverse();
            let origin = to_vehicle.isometry() * Point3::origin();
            let direction = to_vehicle.isometry() * Vector3::new(x, y, 1.0).normalize();
            (origin, direction)
        };
        let (o1, d1) = ray(Side::Left, left);
        let (o2, d2) = ray(Side::Right, right);
        let w = o1 - o2;
        let (a, b, c, d, e) = (
            d1.dot(&d1),
            d1.dot(&d2),
            d2.dot(&d2),
            d1.dot(&w),
            d2.dot(&w),
        );
        let denom = a * c - b * b;
        if denom.abs() < 1e-12 {
            return None;
        }
        let s = (b * e - c * d) / denom;
        let t = (a * e - b * d) / denom;
        if s <= 0.0 || t <= 0.0 {
            return None;
        }
        let (p1, p2) = (o1 + d1 * s, o2 + d2 * t);
        ((p1 - p2).norm() <= MAX_RAY_GAP_MM)
            .then(|| Point::from_mm(Point3::from((p1.coords + p2.coords) / 2.0)))
    }
}

/// How much a detection looks like a ball's image, in (0, 1]: the share of
/// points inside its disc (radius from its area) that are of its class,
/// times the share of points on a ring round it (at [`RING_RADII`] radii)
/// that are not. A ball alone scores near 1; a ball touching growth of its
/// colour keeps most of its ring; a disc inside a flood of its class, or
/// the centroid of a ragged patch, scores low.
fn ball_likeness(map: &HueClassMap, bit: u32, blob: &Blob) -> f64 {
    let r = (blob.area as f64 / std::f64::consts::PI).sqrt();
    let of_class = |radius: f64, &(cos, sin): &(f64, f64)| {
        let (u, v) = (blob.u + radius * cos, blob.v + radius * sin);
        map.get(u.round() as i64, v.round() as i64) >> bit & 1 == 1
    };
    let inside = INNER.iter().filter(|d| of_class(0.6 * r, d)).count();
    let outside = RING
        .iter()
        .filter(|d| !of_class(RING_RADII * r + 1.0, d))
        .count();
    // Never 0, so that a ball half-hidden still ranks.
    ((inside as f64 + 0.5) / (INNER.len() as f64 + 0.5))
        * ((outside as f64 + 0.5) / (RING.len() as f64 + 0.5))
}

/// `N` directions `(cos, sin)` evenly round a circle, half a step off the
/// axes.
fn directions<const N: usize>() -> [(f64, f64); N] {
    std::array::from_fn(|k| {
        let a = std::f64::consts::TAU * (k as f64 + 0.5) / N as f64;
        (a.cos(), a.sin())
    })
}

/// [`ball_likeness`]'s directions inside a detection and on the ring round
/// it, made once: it reads dozens of detections per colour and image.
static INNER: std::sync::LazyLock<[(f64, f64); INNER_POINTS]> =
    std::sync::LazyLock::new(directions);
static RING: std::sync::LazyLock<[(f64, f64); RING_POINTS]> = std::sync::LazyLock::new(directions);

/// Points of [`ball_likeness`] inside a detection.
const INNER_POINTS: usize = 8;
/// Points of [`ball_likeness`] on the ring round it.
const RING_POINTS: usize = 16;
/// The ring's radius in the detection's radii (Eq. (1)'s outer samples lie
/// 1.5 radii out).
const RING_RADII: f64 = 1.5;

/// The pose of Σ_M in Σ_H that takes the `model` points (Σ_M) onto the
/// `measured` ones (Σ_H) in the least-squares sense (Kabsch's method,
/// reflection excluded).
pub fn kabsch(model: &[Point<Marker>], measured: &[Point<Vehicle>]) -> Option<MarkerPose> {
    let n = model.len() as f64;
    let mc = model
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.mm().coords)
        / n;
    let pc = measured
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.mm().coords)
        / n;
    let h = model
        .iter()
        .zip(measured)
        .fold(Matrix3::zeros(), |acc, (m, p)| {
            acc + (m.mm().coords - mc) * (p.mm().coords - pc).transpose()
        });
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = (v_t.transpose() * u.transpose()).determinant().signum();
    let r = v_t.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = UnitQuaternion::from_matrix(&r);
    Some(Transform::from_parts(pc - rotation * mc, rotation))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_from_rpy_deg;

    #[test]
    fn kabsch_recovers_a_rigid_motion() {
        let model = MarkerModel::default();
        let pts: Vec<_> = model.balls().iter().map(|b| b.center).collect();
        let truth = MarkerPose::from_parts(
            Vector3::new(500.0, 30.0, -20.0),
            rotation_from_rpy_deg(5.0, -7.0, 20.0),
        );
        let moved: Vec<_> = pts.iter().map(|p| truth.apply(p)).collect();
        let pose = kabsch(&pts, &moved).unwrap();
        assert!(pose.angle_to_deg(&truth) < 1e-6);
        assert!((pose.translation_mm() - truth.translation_mm()).norm() < 1e-6);
    }
}
