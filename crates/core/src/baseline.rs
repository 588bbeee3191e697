//! The classical baseline: the marker's pose from colour blobs, geometry and
//! one rigid fit, with no search. It is the method a user would try first,
//! and the yardstick RM-GA is compared with, so every stage is done as well
//! as classical stereo allows:
//!
//! 1. **Candidates per camera.** The hue-class maps of [`crate::vision`] (the
//!    colour decision is theirs, not this module's) are cut into 8-connected
//!    components per ball; each large enough, compact enough (fill ratio of
//!    its bounding box) and not too elongated is a [`BallCandidate`], several
//!    per colour, largest first.
//! 2. **Sub-pixel centre robust to shading.** A sphere's silhouette is the
//!    cone of rays tangent to it, whose axis is the ray through the centre.
//!    The blob's outer edge points (the first and last pixel of each row and
//!    column, moved half a pixel outwards; holes such as a specular highlight
//!    are never edges) become rays `d`, and the cone is fitted by linear least
//!    squares: `d · b = 1` gives the axis `b / |b|` and `cos α = 1 / |b|`.
//!    This is exact under perspective (no ellipse-centre bias off axis). Edge
//!    points *inside* the cone, where shading or an occluder cut the blob
//!    short of the silhouette, are rejected asymmetrically and the fit is
//!    repeated; points on the image border are never used.
//! 3. **Stereo pairs.** Every left candidate is paired with every right one
//!    of the same ball by the rig's cameras and extrinsics (rectified or not):
//!    the two axis rays must nearly meet (the epipolar error, as the rays'
//!    gap in pixels at that depth), and the ball's size must agree with the
//!    depth (a ball of radius r at distance D subtends sin α = r / D).
//!    Each pair is triangulated at the mid-point of the rays' closest approach.
//! 4. **Geometry.** The combination of one triangulated candidate per ball
//!    whose pairwise distances fit the marker's is found by a depth-first
//!    search pruned on each distance; the best few are aligned to the model
//!    (Kabsch, [`crate::acquisition::kabsch`]) and scored by Eq. (1) on the
//!    frame, and the highest fitness is the frame's pose. A distractor blob
//!    can win a colour's candidates but not the geometry.
//!
//! The pose is reported as an [`Estimate`] whose fitness is Eq. (1) at that
//! pose, so `detected` means what it means for RM-GA.

use std::time::Instant;

use image::RgbImage;
use nalgebra::{Matrix3, Point3, Vector3};

use crate::acquisition::kabsch;
use crate::camera::{Pixel, Side, StereoRig};
use crate::error::{ConfigError, Result};
use crate::estimator::{DETECTION_THRESHOLD, Estimate};
use crate::fitness::{FitnessModel, SamplePattern};
use crate::geometry::{Marker, MarkerPose, Point, PoseParams, Vehicle};
use crate::marker::MarkerModel;
use crate::optim::Stop;
use crate::refine::{FrameEvidence, RefineMethod, Refinement, RefinementPolicy, Refiner};
use crate::vision::{ColourModel, HueClassMap, Labeller, StereoFrame, Vision};

/// Settings of the baseline; [`BlobConfig::default`] is what `--method blob`
/// runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BlobConfig {
    /// Detection threshold on Eq. (1) at the reported pose.
    pub threshold: f64,
    /// How pixels are told to show a ball's colour.
    pub colour: ColourModel,
    /// Components smaller than this many pixels are noise.
    pub min_area_px: usize,
    /// Smallest share of its bounding box a component must fill (a disc fills
    /// π/4 ≈ 0.79; a ball cut in half by an occluder still ≈ 0.6).
    pub min_fill: f64,
    /// Largest ratio of the bounding box's long side to its short one.
    pub max_aspect: f64,
    /// Candidates kept per ball and camera, largest first.
    pub max_candidates: usize,
    /// Largest gap between the two rays of a stereo pair, in pixels at the
    /// pair's depth, on top of [`BlobConfig::ray_gap_radius_share`].
    pub max_ray_gap_px: f64,
    /// Extra ray gap allowed per pixel of apparent radius (large blobs have
    /// larger centre errors in pixels when partly cut).
    pub ray_gap_radius_share: f64,
    /// Largest ratio between the distance a ball's size implies and the
    /// triangulated distance, either way.
    pub max_size_ratio: f64,
    /// Largest error of any distance between two triangulated balls against
    /// the model's, millimetres.
    pub max_distance_error_mm: f64,
    /// Geometrically consistent combinations scored by Eq. (1), best fitting first.
    pub scored_combinations: usize,
    /// The refiner run on the pose found (kept by [`RefinementPolicy::default`]).
    pub refine: RefineMethod,
}

impl Default for BlobConfig {
    fn default() -> Self {
        BlobConfig {
            threshold: DETECTION_THRESHOLD,
            colour: ColourModel::default(),
            min_area_px: 12,
            min_fill: 0.35,
            max_aspect: 3.0,
            max_candidates: 6,
            max_ray_gap_px: 3.0,
            ray_gap_radius_share: 0.15,
            max_size_ratio: 1.5,
            max_distance_error_mm: 10.0,
            scored_combinations: 4,
            refine: RefineMethod::default(),
        }
    }
}

impl BlobConfig {
    /// Checks every setting, naming the field at fault.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        let check = |ok: bool, field: &'static str, what: &str, v: f64| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::new(field, format!("must be {what}, got {v}")))
            }
        };
        let t = self.threshold;
        check(
            t.is_finite() && (-1.0..=1.0).contains(&t),
            "threshold",
            "in [-1, 1]",
            t,
        )?;
        check(
            self.min_area_px >= 3,
            "blob.min_area_px",
            "at least 3",
            self.min_area_px as f64,
        )?;
        check(
            (0.0..=1.0).contains(&self.min_fill),
            "blob.min_fill",
            "in [0, 1]",
            self.min_fill,
        )?;
        check(
            self.max_aspect >= 1.0,
            "blob.max_aspect",
            "at least 1",
            self.max_aspect,
        )?;
        check(
            self.max_candidates >= 1,
            "blob.max_candidates",
            "at least 1",
            self.max_candidates as f64,
        )?;
        check(
            self.max_ray_gap_px > 0.0,
            "blob.max_ray_gap_px",
            "positive",
            self.max_ray_gap_px,
        )?;
        check(
            self.ray_gap_radius_share >= 0.0,
            "blob.ray_gap_radius_share",
            "zero or more",
            self.ray_gap_radius_share,
        )?;
        check(
            self.max_size_ratio >= 1.0,
            "blob.max_size_ratio",
            "at least 1",
            self.max_size_ratio,
        )?;
        check(
            self.max_distance_error_mm > 0.0,
            "blob.max_distance_error_mm",
            "positive",
            self.max_distance_error_mm,
        )?;
        check(
            self.scored_combinations >= 1,
            "blob.scored_combinations",
            "at least 1",
            self.scored_combinations as f64,
        )
    }
}

/// One blob of a ball's colour in one camera, with its fitted silhouette cone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallCandidate {
    /// Pixels in the component.
    pub area: usize,
    /// Bounding box `[u_min, v_min, u_max, v_max]`, pixels, inclusive.
    pub bbox: [u32; 4],
    /// Share of the bounding box the component fills.
    pub fill: f64,
    /// The image of the sphere's centre (the cone's axis), ideal pinhole pixels.
    pub centre: Pixel,
    /// Unit direction of the cone's axis, camera optical frame.
    pub axis: [f64; 3],
    /// The cone's half-angle α, radians: a ball of radius r lies at r / sin α.
    pub half_angle_rad: f64,
    /// Edge points kept by the fit, and those offered to it.
    pub inliers: (usize, usize),
}

impl BallCandidate {
    /// Apparent radius, pixels, for a focal length `f_px`.
    pub fn radius_px(&self, f_px: f64) -> f64 {
        f_px * self.half_angle_rad.tan()
    }
}

/// A ball seen in both cameras: a left and a right candidate triangulated.
#[derive(Debug, Clone, Copy)]
struct Triangulated {
    centre: Point<Vehicle>,
    /// The rays' gap, pixels at the ball's depth.
    gap_px: f64,
}

/// The classical baseline estimator (see the module documentation).
///
/// ```
/// use seadock_core::baseline::{BlobConfig, BlobEstimator};
/// use seadock_core::camera::StereoRig;
/// use seadock_core::marker::MarkerModel;
///
/// let mut blob = BlobEstimator::new(StereoRig::paper(), MarkerModel::default(), BlobConfig::default())?;
/// let blank = image::RgbImage::new(640, 480);
/// let estimate = blob.estimate(&blank, &blank)?;
/// assert!(!estimate.detected);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct BlobEstimator {
    rig: StereoRig,
    marker: MarkerModel,
    model: FitnessModel,
    vision: Vision,
    frame: StereoFrame,
    config: BlobConfig,
    model_points: Vec<Point<Marker>>,
    labels: Labeller,
    /// The last pose found, reported (undetected) when a frame gives none.
    last: Option<MarkerPose>,
    refiner: Option<Box<dyn Refiner>>,
    policy: RefinementPolicy,
}

impl BlobEstimator {
    /// A baseline for `rig` and `marker`; Eq. (1) uses the shipped pattern.
    pub fn new(
        rig: StereoRig,
        marker: MarkerModel,
        config: BlobConfig,
    ) -> std::result::Result<Self, ConfigError> {
        config.validate()?;
        Ok(BlobEstimator {
            model: FitnessModel::new(&rig, &marker, SamplePattern::default()),
            vision: Vision::with_colour(&rig, &marker, config.colour),
            frame: StereoFrame::for_rig(&rig),
            model_points: marker.balls().iter().map(|b| b.center).collect(),
            labels: Labeller::default(),
            last: None,
            refiner: config.refine.build(&rig, &marker),
            policy: RefinementPolicy::default(),
            rig,
            marker,
            config,
        })
    }

    /// The last frame's hue-class maps.
    pub fn frame(&self) -> &StereoFrame {
        &self.frame
    }

    /// The pose in one raw stereo pair.
    pub fn estimate(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Estimate> {
        let start = Instant::now();
        // The maps leave `self` while the rest of it works on them.
        let mut frame = std::mem::replace(&mut self.frame, empty_frame());
        let prepared = self.vision.prepare(left, right, &mut frame);
        let estimate = prepared.map(|()| self.estimate_with(&frame, Some([left, right])));
        self.frame = frame;
        let mut estimate = estimate?;
        estimate.elapsed = start.elapsed();
        Ok(estimate)
    }

    /// The pose in a frame already classified. When no combination of blobs
    /// fits the marker, the last pose found (the identity before any) is
    /// reported with its Eq. (1) fitness on this frame, below the threshold
    /// unless the marker is still there. Without the raw images there is no
    /// refinement.
    pub fn estimate_frame(&mut self, frame: &StereoFrame) -> Estimate {
        self.estimate_with(frame, None)
    }

    /// [`BlobEstimator::estimate_frame`], refined on `images` when given.
    fn estimate_with(&mut self, frame: &StereoFrame, images: Option<[&RgbImage; 2]>) -> Estimate {
        let start = Instant::now();
        let (found, mut evaluations) = self.best_pose(frame);
        let (mut refinement, mut uncertainty, mut visibility) =
            (Refinement::NotRun, None, Vec::new());
        let (pose, fitness) = match found {
            Some((mut pose, mut fitness)) => {
                if let Some(refiner) = self.refiner.as_mut()
                    && fitness >= self.config.threshold
                {
                    let evidence = FrameEvidence {
                        images,
                        classes: frame,
                    };
                    refinement = match refiner.refine(&evidence, &pose) {
                        None => Refinement::Declined,
                        Some(refined) => {
                            let f = self
                                .model
                                .evaluate(frame, &PoseParams::from_pose(&refined.pose));
                            evaluations += 1;
                            if self.policy.keeps(fitness, f) && f >= self.config.threshold {
                                (pose, fitness) = (refined.pose, f);
                                (uncertainty, visibility) =
                                    (refined.uncertainty, refined.visibility);
                                Refinement::Accepted
                            } else {
                                Refinement::Rejected
                            }
                        }
                    };
                }
                self.last = Some(pose);
                (pose, fitness)
            }
            None => {
                let pose = self.last.unwrap_or_else(MarkerPose::identity);
                evaluations += 1;
                (
                    pose,
                    self.model.evaluate(frame, &PoseParams::from_pose(&pose)),
                )
            }
        };
        let balls = self
            .marker
            .named_centres_in(&(self.rig.left_from_vehicle() * pose));
        Estimate {
            detected: fitness >= self.config.threshold,
            fitness,
            pose,
            balls,
            generations: 0,
            evaluations,
            elapsed: start.elapsed(),
            // The baseline does a fixed amount of work: its budget is spent.
            stop: Stop::Budget,
            refinement,
            uncertainty,
            visibility,
            faint: false,
        }
    }

    /// The candidates of ball `bit` in one camera's map, largest first.
    pub fn candidates(&mut self, side: Side, map: &HueClassMap, bit: u32) -> Vec<BallCandidate> {
        let cam = self.rig.camera(side);
        let k = *cam.intrinsics();
        let (w, h) = (map.width() as usize, map.height() as usize);
        let mut components = Vec::new();
        self.labels
            .for_each(map, bit, self.config.min_area_px, |pixels| {
                components.push(outer_edges(pixels, w, h))
            });
        let mut out: Vec<BallCandidate> = components
            .into_iter()
            .filter_map(|c| {
                let (w, h) = (c.bbox[2] - c.bbox[0] + 1, c.bbox[3] - c.bbox[1] + 1);
                let fill = c.area as f64 / (w as f64 * h as f64);
                let aspect = w.max(h) as f64 / w.min(h) as f64;
                if fill < self.config.min_fill || aspect > self.config.max_aspect {
                    return None;
                }
                let rays: Vec<Vector3<f64>> = c
                    .edges
                    .iter()
                    .map(|&(u, v)| {
                        let (x, y) = k.to_normalized(Pixel { u, v });
                        Vector3::new(x, y, 1.0).normalize()
                    })
                    .collect();
                let cone = fit_cone(&rays, 1.0 / k.fx.min(k.fy))?;
                let a = cone.axis;
                Some(BallCandidate {
                    area: c.area,
                    bbox: c.bbox,
                    fill,
                    centre: k.to_pixel(a.x / a.z, a.y / a.z),
                    axis: [a.x, a.y, a.z],
                    half_angle_rad: cone.half_angle,
                    inliers: (cone.inliers, rays.len()),
                })
            })
            .collect();
        out.sort_by_key(|c| std::cmp::Reverse(c.area));
        out.truncate(self.config.max_candidates);
        out
    }

    /// The best pose of the frame and its Eq. (1) fitness, and the Eq. (1)
    /// evaluations spent.
    fn best_pose(&mut self, frame: &StereoFrame) -> (Option<(MarkerPose, f64)>, u64) {
        let n = self.model_points.len();
        if n < 3 {
            // Two points leave the rotation about their line free.
            return (None, 0);
        }
        let mut per_ball = Vec::with_capacity(n);
        for bit in 0..n as u32 {
            let left = self.candidates(Side::Left, &frame.left, bit);
            let right = self.candidates(Side::Right, &frame.right, bit);
            let mut pairs: Vec<Triangulated> = left
                .iter()
                .flat_map(|l| right.iter().map(move |r| (l, r)))
                .filter_map(|(l, r)| self.triangulate(l, r, bit as usize))
                .collect();
            if pairs.is_empty() {
                return (None, 0);
            }
            pairs.sort_by(|a, b| a.gap_px.total_cmp(&b.gap_px));
            per_ball.push(pairs);
        }
        let combos = self.consistent_combinations(&per_ball);
        let mut evaluations = 0;
        let mut best: Option<(MarkerPose, f64)> = None;
        for (_, choice) in combos.iter().take(self.config.scored_combinations) {
            let measured: Vec<Point<Vehicle>> = choice
                .iter()
                .enumerate()
                .map(|(b, &i)| per_ball[b][i].centre)
                .collect();
            let Some(pose) = kabsch(&self.model_points, &measured) else {
                continue;
            };
            let f = self.model.evaluate(frame, &PoseParams::from_pose(&pose));
            evaluations += 1;
            if best.is_none_or(|(_, bf)| f > bf) {
                best = Some((pose, f));
            }
        }
        (best, evaluations)
    }

    /// Every choice of one triangulated candidate per ball whose pairwise
    /// distances all fit the model's within the tolerance, best fitting first
    /// (by the sum of squared distance errors and ray gaps).
    fn consistent_combinations(&self, per_ball: &[Vec<Triangulated>]) -> Vec<(f64, Vec<usize>)> {
        let n = per_ball.len();
        let model: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| self.model_points[i].distance(&self.model_points[j]))
                    .collect()
            })
            .collect();
        let tol = self.config.max_distance_error_mm;
        let mut out = Vec::new();
        let mut choice = Vec::with_capacity(n);
        // Depth-first over the balls, pruned as soon as one distance is off.
        fn walk(
            per_ball: &[Vec<Triangulated>],
            model: &[Vec<f64>],
            tol: f64,
            choice: &mut Vec<usize>,
            cost: f64,
            out: &mut Vec<(f64, Vec<usize>)>,
        ) {
            let b = choice.len();
            if b == per_ball.len() {
                out.push((cost, choice.clone()));
                return;
            }
            for (i, cand) in per_ball[b].iter().enumerate() {
                let mut c = cost + cand.gap_px * cand.gap_px;
                let fits = choice.iter().enumerate().all(|(a, &j)| {
                    let e = per_ball[a][j].centre.distance(&cand.centre) - model[a][b];
                    c += e * e;
                    e.abs() <= tol
                });
                if fits {
                    choice.push(i);
                    walk(per_ball, model, tol, choice, c, out);
                    choice.pop();
                }
            }
        }
        walk(per_ball, &model, tol, &mut choice, 0.0, &mut out);
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// The ball centre of a left and a right candidate, if their rays nearly
    /// meet in front of both cameras and their sizes agree with the depth.
    fn triangulate(
        &self,
        left: &BallCandidate,
        right: &BallCandidate,
        ball: usize,
    ) -> Option<Triangulated> {
        let ray = |side: Side, c: &BallCandidate| {
            let to_vehicle = self.rig.camera_from_vehicle(side).inverse();
            let origin = to_vehicle.isometry() * Point3::origin();
            let direction = to_vehicle.isometry() * Vector3::from(c.axis);
            (origin, direction)
        };
        let (o1, d1) = ray(Side::Left, left);
        let (o2, d2) = ray(Side::Right, right);
        // Closest approach of two unit-direction lines.
        let w = o1 - o2;
        let (b, d, e) = (d1.dot(&d2), d1.dot(&w), d2.dot(&w));
        let denom = 1.0 - b * b;
        if denom < 1e-12 {
            return None;
        }
        let s = (b * e - d) / denom;
        let t = (e - b * d) / denom;
        if s <= 0.0 || t <= 0.0 {
            return None;
        }
        let (p1, p2) = (o1 + d1 * s, o2 + d2 * t);
        let f = |side: Side| {
            let k = self.rig.camera(side).intrinsics();
            k.fx.min(k.fy)
        };
        let f_px = f(Side::Left).min(f(Side::Right));
        let gap_px = (p1 - p2).norm() * f_px / s.min(t);
        let radius_px = left
            .radius_px(f(Side::Left))
            .max(right.radius_px(f(Side::Right)));
        if gap_px > self.config.max_ray_gap_px + self.config.ray_gap_radius_share * radius_px {
            return None;
        }
        let r = self.marker.balls()[ball].radius_mm();
        let sized = |c: &BallCandidate, dist: f64| {
            let ratio = r / c.half_angle_rad.sin() / dist;
            ratio <= self.config.max_size_ratio && ratio * self.config.max_size_ratio >= 1.0
        };
        (sized(left, s) && sized(right, t)).then(|| Triangulated {
            centre: Point::from_mm(Point3::from((p1.coords + p2.coords) / 2.0)),
            gap_px,
        })
    }
}

/// Maps of no pixels, a placeholder while a frame's maps are lent out.
fn empty_frame() -> StereoFrame {
    StereoFrame {
        left: HueClassMap::new(0, 0),
        right: HueClassMap::new(0, 0),
    }
}

/// A connected component of one ball's class and its outer edge points.
struct Component {
    area: usize,
    bbox: [u32; 4],
    /// Sub-pixel points on the outer edge, pixels, off the image border.
    edges: Vec<(f64, f64)>,
}

/// The component of `pixels` (indices into a `w`×`h` image) with its outer
/// edge: the first and last pixel of each row and column, half a pixel
/// outwards, except where that edge is the image's border.
fn outer_edges(pixels: &[u32], w: usize, h: usize) -> Component {
    let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
    for &i in pixels {
        let (x, y) = (i as usize % w, i as usize / w);
        (u0, v0, u1, v1) = (u0.min(x), v0.min(y), u1.max(x), v1.max(y));
    }
    let (bw, bh) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut rows = vec![(usize::MAX, 0usize); bh];
    let mut cols = vec![(usize::MAX, 0usize); bw];
    for &i in pixels {
        let (x, y) = (i as usize % w, i as usize / w);
        let r = &mut rows[y - v0];
        *r = (r.0.min(x), r.1.max(x));
        let c = &mut cols[x - u0];
        *c = (c.0.min(y), c.1.max(y));
    }
    let mut edges = Vec::with_capacity(2 * (bw + bh));
    for (dy, &(lo, hi)) in rows.iter().enumerate() {
        let y = (v0 + dy) as f64;
        if lo > 0 {
            edges.push((lo as f64 - 0.5, y));
        }
        if hi + 1 < w {
            edges.push((hi as f64 + 0.5, y));
        }
    }
    for (dx, &(lo, hi)) in cols.iter().enumerate() {
        let x = (u0 + dx) as f64;
        if lo > 0 {
            edges.push((x, lo as f64 - 0.5));
        }
        if hi + 1 < h {
            edges.push((x, hi as f64 + 0.5));
        }
    }
    Component {
        area: pixels.len(),
        bbox: [u0, v0, u1, v1].map(|v| v as u32),
        edges,
    }
}

/// A fitted cone of rays tangent to a sphere.
struct Cone {
    axis: Vector3<f64>,
    half_angle: f64,
    inliers: usize,
}

/// Fewest edge points a cone is fitted to.
const MIN_EDGE_POINTS: usize = 8;
/// Least share of the edge points the final fit must keep.
const MIN_INLIER_SHARE: f64 = 0.3;
/// Re-fits after rejecting outliers.
const CONE_ITERATIONS: usize = 10;
/// Edge points farther inside the fitted cone than this, pixels, are taken
/// for a cut (shading, an occluder) rather than the silhouette: an edge of a
/// binary map is only known to ±0.5 px, so a pixel keeps the true edge.
const INSIDE_PX: f64 = 1.0;
/// Edge points farther outside than this, pixels, belong to something
/// touching the ball; the first fit of a cut ball lies ≈1–2 px inside its
/// silhouette, so the threshold leaves room for that.
const OUTSIDE_PX: f64 = 3.0;

/// The cone `d · a = cos α` through unit rays `rays`, by linear least squares
/// on `d · b = 1` (`a = b / |b|`, `cos α = 1 / |b|`), re-fitted without the
/// rays that lie inside it (a silhouette cut short by shading or an
/// occluder) or far outside it. `pixel_rad` is one pixel's angle, the unit
/// of the rejection thresholds.
fn fit_cone(rays: &[Vector3<f64>], pixel_rad: f64) -> Option<Cone> {
    if rays.len() < MIN_EDGE_POINTS {
        return None;
    }
    let mut keep = vec![true; rays.len()];
    let mut cone = None;
    for _ in 0..CONE_ITERATIONS {
        let (mut m, mut rhs, mut used) = (Matrix3::zeros(), Vector3::zeros(), 0);
        for (d, _) in rays.iter().zip(&keep).filter(|(_, k)| **k) {
            m += d * d.transpose();
            rhs += d;
            used += 1;
        }
        if used < MIN_EDGE_POINTS {
            break;
        }
        let Some(b) = m.lu().solve(&rhs) else {
            break;
        };
        let norm = b.norm();
        // |b| > 1 (cos α < 1) and finite, the cone opening forwards.
        if !norm.is_finite() || norm <= 1.0 || b.z <= 0.0 {
            break;
        }
        let (axis, cos_a) = (b / norm, 1.0 / norm);
        let sin_a = (1.0 - cos_a * cos_a).sqrt();
        // Each ray's angular offset from the cone, in pixels: positive inside.
        let offset = |d: &Vector3<f64>| (d.dot(&axis) - cos_a) / sin_a / pixel_rad;
        // Fixed thresholds, not scaled by the spread: a cut edge pulls the
        // first fit towards itself, and a spread measured on it would keep it.
        let (inside, outside) = (INSIDE_PX, OUTSIDE_PX);
        let mut changed = false;
        for (d, k) in rays.iter().zip(keep.iter_mut()) {
            let o = offset(d);
            let now = o <= inside && o >= -outside;
            changed |= now != *k;
            *k = now;
        }
        cone = Some(Cone {
            axis,
            half_angle: cos_a.acos(),
            inliers: used,
        });
        if !changed {
            break;
        }
    }
    cone.filter(|c| c.inliers as f64 >= MIN_INLIER_SHARE * rays.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit rays tangent to a sphere centred on `axis` with half-angle `alpha`.
    fn cone_rays(axis: Vector3<f64>, alpha: f64, n: usize) -> Vec<Vector3<f64>> {
        let a = axis.normalize();
        let e1 = a.cross(&Vector3::y()).normalize();
        let e2 = a.cross(&e1);
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64 * std::f64::consts::TAU;
                (a * alpha.cos() + (e1 * t.cos() + e2 * t.sin()) * alpha.sin()).normalize()
            })
            .collect()
    }

    #[test]
    fn the_cone_fit_is_exact_off_axis_and_ignores_a_cut() {
        let axis = Vector3::new(0.4, -0.3, 1.0);
        let alpha = 0.03;
        let fit = fit_cone(&cone_rays(axis, alpha, 120), 1.0 / 600.0).unwrap();
        assert!((fit.axis - axis.normalize()).norm() < 1e-9);
        assert!((fit.half_angle - alpha).abs() < 1e-9);
        // A third of the edge moved inwards by 4 px (a shadowed side).
        let mut rays = cone_rays(axis, alpha, 120);
        let a = axis.normalize();
        for d in rays.iter_mut().take(40) {
            *d = (*d + (a - *d) * (4.0 / 600.0 / alpha)).normalize();
        }
        let fit = fit_cone(&rays, 1.0 / 600.0).unwrap();
        let err_px = (fit.axis - a).norm() * 600.0;
        assert!(err_px < 0.05, "centre off by {err_px} px");
        assert_eq!(fit.inliers, 80);
    }

    #[test]
    fn too_few_edge_points_fit_no_cone() {
        let rays = cone_rays(Vector3::z(), 0.02, 5);
        assert!(fit_cone(&rays, 1.0 / 600.0).is_none());
    }

    #[test]
    fn bad_settings_name_their_field() {
        let bad = BlobConfig {
            max_size_ratio: 0.5,
            ..BlobConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "blob.max_size_ratio");
        assert!(BlobConfig::default().validate().is_ok());
    }
}
