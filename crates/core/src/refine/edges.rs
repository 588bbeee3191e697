//! The edge refiner: every ball's silhouette edge, found to a fraction of a
//! pixel in the raw images of both cameras, fitted over the 6-DOF pose.
//!
//! **Measurement.** At the current pose each ball is a sphere of known
//! radius whose silhouette is the cone of rays tangent to it. For each of
//! [`EdgeConfig::normals_per_ball`] rays around that cone the refiner takes
//! the outline's pixel in the raw image (through the camera's distortion)
//! and the outline's normal there, and samples the raw colour bilinearly
//! along the normal, inside to outside, in linear light (the sRGB curve
//! undone: blur and pixel area mix light, not encoded values). The profile
//! is read relative to its own two ends: the colour inside the ball and the
//! colour of the local background beyond it, whatever the water, the panel
//! or the light make them, projected on the line between them. A sharp edge
//! is the centroid of the steepest fall of that level; where too little of
//! a ball's outline is found so, the edge is looked for again on a profile
//! [`BLURRED_REACH`] times longer, averaged over lines beside the normal,
//! as the point where the smoothed level crosses half way (forward scatter
//! in turbid water). For any symmetric blur both are the silhouette.
//!
//! **Outliers are not evidence.** A normal is dropped where its profile
//! leaves the image (a ball cut by the border), where a nearer ball covers
//! it, where the two ends differ by less than sensor noise (a ball's shaded
//! side against dark water), or where the colour inside looks more like the
//! ball's background than like the ball (an occluder across the outline).
//! The fit then rejects residuals beyond a few robust standard deviations
//! and weighs the rest by Huber's loss.
//!
//! **Residual.** A found edge pixel is a ray `d`; the sphere at centre `C`
//! (optical frame) and radius `r` is tangent to it when the angle between
//! `d` and `C` equals `asin(r / |C|)`. The residual is the difference of
//! the two angles, in pixels (times the focal length): exact under
//! perspective and for any lens model the camera can invert, and defined
//! for a ball seen in one camera only, which still constrains the pose.
//!
//! **Fit.** The residuals of all balls in both cameras are minimised over
//! the pose by [`super::solver`]; the edges are measured again around the
//! new pose and the fit repeated, for [`EdgeConfig::rounds`]. The
//! covariance is `s² (Jᵀ W J)⁻¹` of the last round, widened by the
//! correlation of neighbouring normals (their profiles overlap, so they are
//! not independent measurements), plus what the edge model leaves out: a
//! shift of the outlines' centres by a share of their edges' spread along
//! the light's direction, which each outline's brightness shows (one light
//! moves all outlines alike, which no residual shows), and by a share of
//! the shift their profiles' asymmetry implies
//! ([`EdgeRefiner::model_error`]).

use image::RgbImage;
use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};

use super::solver::{self, Loss, Pose, Residuals};
use super::{BallVisibility, FrameEvidence, PoseUncertainty, Refined, Refiner};
use crate::camera::{Camera, Pixel, Side, StereoRig};
use crate::geometry::MarkerPose;
use crate::marker::MarkerModel;

/// Settings of the [`EdgeRefiner`].
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeConfig {
    /// Normals sampled around each ball's outline in each camera.
    pub normals_per_ball: usize,
    /// Times the edges are measured again around the refined pose.
    pub rounds: usize,
    /// Gauss–Newton steps per round.
    pub iterations: usize,
    /// Half-length of a profile as a share of the ball's apparent radius…
    pub search_share: f64,
    /// …but at least this many pixels…
    pub min_search_px: f64,
    /// …and at most this many.
    pub max_search_px: f64,
    /// The least colour difference between a profile's two ends, 8-bit
    /// levels (Euclidean over the channels), that is an edge, not noise.
    pub min_contrast_levels: f64,
    /// Where the loss turns from quadratic to linear, pixels.
    pub huber_px: f64,
    /// Residuals beyond this many robust standard deviations are outliers…
    pub outlier_sigmas: f64,
    /// …and never fewer pixels than this.
    pub min_outlier_px: f64,
    /// Length along the outline over which neighbouring edge measurements
    /// are correlated, pixels: normals closer than this count as one in the
    /// covariance. The default, 3.2 px (a sharp edge's window either side,
    /// `EDGE_WINDOW_PX`, less its spread): the residuals' own covariance,
    /// clustered over eighths of each outline (a sandwich estimate), was
    /// 0.77–0.78 of `s² (JᵀWJ)⁻¹` inflated at 5 px on x and y on 200 seeded
    /// clear-water renders and about 0.5 on 200 in Jerlov 3C; 3.2 px makes
    /// it 0.64, between them (at 5 px, x lay 77–82 % within 1σ before any
    /// model error).
    pub correlation_px: f64,
    /// Whether each ball's outline in each camera may be larger or smaller
    /// than the sphere's (a blur, a halo, another camera's tone curve move
    /// the found edge by the same amount all round): its size offset is
    /// then a free parameter of that outline, and depth comes from the two
    /// cameras' disagreement on the ball's centre alone.
    pub free_outline_size: bool,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        EdgeConfig {
            normals_per_ball: 48,
            rounds: 2,
            iterations: 5,
            search_share: 0.3,
            min_search_px: 3.0,
            max_search_px: 8.0,
            min_contrast_levels: 6.0,
            huber_px: 0.5,
            outlier_sigmas: 3.0,
            min_outlier_px: 1.0,
            correlation_px: 3.2,
            free_outline_size: true,
        }
    }
}

/// Profile samples per pixel along a normal (a sharp edge's).
const SAMPLES_PER_PX: f64 = 2.0;
/// Half-width of the window around the steepest fall of a profile whose
/// centroid is the edge, pixels: wide enough for a blurred edge, narrow
/// enough to leave a neighbouring edge out.
const EDGE_WINDOW_PX: f64 = 2.0;

/// How far from the predicted outline an edge is looked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reach {
    /// The configured profile: a sharp or mildly blurred edge.
    Sharp,
    /// [`BLURRED_REACH`] times longer, with a wider window and half the
    /// contrast: an edge spread by forward scatter.
    Blurred,
}

/// The share of an outline's edge spread by which all sharp outlines'
/// centres move together along their light, times the shading's strength
/// `g` (see [`EdgeRefiner::model_error`]). Measured, not derived: with
/// daylight from above (`g` ≈ 0.75 in clear water, 0.27 in Jerlov 3C,
/// where the water's veiling light lifts the mean) the outlines' profiles
/// imply a common vertical shift of 0.02–0.04 px on edges of 0.55 px
/// spread. With these shares and [`EdgeConfig::default`]'s correlation
/// length, from a near start (200 seeded renders each) 1σ/2σ held 77, 75,
/// 65, 79, 70, 81 % / 95, 97, 99, 98, 96, 97 % (x, y, z, roll, pitch, yaw)
/// in clear water, 76, 61, 72, 68, 67, 72 % / 98, 95, 96, 92, 93, 96 % in
/// 3C, and under daylight from any azimuth 0–90° off the vertical 65–78 %
/// / 88–98 % (clear) and 54–74 % / 83–95 % (3C).
const SHADING_COMMON_SHARE: f64 = 0.05;
/// The share by which each sharp outline's centre moves on its own along
/// its light (each ball's own shading and background): the rotations,
/// which come from the outlines' differences, were under-covered without
/// it.
const SHADING_OWN_SHARE: f64 = 0.02;
/// The share of the outlines' measured asymmetry shift (the first harmonic
/// of their profiles' two readings' disagreement) by which all move
/// together. Measured: under side light and lamps that shift's pose
/// response correlates with the pose's true error (r = 0.2–0.6 on five of
/// the six axes over 400 seeded renders in clear and 3C water); half of it
/// covers what the shading term misses there without widening the plain
/// scenes' σ beyond their errors.
const ASYMMETRY_SHARE: f64 = 0.5;
/// The share of a blurred outline's edge spread by which all blurred
/// outlines' centres are uncertain together along u and v, and …
///
/// … [`BLURRED_OWN_SHARE`] each on its own: the half-way crossing there is
/// read against the profile's far ends, and shading inside the ball moves
/// it by up to a quarter of the spread (1–3 px on edges of 8–9 px spread at
/// 10 FTU, where the outlines are too blurred for the brightness inside to
/// show the light's direction). With them, 53–63 % of the true positions
/// and rotations lie within 1σ and 88–100 % within 2σ from a near start on
/// 40 seeded 10 FTU renders (without them, 3–31 % and 6–53 %).
const BLURRED_COMMON_SHARE: f64 = 0.3;
/// See [`BLURRED_COMMON_SHARE`].
const BLURRED_OWN_SHARE: f64 = 0.15;
/// The least edge spread the model error assumes, pixels: a pixel's own
/// width (a uniform pixel's standard deviation is 1/√12).
const MIN_SPREAD_PX: f64 = 0.29;

/// How much longer a profile is for an edge that the sharp profile missed.
const BLURRED_REACH: f64 = 2.5;
/// A blurred outline is read on every this many of the configured normals:
/// each of its profiles is smoothed over several pixels along the outline
/// already (the lines beside it) and over half its length across, so
/// neighbouring normals there share most of their pixels, and the
/// covariance counts them as one anyway ([`EdgeConfig::correlation_px`]).
/// Measured on 160 seeded 10 FTU renders from a near start: worst-ball
/// error median 4.68 → 4.66 mm, mean 5.01 → 5.02 mm, p90 7.14 → 7.25 mm, at
/// half the cost.
const BLURRED_THINNING: usize = 2;

/// The normals around an outline looked for as `reach` says.
fn normals(config: &EdgeConfig, reach: Reach) -> usize {
    match reach {
        Reach::Sharp => config.normals_per_ball,
        Reach::Blurred => config.normals_per_ball.div_ceil(BLURRED_THINNING),
    }
}

/// Offset of the lines beside a blurred edge's normal, pixels.
const BESIDE_PX: f64 = 1.5;

/// One camera as the refiner uses it.
#[derive(Debug, Clone)]
struct View {
    camera: Camera,
    /// Σ_H → optical.
    rotation: Matrix3<f64>,
    /// Its transpose, optical → Σ_H (directions only).
    to_vehicle: Matrix3<f64>,
    translation: Vector3<f64>,
    /// √(fx fy): radians to pixels.
    f_px: f64,
}

/// One found edge: the ray through it, in its camera's optical frame.
#[derive(Debug, Clone, Copy)]
struct Edge {
    ball: usize,
    side: usize,
    ray: Vector3<f64>,
    /// The edge's spread (the standard deviation of its blur), pixels.
    width_px: f64,
    /// How it was looked for.
    reach: Reach,
    /// The brightness just inside the edge (the profile's inner quarter,
    /// linear light summed over the channels, 0–765).
    inside_level: f32,
    /// How far the profile's two readings disagree, pixels ([`Found`]).
    asymmetry_px: f64,
}

/// The refiner on sub-pixel silhouette edges (see the module documentation).
///
/// ```
/// use seadock_core::camera::StereoRig;
/// use seadock_core::marker::MarkerModel;
/// use seadock_core::refine::{EdgeConfig, EdgeRefiner, FrameEvidence, Refiner};
/// use seadock_core::vision::StereoFrame;
/// use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
///
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let mut refiner = EdgeRefiner::new(&rig, &marker, EdgeConfig::default());
/// // Blank images have no edges: nothing to refine.
/// let blank = image::RgbImage::new(640, 480);
/// let classes = StereoFrame::for_rig(&rig);
/// let evidence = FrameEvidence { images: Some([&blank, &blank]), classes: &classes };
/// let pose = MarkerPose::from_parts(
///     nalgebra::Vector3::new(500.0, 0.0, 0.0),
///     rotation_from_rpy_deg(0.0, 0.0, 0.0),
/// );
/// assert!(refiner.refine(&evidence, &pose).is_none());
/// ```
pub struct EdgeRefiner {
    views: [View; 2],
    /// Ball centres in Σ_M, millimetres, and radii.
    balls: Vec<(Vector3<f64>, f64)>,
    config: EdgeConfig,
    edges: Vec<Edge>,
    /// Per ball and camera, how the last measurement looked for its edges.
    reaches: Vec<[Reach; 2]>,
    profile: Vec<[f32; 3]>,
    /// What reading a profile needs, kept between profiles: no allocation
    /// per normal.
    scratch: ProfileScratch,
    /// 8-bit sRGB values in linear light, 0–255.
    linear: [f32; 256],
}

impl EdgeRefiner {
    /// A refiner for `rig` and `marker`.
    pub fn new(rig: &StereoRig, marker: &MarkerModel, config: EdgeConfig) -> Self {
        let view = |side: Side| {
            let camera = rig.camera(side).clone();
            let k = *camera.intrinsics();
            let pose = rig.camera_from_vehicle(side);
            View {
                camera,
                rotation: pose.rotation_matrix(),
                to_vehicle: pose.rotation_matrix().transpose(),
                translation: pose.translation_mm(),
                f_px: (k.fx * k.fy).sqrt(),
            }
        };
        EdgeRefiner {
            views: [view(Side::Left), view(Side::Right)],
            balls: marker
                .balls()
                .iter()
                .map(|b| (b.center.mm().coords, b.radius_mm()))
                .collect(),
            config,
            edges: Vec::new(),
            reaches: vec![[Reach::Sharp; 2]; marker.balls().len()],
            profile: Vec::new(),
            scratch: ProfileScratch::default(),
            linear: srgb_to_linear(),
        }
    }

    /// Each ball's centre in each camera's optical frame at `pose`.
    fn centres(&self, pose: &Pose) -> Vec<[Vector3<f64>; 2]> {
        self.balls
            .iter()
            .map(|(m, _)| {
                let h = pose.rotation * m + pose.translation;
                std::array::from_fn(|s| self.views[s].rotation * h + self.views[s].translation)
            })
            .collect()
    }

    /// Measures every ball's edges in both images around `pose` into
    /// `self.edges`.
    fn measure(&mut self, images: [&RgbImage; 2], pose: &Pose) {
        self.edges.clear();
        let centres = self.centres(pose);
        let enough = (BallVisibility::MIN_SHARE * self.config.normals_per_ball as f64) as usize;
        for (side, image) in images.into_iter().enumerate() {
            for ball in 0..self.balls.len() {
                let before = self.edges.len();
                self.reaches[ball][side] = Reach::Sharp;
                self.measure_ball(image, side, ball, &centres, Reach::Sharp, enough);
                if self.edges.len() - before < enough {
                    // Too little found: perhaps an edge blurred wider than
                    // the profile (turbid water), looked for again.
                    self.edges.truncate(before);
                    self.reaches[ball][side] = Reach::Blurred;
                    self.measure_ball(image, side, ball, &centres, Reach::Blurred, 0);
                }
            }
        }
    }

    /// Measures ball `ball`'s edges in camera `side` into `self.edges`,
    /// looking as far as `reach` says; drops the edges whose inside looks
    /// more like the background than like the ball. Stops early, leaving
    /// what it found so far, once fewer than `least` edges can be found.
    fn measure_ball(
        &mut self,
        image: &RgbImage,
        side: usize,
        ball: usize,
        centres: &[[Vector3<f64>; 2]],
        reach: Reach,
        least: usize,
    ) {
        let view = &self.views[side];
        let c = centres[ball][side];
        let r = self.balls[ball].1;
        let dist = c.norm();
        if !(c.z > r && dist > r) {
            return;
        }
        let alpha = (r / dist).asin();
        let axis = c / dist;
        let e1 = axis
            .cross(&if axis.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            })
            .normalize();
        let e2 = axis.cross(&e1);
        let rho_px = view.f_px * alpha.tan();
        let cfg = &self.config;
        let (half, window_px, min_contrast) = match reach {
            Reach::Sharp => (
                (cfg.search_share * rho_px).clamp(cfg.min_search_px, cfg.max_search_px),
                EDGE_WINDOW_PX,
                cfg.min_contrast_levels,
            ),
            Reach::Blurred => {
                let half = (BLURRED_REACH * cfg.search_share * rho_px).clamp(
                    BLURRED_REACH * cfg.min_search_px,
                    BLURRED_REACH * cfg.max_search_px,
                );
                (half, 0.5 * half, 0.5 * cfg.min_contrast_levels)
            }
        };
        // A blurred edge varies slowly: a sample per pixel is enough.
        let per_px = match reach {
            Reach::Sharp => SAMPLES_PER_PX,
            Reach::Blurred => 0.5 * SAMPLES_PER_PX,
        };
        let n_samples = (2.0 * half * per_px).round() as usize + 1;
        let step = 2.0 * half / (n_samples - 1) as f64;
        let margin = (half + 1.0) / view.f_px;
        // Nearer balls whose silhouettes, widened by the margin, may cover
        // this one's outline: their directions and the cosine of that
        // widened cone's half-angle (under π, where the cosine falls).
        let nearer: Vec<(Vector3<f64>, f64)> = (0..self.balls.len())
            .filter(|&o| o != ball && centres[o][side].norm() < dist)
            .filter_map(|o| {
                let co = centres[o][side];
                let d = co.norm();
                (d > self.balls[o].1)
                    .then(|| (co / d, ((self.balls[o].1 / d).asin() + margin).cos()))
            })
            .collect();
        let first = self.edges.len();
        let normals = normals(cfg, reach);
        let mut insides: Vec<[f32; 3]> = Vec::with_capacity(normals);
        let mut outsides: Vec<[f32; 3]> = Vec::with_capacity(normals);
        let eps = 1.0 / view.f_px;
        for k in 0..normals {
            // The caller drops an outline with too few edges: once the
            // normals left cannot make up the count, the rest is waste.
            if self.edges.len() - first + (normals - k) < least {
                return;
            }
            let phi = k as f64 / normals as f64 * std::f64::consts::TAU;
            let u = e1 * phi.cos() + e2 * phi.sin();
            let ray_at = |beta: f64| axis * beta.cos() + u * beta.sin();
            let d0 = ray_at(alpha);
            if nearer.iter().any(|(a, cos_cone)| d0.dot(a) > *cos_cone) {
                continue;
            }
            let (Some(p0), Some(p1)) = (project(view, &d0), project(view, &ray_at(alpha + eps)))
            else {
                continue;
            };
            let (nu, nv) = (p1.u - p0.u, p1.v - p0.v);
            let len = nu.hypot(nv);
            if len.is_nan() || len <= 1e-6 {
                continue;
            }
            let (nu, nv) = (nu / len, nv / len);
            let at = |s: f64| (p0.u + s * nu, p0.v + s * nv);
            let (a, b) = (at(-half), at(half));
            if !(inside_image(image, a) && inside_image(image, b)) {
                continue;
            }
            self.profile.clear();
            // A blurred edge is averaged over lines beside the normal too.
            let lines: &[f64] = match reach {
                Reach::Sharp => &[0.0],
                Reach::Blurred => &[-BESIDE_PX, 0.0, BESIDE_PX],
            };
            if lines.iter().any(|&o| {
                !(inside_image(image, (a.0 - o * nv, a.1 + o * nu))
                    && inside_image(image, (b.0 - o * nv, b.1 + o * nu)))
            }) {
                continue;
            }
            let linear = &self.linear;
            let sample = |j: usize| {
                let (x, y) = at(-half + j as f64 * step);
                match lines {
                    // The mean of one line is its sample.
                    [o] => bilinear(image, linear, x - o * nv, y + o * nu),
                    _ => {
                        let mut sum = [0.0f32; 3];
                        for &o in lines {
                            let c = bilinear(image, linear, x - o * nv, y + o * nu);
                            (0..3).for_each(|k| sum[k] += c[k]);
                        }
                        sum.map(|v| v / lines.len() as f32)
                    }
                }
            };
            // The two ends first: where they differ too little there is no
            // edge, and the middle is not read. Through turbid water most
            // sharp profiles end so.
            self.profile.clear();
            self.profile.resize(n_samples, [0.0; 3]);
            let quarter = profile_quarter(n_samples);
            for j in (0..quarter).chain(n_samples - quarter..n_samples) {
                self.profile[j] = sample(j);
            }
            let Some(ends) = Ends::contrasted(&self.profile, min_contrast as f32) else {
                continue;
            };
            for j in quarter..n_samples - quarter {
                self.profile[j] = sample(j);
            }
            let Some(Found {
                at_px: s,
                width_px,
                asymmetry_px,
                inside,
                outside,
            }) = edge_in_profile(
                &self.profile,
                ends,
                &mut self.scratch,
                step,
                half,
                window_px,
                reach,
            )
            else {
                continue;
            };
            let (x, y) = at(s);
            let Some(ray) = view.camera.ray(Pixel { u: x, v: y }) else {
                continue;
            };
            self.edges.push(Edge {
                ball,
                side,
                ray,
                width_px,
                reach,
                inside_level: inside.iter().sum(),
                asymmetry_px,
            });
            insides.push(inside);
            outsides.push(outside);
        }
        // An edge whose inside looks more like the background than like the
        // ball is an occluder's or a distractor's.
        if insides.is_empty() {
            return;
        }
        let (ball_colour, background) = (median_colour(&insides), median_colour(&outsides));
        let mut kept = first;
        for (i, &inside) in insides.iter().enumerate() {
            if distance(inside, ball_colour) <= distance(inside, background) {
                self.edges[kept] = self.edges[first + i];
                kept += 1;
            }
        }
        self.edges.truncate(kept);
    }

    /// The pose fitted to the measured edges from `start`, with the robust
    /// loss's outlier cut set from the residuals there.
    fn fit(&self, start: Pose) -> Option<(solver::Solution, Loss)> {
        let problem = EdgeResiduals {
            refiner: self,
            edges: &self.edges,
        };
        // The outlier cut from the residuals' median absolute value.
        let mut residuals = Vec::with_capacity(self.edges.len());
        problem.each(&start, &mut |e, _| residuals.push(e.abs()));
        if residuals.len() < 6 {
            return None;
        }
        let mid = residuals.len() / 2;
        let mad = *residuals.select_nth_unstable_by(mid, f64::total_cmp).1;
        let loss = Loss {
            huber: self.config.huber_px,
            cut: (self.config.outlier_sigmas * 1.4826 * mad).max(self.config.min_outlier_px),
        };
        let solution = solver::minimise(&problem, start, &loss, self.config.iterations)?;
        Some((solution, loss))
    }

    /// Inlier edges per ball and camera at `pose` for the loss's cut.
    fn visibility(&self, pose: &Pose, cut: f64) -> Vec<BallVisibility> {
        let problem = EdgeResiduals {
            refiner: self,
            edges: &self.edges,
        };
        let mut counts = vec![[0usize; 2]; self.balls.len()];
        let mut k = 0;
        problem.each(pose, &mut |e, _| {
            if e.abs() <= cut {
                let edge = &self.edges[k];
                counts[edge.ball][edge.side] += 1;
            }
            k += 1;
        });
        counts
            .iter()
            .zip(&self.reaches)
            .map(|(c, reaches)| BallVisibility {
                edge_share: std::array::from_fn(|s| {
                    c[s] as f64 / normals(&self.config, reaches[s]) as f64
                }),
            })
            .collect()
    }
}

/// A ball as one camera sees it at a pose: its centre in the optical frame,
/// millimetres, the centre's distance, and the sine and angle of its
/// silhouette cone's half-angle.
#[derive(Debug, Clone, Copy)]
struct Placed {
    c: Vector3<f64>,
    dist: f64,
    ratio: f64,
    alpha: f64,
}

/// The found edges' residuals over a pose.
struct EdgeResiduals<'a> {
    refiner: &'a EdgeRefiner,
    edges: &'a [Edge],
}

impl Residuals for EdgeResiduals<'_> {
    fn each(&self, pose: &Pose, sink: &mut dyn FnMut(f64, &Vector6<f64>)) {
        let r = self.refiner;
        // Each ball's offset from the marker's origin and, per camera, its
        // centre in the optical frame with the cone's half-angle: once per
        // ball, not per edge.
        let placed: Vec<(Vector3<f64>, [Placed; 2])> = r
            .balls
            .iter()
            .map(|(m, radius)| {
                let rm = pose.rotation * m;
                let h = rm + pose.translation;
                let cameras = std::array::from_fn(|s| {
                    let view = &r.views[s];
                    let c = view.rotation * h + view.translation;
                    let dist = c.norm();
                    let ratio = (radius / dist).min(1.0 - 1e-12);
                    Placed {
                        c,
                        dist,
                        ratio,
                        alpha: ratio.asin(),
                    }
                });
                (rm, cameras)
            })
            .collect();
        let rows: Vec<(f64, Vector6<f64>)> = self
            .edges
            .iter()
            .map(|edge| {
                let view = &r.views[edge.side];
                let (rm, ref cameras) = placed[edge.ball];
                let Placed {
                    c,
                    dist,
                    ratio,
                    alpha,
                } = cameras[edge.side];
                let radius = r.balls[edge.ball].1;
                let cos = (edge.ray.dot(&c) / dist).clamp(-1.0, 1.0);
                let sin = (1.0 - cos * cos).sqrt().max(1e-12);
                let residual = view.f_px * (cos.acos() - alpha);
                // d θ / d C and d α / d C (θ the ray's angle to the centre,
                // α the cone's half-angle).
                let d_cos = edge.ray / dist - c * (edge.ray.dot(&c) / (dist * dist * dist));
                let d_theta = -d_cos / sin;
                let d_alpha = if r.config.free_outline_size {
                    Vector3::zeros()
                } else {
                    -c * (radius / (dist * dist * dist * (1.0 - ratio * ratio).sqrt()))
                };
                let d_c = (d_theta - d_alpha) * view.f_px;
                // C = R_s (R m + t) + t_s: d C / d δ = R_s, d C / d ω = −R_s [R m]×.
                let d_h = view.to_vehicle * d_c;
                let d_omega = rm.cross(&d_h);
                let j = Vector6::new(d_h.x, d_h.y, d_h.z, d_omega.x, d_omega.y, d_omega.z);
                (residual, j)
            })
            .collect();
        if !r.config.free_outline_size {
            rows.iter().for_each(|(e, j)| sink(*e, j));
            return;
        }
        // Each outline's own size offset, eliminated: the median residual of
        // the ball in that camera is its offset (robust to the outliers), the
        // mean Jacobian its dependence on the pose.
        let mut start = 0;
        let mut scratch = Vec::new();
        while start < rows.len() {
            let key = (self.edges[start].side, self.edges[start].ball);
            let end = start
                + self.edges[start..]
                    .iter()
                    .take_while(|e| (e.side, e.ball) == key)
                    .count();
            let group = &rows[start..end];
            scratch.clear();
            scratch.extend(group.iter().map(|(e, _)| *e));
            let mid = scratch.len() / 2;
            let offset = *scratch.select_nth_unstable_by(mid, f64::total_cmp).1;
            let mean_j = group.iter().map(|(_, j)| j).sum::<Vector6<f64>>() / group.len() as f64;
            for (e, j) in group {
                sink(e - offset, &(j - mean_j));
            }
            start = end;
        }
    }
}

impl Refiner for EdgeRefiner {
    fn refine(&mut self, evidence: &FrameEvidence<'_>, start: &MarkerPose) -> Option<Refined> {
        let images = evidence.images?;
        let mut pose = Pose {
            rotation: start.rotation(),
            translation: start.translation_mm(),
        };
        for _ in 0..self.config.rounds.max(1) {
            self.measure(images, &pose);
            pose = self.fit(pose)?.0.pose;
        }
        // The covariance and visibility from the edges found at the final pose.
        self.measure(images, &pose);
        let (final_fit, loss) = self.fit(pose)?;
        let visibility = self.visibility(&final_fit.pose, loss.cut);
        let seen = visibility.iter().filter(|v| v.visible()).count();
        if seen < 3.min(self.balls.len()) {
            return None;
        }
        let inflation = self.correlation_inflation(&final_fit.pose);
        let refined = MarkerPose::from_parts(final_fit.pose.translation, final_fit.pose.rotation);
        Some(Refined {
            pose: refined,
            uncertainty: Some(PoseUncertainty {
                covariance: final_fit.covariance * inflation
                    + self.model_error(&final_fit.pose, &loss, &final_fit.inverse_hessian),
            }),
            visibility,
        })
    }
}

impl EdgeRefiner {
    /// The covariance of the pose from what the edge model leaves out:
    /// shading, a shadow or a gradient beside an outline move its found
    /// edges more on one side than the other, which shifts the outline's
    /// centre without showing in its residuals (a shift common to all
    /// outlines, as one light gives, is taken up by the pose). Three terms,
    /// each the pose's response `(JᵀWJ)⁻¹ JᵀW` to a shift of the outlines'
    /// centres:
    ///
    /// * **Shading, along the light.** A ball's shaded side meets the
    ///   background with less contrast and its limb darkens, so its edges
    ///   there are read further in: the centre moves along the light's
    ///   direction in the image. That direction is measured per outline as
    ///   the first harmonic of the brightness just inside its edges, whatever
    ///   way the light falls or the camera is mounted (no "up" is assumed),
    ///   and the harmonic's amplitude over its mean is the shading's
    ///   strength `g` in [0, 1] (0 for a ball lit evenly). All outlines move
    ///   together by [`SHADING_COMMON_SHARE`] `· g` of their edges' median
    ///   spread along their light, and each on its own by
    ///   [`SHADING_OWN_SHARE`].
    /// * **The profiles' asymmetry.** Where a sharp edge's steepest fall and
    ///   its half-way crossing disagree, the profile is lopsided; the first
    ///   harmonic of that disagreement round an outline is a centre shift the
    ///   image itself shows, and all outlines move together by
    ///   [`ASYMMETRY_SHARE`] of it.
    /// * **Blurred outlines**, read at a half-way crossing against far ends
    ///   that shading inside the ball moves by pixels: their centres are
    ///   uncertain along u and v by [`BLURRED_COMMON_SHARE`] of their spread
    ///   together and [`BLURRED_OWN_SHARE`] each.
    fn model_error(
        &self,
        pose: &Pose,
        loss: &Loss,
        inverse_hessian: &Matrix6<f64>,
    ) -> Matrix6<f64> {
        let problem = EdgeResiduals {
            refiner: self,
            edges: &self.edges,
        };
        let centres = self.centres(pose);
        let outlines = 2 * self.balls.len();
        // Per outline: JᵀW of a unit shift along u and v, the spreads, and
        // the harmonics of the brightness inside and of the asymmetry.
        let mut pull = vec![[Vector6::<f64>::zeros(); 2]; outlines];
        let mut spreads: Vec<Vec<f64>> = vec![Vec::new(); outlines];
        let mut blurred = vec![false; outlines];
        let mut harmonics = vec![Harmonics::default(); outlines];
        let mut k = 0;
        problem.each(pose, &mut |e, j| {
            let edge = &self.edges[k];
            k += 1;
            let w = loss.weight(e);
            if w == 0.0 {
                return;
            }
            let c = centres[edge.ball][edge.side].normalize();
            // The edge's direction from the outline's centre, in the image's
            // u and v (the optical x and y across the centre's ray).
            let out = edge.ray - c * edge.ray.dot(&c);
            let u = (Vector3::x() - c * c.x).normalize();
            let v = c.cross(&u);
            let norm = out.norm().max(1e-12);
            let (cos, sin) = (out.dot(&u) / norm, out.dot(&v) / norm);
            let o = edge.side * self.balls.len() + edge.ball;
            // A shift of the outline by one pixel along u moves this edge's
            // residual by cos φ pixels.
            pull[o][0] += j * (w * cos);
            pull[o][1] += j * (w * sin);
            spreads[o].push(edge.width_px);
            blurred[o] |= edge.reach == Reach::Blurred;
            harmonics[o].add(cos, sin, edge.inside_level as f64, edge.asymmetry_px);
        });
        let mut covariance = Matrix6::zeros();
        let mut shading = Vector6::<f64>::zeros();
        let mut asymmetry = Vector6::<f64>::zeros();
        let mut blurred_common = [Vector6::<f64>::zeros(); 2];
        for (((pull, spreads), &blurred), harmonics) in
            pull.iter().zip(&mut spreads).zip(&blurred).zip(&harmonics)
        {
            if spreads.is_empty() {
                continue;
            }
            let mid = spreads.len() / 2;
            let spread = *spreads.select_nth_unstable_by(mid, f64::total_cmp).1;
            let spread = spread.max(MIN_SPREAD_PX);
            let moved = pull.map(|p| inverse_hessian * p * spread);
            if blurred {
                for (axis, m) in moved.iter().enumerate() {
                    covariance += m * m.transpose() * BLURRED_OWN_SHARE.powi(2);
                    blurred_common[axis] += m * BLURRED_COMMON_SHARE;
                }
                continue;
            }
            let fit = harmonics.fit();
            match fit.light {
                Some((du, dv, g)) => {
                    let along = moved[0] * du + moved[1] * dv;
                    covariance += along * along.transpose() * SHADING_OWN_SHARE.powi(2);
                    shading += along * (SHADING_COMMON_SHARE * g);
                }
                // No direction to tell: the own share split over u and v.
                None => {
                    for m in &moved {
                        covariance += m * m.transpose() * (0.5 * SHADING_OWN_SHARE.powi(2));
                    }
                }
            }
            let (su, sv) = fit.shift_px;
            asymmetry += inverse_hessian * (pull[0] * su + pull[1] * sv) * ASYMMETRY_SHARE;
        }
        for moved in [shading, asymmetry, blurred_common[0], blurred_common[1]] {
            covariance += moved * moved.transpose();
        }
        covariance
    }

    /// How many normals measure one independent edge: the correlation
    /// length against the spacing of the normals along an outline, the
    /// most of any outline, at least 1.
    fn correlation_inflation(&self, pose: &Pose) -> f64 {
        let cfg = &self.config;
        let centres = self.centres(pose);
        centres
            .iter()
            .zip(&self.balls)
            .zip(&self.reaches)
            .flat_map(|((c, (_, r)), reaches)| {
                (0..2).map(move |s| {
                    let rho = self.views[s].f_px * r / c[s].norm().max(*r);
                    let spacing = std::f64::consts::TAU * rho / normals(cfg, reaches[s]) as f64;
                    // A blurred edge is smoothed over half its profile:
                    // neighbours share that much of the image.
                    let length = match reaches[s] {
                        Reach::Sharp => cfg.correlation_px,
                        Reach::Blurred => cfg
                            .correlation_px
                            .max(0.5 * BLURRED_REACH * cfg.max_search_px),
                    };
                    length / spacing
                })
            })
            .fold(1.0, f64::max)
    }
}

/// The first harmonics round one outline, by least squares over its edges'
/// directions `(cos φ, sin φ)` in the image's u and v: of the brightness
/// just inside the edges (`a₀ + a₁ cos φ + b₁ sin φ`) and of the profiles'
/// asymmetry (whose `cos φ` and `sin φ` terms are the centre shift it
/// implies; its constant term is a size offset, which the fit leaves free).
#[derive(Debug, Clone, Copy, Default)]
struct Harmonics {
    /// Σ bbᵀ over the edges, `b = (1, cos φ, sin φ)`.
    normal: Matrix3<f64>,
    /// Σ b · brightness.
    brightness: Vector3<f64>,
    /// Σ b · asymmetry.
    asymmetry: Vector3<f64>,
}

/// What [`Harmonics::fit`] finds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HarmonicFit {
    /// The direction towards the lit side `(u, v)` and the shading's
    /// strength in [0, 1]; `None` when the brightness shows no direction
    /// (an outline seen over too little of its round, a ball lit evenly).
    light: Option<(f64, f64, f64)>,
    /// The centre shift the asymmetry implies, pixels along u and v.
    shift_px: (f64, f64),
}

impl Harmonics {
    /// Adds an edge in direction `(cos, sin)`.
    fn add(&mut self, cos: f64, sin: f64, brightness: f64, asymmetry_px: f64) {
        let b = Vector3::new(1.0, cos, sin);
        self.normal += b * b.transpose();
        self.brightness += b * brightness;
        self.asymmetry += b * asymmetry_px;
    }

    /// The harmonics; nothing where the directions do not determine them.
    fn fit(&self) -> HarmonicFit {
        let Some(inverse) = self.normal.try_inverse() else {
            return HarmonicFit {
                light: None,
                shift_px: (0.0, 0.0),
            };
        };
        let (b, a) = (inverse * self.brightness, inverse * self.asymmetry);
        let amplitude = b[1].hypot(b[2]);
        let light = (b[0] > 0.0 && amplitude > 0.0).then(|| {
            (
                b[1] / amplitude,
                b[2] / amplitude,
                (amplitude / b[0]).min(1.0),
            )
        });
        HarmonicFit {
            light,
            shift_px: (a[1], a[2]),
        }
    }
}

/// The raw pixel of ray `d` (optical frame), distortion included.
fn project(view: &View, d: &Vector3<f64>) -> Option<Pixel> {
    view.camera
        .project(&crate::geometry::Point::<crate::geometry::Optical>::from_mm(Point3::from(*d)))
}

/// Whether bilinear sampling at `(x, y)` stays on the image.
fn inside_image(image: &RgbImage, (x, y): (f64, f64)) -> bool {
    x >= 0.0 && y >= 0.0 && x < (image.width() - 1) as f64 && y < (image.height() - 1) as f64
}

/// The colour at `(x, y)` (pixel centres at integers) in linear light,
/// interpolated bilinearly; the caller keeps `(x, y)` inside the image.
fn bilinear(image: &RgbImage, linear: &[f32; 256], x: f64, y: f64) -> [f32; 3] {
    // Truncation is the floor here (x, y ≥ 0), without a libm call.
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let w = image.width() as usize;
    let raw = image.as_raw();
    // The two pixels of each row, sliced once: one bounds check a row.
    let row =
        |y: usize| -> &[u8; 6] { raw[(y * w + x0) * 3..][..6].try_into().expect("six bytes") };
    let (a, b) = (row(y0), row(y0 + 1));
    std::array::from_fn(|k| {
        let px = |r: &[u8; 6], i: usize| linear[r[3 * i + k] as usize];
        let top = px(a, 0) * (1.0 - fx) + px(a, 1) * fx;
        let bottom = px(b, 0) * (1.0 - fx) + px(b, 1) * fx;
        top * (1.0 - fy) + bottom * fy
    })
}

/// The sRGB transfer function undone (IEC 61966-2-1: linear below 0.04045,
/// a 2.4 power above), on the 0–255 scale: a lens's blur and a pixel's area
/// mix light, so an edge is half way in linear light, not in the encoded
/// values an 8-bit camera writes.
fn srgb_to_linear() -> [f32; 256] {
    std::array::from_fn(|v| {
        let c = v as f32 / 255.0;
        let l = if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        };
        255.0 * l
    })
}

/// An edge found in a profile, in pixels along the normal from the
/// predicted outline (outward positive).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Found {
    /// Where the edge is.
    at_px: f64,
    /// Its spread (the standard deviation of its blur).
    width_px: f64,
    /// For a sharp edge, where the profile's half-way crossing lies less
    /// `at_px` (the centroid of its steepest fall): 0 for a symmetric
    /// profile, whatever its blur; a shaded inside, a shadow or a gradient
    /// beyond the edge pull the two apart. 0 for a blurred edge, which is
    /// read at its half-way crossing already (its outline's model error is
    /// its own, [`BLURRED_COMMON_SHARE`]).
    asymmetry_px: f64,
    /// The mean colours of the profile's inner and outer quarters.
    inside: [f32; 3],
    outside: [f32; 3],
}

/// The samples of a profile of `n` that each of its ends averages.
fn profile_quarter(n: usize) -> usize {
    (n / 4).max(1)
}

/// A profile's two ends: the mean colours of its inner and outer quarters,
/// their difference and its squared norm.
#[derive(Debug, Clone, Copy)]
struct Ends {
    inside: [f32; 3],
    outside: [f32; 3],
    delta: [f32; 3],
    norm2: f32,
}

impl Ends {
    /// The ends of `profile` (only its quarters are read), `None` where
    /// they differ by less than `min_contrast` levels: no edge there.
    fn contrasted(profile: &[[f32; 3]], min_contrast: f32) -> Option<Ends> {
        let n = profile.len();
        let quarter = profile_quarter(n);
        let mean = |s: &[[f32; 3]]| -> [f32; 3] {
            let k = s.len() as f32;
            std::array::from_fn(|c| s.iter().map(|p| p[c]).sum::<f32>() / k)
        };
        let (inside, outside) = (mean(&profile[..quarter]), mean(&profile[n - quarter..]));
        let delta: [f32; 3] = std::array::from_fn(|c| inside[c] - outside[c]);
        let norm2: f32 = delta.iter().map(|d| d * d).sum();
        if norm2 < min_contrast * min_contrast {
            return None;
        }
        Some(Ends {
            inside,
            outside,
            delta,
            norm2,
        })
    }
}

/// The edge in a profile sampled every `step` pixels from `-half` (inside)
/// to `half` (outside), on the colour projected on the line from the outer
/// quarter's mean to the inner quarter's (0 outside, 1 inside): by
/// [`steepest_fall`] or [`half_way`] as `reach` says, within `window_px`;
/// `ends` are the profile's ([`Ends::contrasted`]). `None` when no edge is
/// found.
fn edge_in_profile(
    profile: &[[f32; 3]],
    Ends {
        inside,
        outside,
        delta,
        norm2,
    }: Ends,
    scratch: &mut ProfileScratch,
    step: f64,
    half: f64,
    window_px: f64,
    reach: Reach,
) -> Option<Found> {
    let level = |p: &[f32; 3]| -> f32 {
        (0..3).map(|c| (p[c] - outside[c]) * delta[c]).sum::<f32>() / norm2
    };
    let ProfileScratch {
        levels,
        derived,
        sorted,
    } = scratch;
    levels.clear();
    levels.extend(profile.iter().map(level));
    let (at_px, width_px, other) = match reach {
        Reach::Sharp => {
            let (s, width) = steepest_fall(levels, derived, sorted, step, half, window_px)?;
            (
                s,
                width,
                crossing_nearest(levels, step, half, s).map(|(x, _)| x),
            )
        }
        Reach::Blurred => {
            let (s, width) = half_way(levels, derived, step, half, window_px)?;
            (s, width, None)
        }
    };
    Some(Found {
        at_px,
        width_px,
        asymmetry_px: other.map_or(0.0, |o| o - at_px),
        inside,
        outside,
    })
}

/// Where `levels` (sampled every `step` from `-half`) fall through one half,
/// the crossing nearest `s` (the first of equally near ones), with the fall
/// across it.
fn crossing_nearest(levels: &[f32], step: f64, half: f64, s: f64) -> Option<(f64, f32)> {
    let mut best: Option<(f64, f32)> = None;
    for (x, fall) in half_crossings(levels, step, half) {
        if best.is_none_or(|(y, _)| (x - s).abs() < (y - s).abs()) {
            best = Some((x, fall));
        }
    }
    best
}

/// Every place where `levels` (sampled every `step` from `-half`) fall
/// through one half, interpolated between samples, with the fall across it.
fn half_crossings(levels: &[f32], step: f64, half: f64) -> impl Iterator<Item = (f64, f32)> + '_ {
    levels.windows(2).enumerate().filter_map(move |(i, pair)| {
        let (a, b) = (pair[0] - 0.5, pair[1] - 0.5);
        (a >= 0.0 && b < 0.0).then(|| (-half + (i as f64 + (a / (a - b)) as f64) * step, a - b))
    })
}

/// A sharp edge: the centroid of the level's fall over a window around its
/// steepest point, above the profile's slow slope (shading inside the ball,
/// a gradient in the water). For a symmetric blur it is the edge, wherever
/// in the window the steepest sample happens to lie; the fall's standard
/// deviation about it is the edge's spread.
/// `fall` and `sorted` are scratch.
fn steepest_fall(
    levels: &[f32],
    fall: &mut Vec<f32>,
    sorted: &mut Vec<f32>,
    step: f64,
    half: f64,
    window_px: f64,
) -> Option<(f64, f64)> {
    // The fall between neighbouring samples, at their middle.
    fall.clear();
    fall.extend(levels.windows(2).map(|w| w[0] - w[1]));
    let (peak, &top) = fall.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if top <= 0.0 {
        return None;
    }
    let window = (window_px / step).round() as usize;
    let (lo, hi) = (
        peak.saturating_sub(window),
        (peak + window).min(fall.len() - 1),
    );
    sorted.clear();
    sorted.extend_from_slice(fall);
    let mid = sorted.len() / 2;
    let slope = sorted
        .select_nth_unstable_by(mid, f32::total_cmp)
        .1
        .max(0.0);
    let (mut sum, mut moment, mut second) = (0.0f64, 0.0f64, 0.0f64);
    for (j, &g) in fall.iter().enumerate().take(hi + 1).skip(lo) {
        let g = (g - slope).max(0.0) as f64;
        let s = -half + (j as f64 + 0.5) * step;
        sum += g;
        moment += g * s;
        second += g * s * s;
    }
    (sum > 0.0).then(|| {
        let mean = moment / sum;
        (mean, (second / sum - mean * mean).max(0.0).sqrt())
    })
}

/// A blurred edge, where single samples are noise: the level smoothed over
/// `window_px`, and where it crosses half way from the ball down to the
/// background, nearest the predicted edge; the spread from the slope there
/// (a Gaussian blur of a step of height 1 falls by `1/(σ√(2π))` per pixel
/// at its middle). `smooth` is scratch.
fn half_way(
    levels: &[f32],
    smooth: &mut Vec<f32>,
    step: f64,
    half: f64,
    window_px: f64,
) -> Option<(f64, f64)> {
    let w = ((0.5 * window_px / step).round() as usize).max(1);
    let n = levels.len();
    smooth.clear();
    smooth.extend((0..n).map(|j| {
        let (lo, hi) = (j.saturating_sub(w), (j + w).min(n - 1));
        levels[lo..=hi].iter().sum::<f32>() / (hi - lo + 1) as f32
    }));
    let (s, fall) = crossing_nearest(smooth, step, half, 0.0)?;
    let slope = fall as f64 / step;
    let width = 1.0 / (slope * (std::f64::consts::TAU).sqrt());
    Some((s, width.min(half)))
}

/// The buffers of [`edge_in_profile`]: the profile's levels, what is derived
/// from them (the falls, or the smoothed levels) and a copy to select in.
#[derive(Debug, Clone, Default)]
struct ProfileScratch {
    levels: Vec<f32>,
    derived: Vec<f32>,
    sorted: Vec<f32>,
}

/// The per-channel median of colours.
fn median_colour(colours: &[[f32; 3]]) -> [f32; 3] {
    let mut channel = Vec::with_capacity(colours.len());
    std::array::from_fn(|k| {
        channel.clear();
        channel.extend(colours.iter().map(|c| c[k]));
        let mid = channel.len() / 2;
        *channel.select_nth_unstable_by(mid, f32::total_cmp).1
    })
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_blurred_step_is_found_between_samples() {
        // A ball colour giving way to water over a ramp centred at +0.3 px.
        let (ball, water) = ([200.0f32, 40.0, 40.0], [40.0f32, 90.0, 120.0]);
        let half = 4.0;
        let step = 0.5;
        let profile: Vec<[f32; 3]> = (0..17)
            .map(|j| {
                let s = -half + j as f64 * step;
                let t = ((s - 0.3) / 2.0 + 0.5).clamp(0.0, 1.0) as f32;
                std::array::from_fn(|k| ball[k] * (1.0 - t) + water[k] * t)
            })
            .collect();
        let mut scratch = ProfileScratch::default();
        let Found {
            at_px: s,
            width_px: width,
            asymmetry_px,
            inside,
            ..
        } = edge_in_profile(
            &profile,
            Ends::contrasted(&profile, 6.0).unwrap(),
            &mut scratch,
            step,
            half,
            EDGE_WINDOW_PX,
            Reach::Sharp,
        )
        .unwrap();
        assert!((s - 0.3).abs() < 1e-6, "edge at {s}");
        // A 2 px linear ramp: its fall's standard deviation is 2/√12.
        assert!((width - 2.0 / 12f64.sqrt()).abs() < 0.1, "spread {width}");
        // Symmetric: its half-way crossing is its centroid.
        assert!(asymmetry_px.abs() < 1e-6, "asymmetry {asymmetry_px}");
        assert_eq!(inside, ball);
        // Flat: no edge.
        let flat = vec![water; 17];
        assert!(Ends::contrasted(&flat, 6.0).is_none());
    }
}
