//! Pose hypotheses from colour blobs, to seed RM-GA when it has no fix.
//!
//! Eq. (1) rewards a model ball only where it overlaps its image, so its basin
//! is at most about two ball radii wide in each image, a small target in the
//! search space of Table 2; from a random population RM-GA needs hundreds of
//! generations to find it (see the README's measurements). seadock therefore
//! proposes one candidate per frame while the search has no good fix: the
//! largest blob of each ball's hue in each image is triangulated from its
//! centroid, and the marker model is aligned to the triangulated centres
//! (Kabsch). The candidate enters the population like any chromosome; the GA
//! keeps it only if Eq. (1) scores it best, and refines it from there.

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};

use crate::camera::{Pixel, Side, StereoRig};
use crate::geometry::{Marker, MarkerPose, Point, Transform, Vehicle};
use crate::marker::MarkerModel;
use crate::vision::{HueClassMap, StereoFrame};

/// Blobs smaller than this many pixels are taken for noise.
const MIN_BLOB_PX: usize = 6;
/// Rays farther apart than this at their closest do not meet at one ball.
const MAX_RAY_GAP_MM: f64 = 12.0;
/// A hypothesis whose worst ball lies farther than this from its triangulated
/// centre does not fit the marker's shape.
const MAX_FIT_RESIDUAL_MM: f64 = 15.0;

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
    /// Per pixel, the search that last visited it: a new search needs no
    /// clearing, only a new stamp.
    visited: Vec<u32>,
    stamp: u32,
    stack: Vec<u32>,
}

impl Seeder {
    /// A seeder for a rig (its ideal cameras) and marker.
    pub fn new(rig: &StereoRig, marker: &MarkerModel) -> Self {
        Seeder {
            rig: rig.clone(),
            model_points: marker.balls().iter().map(|b| b.center).collect(),
            visited: Vec::new(),
            stamp: 0,
            stack: Vec::new(),
        }
    }

    /// The largest 8-connected blob of ball `bit` in `map`, if any is big
    /// enough to be a ball.
    pub fn largest_blob(&mut self, map: &HueClassMap, bit: u32) -> Option<Blob> {
        let (w, h) = (map.width() as usize, map.height() as usize);
        let data = map.data();
        if self.visited.len() != data.len() || self.stamp == u32::MAX {
            self.visited.clear();
            self.visited.resize(data.len(), 0);
            self.stamp = 0;
        }
        self.stamp += 1;
        let stamp = self.stamp;
        let mut best: Option<Blob> = None;
        for start in 0..data.len() {
            if data[start] >> bit & 1 == 0 || self.visited[start] == stamp {
                continue;
            }
            self.visited[start] = stamp;
            self.stack.clear();
            self.stack.push(start as u32);
            let (mut area, mut su, mut sv) = (0usize, 0.0f64, 0.0f64);
            while let Some(i) = self.stack.pop() {
                let i = i as usize;
                let (x, y) = (i % w, i / w);
                area += 1;
                su += x as f64;
                sv += y as f64;
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let j = ny as usize * w + nx as usize;
                        if data[j] >> bit & 1 == 1 && self.visited[j] != stamp {
                            self.visited[j] = stamp;
                            self.stack.push(j as u32);
                        }
                    }
                }
            }
            if area >= MIN_BLOB_PX && best.is_none_or(|b| area > b.area) {
                best = Some(Blob {
                    u: su / area as f64,
                    v: sv / area as f64,
                    area,
                });
            }
        }
        best
    }

    /// The marker pose that best explains the largest blob of every ball in
    /// both images, or `None` when a ball is missing from an image or the
    /// blobs do not fit the marker's shape.
    pub fn hypothesis(&mut self, frame: &StereoFrame) -> Option<MarkerPose> {
        let n = self.model_points.len();
        if n < 3 {
            return None;
        }
        let mut measured = Vec::with_capacity(n);
        for bit in 0..n as u32 {
            let left = self.largest_blob(&frame.left, bit)?;
            let right = self.largest_blob(&frame.right, bit)?;
            measured.push(self.triangulate(left, right)?);
        }
        let pose = kabsch(&self.model_points, &measured)?;
        let worst = self
            .model_points
            .iter()
            .zip(&measured)
            .map(|(m, p)| pose.apply(m).distance(p))
            .fold(0.0, f64::max);
        (worst <= MAX_FIT_RESIDUAL_MM).then_some(pose)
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
