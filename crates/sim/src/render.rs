//! A ray-casting renderer of the docking scene for any calibrated rig.
//!
//! Each pixel's ray (lens distortion included) is cast into the scene: the
//! marker's shaded balls in front of the docking-station panel with its Ø130 mm
//! hole (section 6.1.1), lit by the scene's [`Lighting`], seen through its
//! [`Medium`] and recorded by a sensor with gamma and Gaussian noise. Ball edges
//! are anti-aliased by their exact coverage of the pixel, so that the images
//! have the sub-pixel edge information a real camera gives.
//!
//! [`Renderer::render_scene`] draws a [`FrameScene`] instead: the frame's own
//! station and light, objects in the water composited with the balls by
//! distance, the panel's finish, particles, and the sensor's shot noise,
//! motion blur and JPEG compression.
//!
//! Where the time goes, and why the loops look as they do. The background
//! behind the balls and objects (the panel, the hole's cavity, open water)
//! is a smooth function of the pixel wherever one surface fills a region:
//! a plane lit by a distant sun, attenuated with a range that varies
//! slowly. So it is shaded exactly only at the corners of 16-px
//! [`blocks`] and interpolated bilinearly inside a block whose every ray
//! provably meets the same surface (the corners' footprint on the panel's
//! plane, widened by what lens distortion can add, lies wholly on the
//! panel clear of the hole, wholly in the hole, or wholly off the panel)
//! and where the interpolation at the block's centre is within 10⁻³
//! (relative; ≤ 0.12 digital numbers after the gamma) of the exact value
//! there; a block that fails is tried again as four 8-px quarters, and a
//! quarter that fails too is shaded exactly. So are, everywhere, the
//! pixels under a lamp (its cone's edge), on a panel with a finish
//! (texture, fouling, caustics) and of rays the lens model lacks.
//! Measured against exact shading on the docking scene at four poses,
//! three waters and both the docking and the paper's rig, the
//! interpolated background is off by at most 0.06 digital numbers before
//! noise (a test checks ≤ 0.1, against the noise σ of 2).
//! Each pixel's range, which the forward-scatter blur reads, is
//! exact everywhere (one division on the panel). The balls and objects are
//! composited over the background exactly: a row is shaded in passes, and
//! only the pixels of screen tiles whose cone of rays can meet a ball or an
//! object test it ([`tiles`]). The sensor's gamma is a table that defers to
//! `powf` wherever the two could round to different digital numbers; the
//! water's exponentials and blur are the fast forms of [`crate::water`].

use image::RgbImage;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::extras::{
    CameraShape, FrameScene, Hit, PanelFinish, Particle, SceneObject, SensorEffects,
};
use crate::lighting::{CameraLights, Lighting};
use crate::scene::{SceneConfig, Station};
use crate::water::{Medium, Radiance, RadianceImage, Ray, WaterConfig};
use seadock_core::camera::{Camera, Pixel, Side, StereoRig};
use seadock_core::geometry::{Marker, MarkerPose, Optical, Point};
use seadock_core::marker::MarkerModel;

mod blocks;
mod sensor;
mod tiles;
use blocks::{Blocks, lerp};
use sensor::{Transfer, sensor};
use tiles::{TILE_PX, Tiles, may_meet};

/// What to render besides the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Standard deviation of the sensor noise, 8-bit digital numbers.
    pub noise_sigma_dn: f32,
    /// Exposure: radiance is multiplied by this before the sensor's gamma.
    pub exposure: f32,
    /// Whether the marker's balls are in the scene (false for negative tests).
    pub show_marker: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            noise_sigma_dn: 2.0,
            exposure: 1.0,
            show_marker: true,
        }
    }
}

/// What can go wrong rendering a [`FrameScene`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The JPEG quality is outside 1–100.
    #[error("JPEG quality {0}: must be 1 to 100")]
    JpegQuality(u8),
    /// The JPEG codec failed on the image.
    #[error("JPEG at quality {quality}: {message}")]
    Jpeg {
        /// The quality asked for.
        quality: u8,
        /// What the codec said.
        message: String,
    },
}

/// A rendered stereo pair.
#[derive(Debug, Clone)]
pub struct StereoPair {
    /// The left camera's raw image.
    pub left: RgbImage,
    /// The right camera's raw image.
    pub right: RgbImage,
}

const DIFFUSE: f32 = 0.85;
const SPECULAR: f32 = 0.30;
const SHININESS: i32 = 32;
/// Cavity depth behind the hole's rim, mm.
const HOLE_DEPTH_MM: f32 = 200.0;
const HOLE_ALBEDO: f32 = 0.02;
/// Highlight strength of the frame's objects: wet paint and fish scales.
const OBJECT_SPECULAR: f32 = 0.2;
/// A focal length so long that a hit's anti-aliasing is a step: whether the
/// ray itself meets a shape.
const SHARP_FOCAL_PX: f32 = 1e7;

/// Renders stereo pairs of the scene for one rig, marker, station, lighting
/// and water medium `M`: by default the built-in water a [`SceneConfig`]
/// chooses, any [`Medium`] through [`Renderer::with_medium`]. The medium is a
/// type parameter rather than a trait object so that its optics inline into
/// the per-pixel loop (a third of the render time otherwise).
///
/// ```
/// use seadock_core::{camera::{Side, StereoRig}, geometry::MarkerPose, marker::MarkerModel};
/// use seadock_sim::{RenderOptions, Renderer, SceneConfig};
/// let renderer = Renderer::new(StereoRig::paper(), MarkerModel::default(), &SceneConfig::default());
/// let pose = MarkerPose::from_parts(nalgebra::Vector3::new(600.0, 0.0, 0.0), Default::default());
/// let pair = renderer.render(&pose, &RenderOptions::default(), 7);
/// assert_eq!(pair.left.dimensions(), (640, 480));
/// assert_eq!(pair.left, renderer.render_side(Side::Left, &pose, &RenderOptions::default(), 7));
/// ```
pub struct Renderer<M: Medium = WaterConfig> {
    rig: StereoRig,
    marker: MarkerModel,
    station: Station,
    lighting: Lighting,
    medium: M,
    /// Per camera, per pixel: the unit ray in the optical frame (NaN where the
    /// distortion model cannot be inverted).
    rays: [Vec<[f32; 3]>; 2],
    /// Per camera, its screen tiles as cones of those rays.
    tiles: [Tiles; 2],
    /// Per camera, its blocks whose background may be interpolated.
    blocks: [Blocks; 2],
    albedo: Vec<Radiance>,
    transfer: Transfer,
}

/// What one frame draws: the station and light, and the extras of a
/// [`FrameScene`] (none for [`Renderer::render`]).
#[derive(Clone, Copy)]
struct View<'a> {
    station: &'a Station,
    lighting: &'a Lighting,
    objects: &'a [SceneObject],
    finish: Option<&'a PanelFinish>,
    particles: &'a [Particle],
    sensor: Option<&'a SensorEffects>,
}

/// The scene as one camera sees it for one pose, in its optical frame.
struct CameraScene<'a, V> {
    station: Station,
    lighting: &'a Lighting,
    finish: Option<PanelFinish>,
    /// The frame's objects in this camera's frame, with their albedo.
    objects: Vec<(CameraShape, Radiance)>,
    /// Ball centre, radius, albedo; farthest first, for compositing.
    balls: Vec<([f32; 3], f32, Radiance)>,
    panel_normal: Vector3<f32>,
    panel_k: f32,
    /// Optical → Σ_M rotation and the marker origin in the optical frame.
    to_marker: Matrix3<f32>,
    marker_origin: Vector3<f32>,
    /// Optical → Σ_H rotation and the optical centre in Σ_H, for the rays the
    /// medium is asked about.
    to_vehicle: Matrix3<f32>,
    origin_h: Vector3<f32>,
    /// The medium's [`Medium::view`] from `origin_h`.
    water: V,
    lights: CameraLights,
    focal_px: f32,
}

impl<V> CameraScene<'_, V> {
    /// The ray along unit `d` (optical frame) from the camera, in Σ_H.
    #[inline]
    fn ray(&self, d: &Vector3<f32>) -> Ray {
        Ray {
            origin_mm: self.origin_h,
            direction: self.to_vehicle * d,
        }
    }

    /// Whether a ray of a tile with `masks` ([`Tiles::masks`] of the balls
    /// and of the objects) may meet any ball or object.
    #[inline]
    fn may_meet_any(&self, (balls, objects): (u64, u64)) -> bool {
        balls != 0 || objects != 0 || self.balls.len() > 64 || self.objects.len() > 64
    }
}

impl Renderer {
    /// A renderer of `scene`; precomputes every pixel's ray of both cameras.
    pub fn new(rig: StereoRig, marker: MarkerModel, scene: &SceneConfig) -> Self {
        Self::with_medium(
            rig,
            marker,
            scene.station,
            scene.lighting.clone(),
            scene.water.resolve(),
        )
    }
}

impl<M: Medium> Renderer<M> {
    /// A renderer through a medium of one's own (one that no [`SceneConfig`]
    /// names yet); precomputes every pixel's ray of both cameras.
    pub fn with_medium(
        rig: StereoRig,
        marker: MarkerModel,
        station: Station,
        lighting: Lighting,
        medium: M,
    ) -> Self {
        let rays = Side::BOTH.map(|side| {
            let cam = rig.camera(side);
            let mut rays = Vec::with_capacity(cam.width() as usize * cam.height() as usize);
            for v in 0..cam.height() {
                for u in 0..cam.width() {
                    let ray = cam.ray(Pixel {
                        u: u as f64,
                        v: v as f64,
                    });
                    rays.push(ray.map_or([f32::NAN; 3], |r| [r.x as f32, r.y as f32, r.z as f32]));
                }
            }
            rays
        });
        let albedo = marker
            .balls()
            .iter()
            .map(|b| albedo_of_hue(b.hue.hue_deg))
            .collect();
        let tiles = Side::BOTH
            .map(|side| Tiles::new(&rays[side as usize], rig.camera(side).width() as usize));
        let blocks = Side::BOTH
            .map(|side| Blocks::new(&rays[side as usize], rig.camera(side).width() as usize));
        Renderer {
            rig,
            marker,
            station,
            lighting,
            medium,
            rays,
            tiles,
            blocks,
            albedo,
            transfer: Transfer::new(),
        }
    }

    /// The rig rendered for.
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// The marker rendered.
    pub fn marker(&self) -> &MarkerModel {
        &self.marker
    }

    /// Both cameras' images of the marker at `pose` (Σ_M in Σ_H); the noise is
    /// drawn from `seed`, so the same seed gives the same pixels.
    pub fn render(&self, pose: &MarkerPose, options: &RenderOptions, seed: u64) -> StereoPair {
        StereoPair {
            left: self.render_side(Side::Left, pose, options, seed),
            right: self.render_side(Side::Right, pose, options, seed),
        }
    }

    /// One camera's image.
    pub fn render_side(
        &self,
        side: Side,
        pose: &MarkerPose,
        options: &RenderOptions,
        seed: u64,
    ) -> RgbImage {
        self.draw(side, pose, options, &self.default_view(), seed)
    }

    /// Both cameras' images of the marker at `pose` in the scene `frame`
    /// (its station, light and extras instead of the renderer's own, the
    /// water unchanged); noise from `seed`. A [`FrameScene::plain`] of the
    /// renderer's scene gives [`Renderer::render`]'s pixels.
    ///
    /// ```
    /// use seadock_core::{camera::StereoRig, geometry::MarkerPose, marker::MarkerModel};
    /// use seadock_sim::{FrameScene, RenderOptions, Renderer, SceneConfig};
    /// let scene = SceneConfig::default();
    /// let renderer = Renderer::new(StereoRig::paper(), MarkerModel::default(), &scene);
    /// let pose = MarkerPose::from_parts(nalgebra::Vector3::new(600.0, 0.0, 0.0), Default::default());
    /// let options = RenderOptions::default();
    /// let pair = renderer.render_scene(&pose, &options, &FrameScene::plain(&scene), 3).unwrap();
    /// assert_eq!(pair.right, renderer.render(&pose, &options, 3).right);
    /// ```
    pub fn render_scene(
        &self,
        pose: &MarkerPose,
        options: &RenderOptions,
        frame: &FrameScene,
        seed: u64,
    ) -> Result<StereoPair, RenderError> {
        let view = View {
            station: &frame.station,
            lighting: &frame.lighting,
            objects: &frame.objects,
            finish: frame.panel_finish.as_ref(),
            particles: &frame.particles,
            sensor: frame.sensor.as_ref(),
        };
        let [left, right] = Side::BOTH.map(|side| self.draw(side, pose, options, &view, seed));
        let quality = frame.sensor.and_then(|s| s.jpeg_quality);
        Ok(match quality {
            Some(q) => StereoPair {
                left: jpeg_round_trip(&left, q)?,
                right: jpeg_round_trip(&right, q)?,
            },
            None => StereoPair { left, right },
        })
    }

    /// The share of each ball (marker order) that the frame's objects hide
    /// from the camera that sees the most of it hidden: 0 for a ball in full
    /// view, 1 for one wholly behind an occluder. Sampled on a grid of rays
    /// across each ball's disc as seen from each camera.
    pub fn occluded_fraction(&self, pose: &MarkerPose, frame: &FrameScene) -> Vec<f64> {
        const GRID: i32 = 12;
        let mut worst = vec![0.0f64; self.marker.balls().len()];
        for side in Side::BOTH {
            let to_cam = self.rig.camera_from_vehicle(side) * *pose;
            let objects = camera_objects(&frame.objects, &to_cam);
            for (ball, worst) in self.marker.balls().iter().zip(&mut worst) {
                let c = to_cam.apply(&ball.center).mm().coords.cast::<f32>();
                let r = ball.radius_mm() as f32;
                let view = c.normalize();
                let e1 = view.cross(&Vector3::y()).normalize();
                let e2 = view.cross(&e1);
                let (mut seen, mut hidden) = (0u32, 0u32);
                for i in -GRID..=GRID {
                    for j in -GRID..=GRID {
                        let (a, b) = (i as f32 / GRID as f32, j as f32 / GRID as f32);
                        if a * a + b * b > 0.95 {
                            continue;
                        }
                        // A point just inside the ball's silhouette.
                        let d = (c + (e1 * a + e2 * b) * r).normalize();
                        let Some(at) = sphere_distance(&d, &c, r) else {
                            continue;
                        };
                        seen += 1;
                        let blocked = objects
                            .iter()
                            .any(|(s, _)| s.hit(&d, SHARP_FOCAL_PX).is_some_and(|h| h.t < at));
                        hidden += blocked as u32;
                    }
                }
                if seen > 0 {
                    *worst = worst.max(hidden as f64 / seen as f64);
                }
            }
        }
        worst
    }

    fn default_view(&self) -> View<'_> {
        View {
            station: &self.station,
            lighting: &self.lighting,
            objects: &[],
            finish: None,
            particles: &[],
            sensor: None,
        }
    }

    /// One camera's image of `view`, before any JPEG compression.
    fn draw(
        &self,
        side: Side,
        pose: &MarkerPose,
        options: &RenderOptions,
        view: &View<'_>,
        seed: u64,
    ) -> RgbImage {
        let scene = self.camera_scene(side, pose, options, view);
        let mut radiance = self.shade_image(side, &scene, true);
        self.medium
            .across_pixels(self.rig.camera(side), &mut radiance);
        self.draw_particles(side, &scene, view.particles, &mut radiance);
        let mut full_well = None;
        if let Some(effects) = view.sensor {
            if effects.motion_blur_px > 0.0 {
                motion_blur(
                    &mut radiance,
                    effects.motion_blur_px,
                    effects.motion_angle_deg,
                );
            }
            full_well = Some(effects.full_well_electrons.max(1.0));
        }
        sensor(
            &radiance,
            &self.transfer,
            options,
            full_well,
            seed ^ (side as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        )
    }

    /// The radiance image of one camera's `scene` and each pixel's range,
    /// before the medium's effects across pixels: the background (panel or
    /// open water) of every pixel, interpolated inside the blocks that
    /// [`Renderer::smooth_blocks`] proves smooth where `interpolate` is set
    /// (exact everywhere otherwise), then the balls and objects composited
    /// over it, exactly, in the tiles that may meet them.
    fn shade_image(
        &self,
        side: Side,
        scene: &CameraScene<'_, M::View>,
        interpolate: bool,
    ) -> RadianceImage {
        let cam = self.rig.camera(side);
        let (w, h) = (cam.width(), cam.height());
        let rays = &self.rays[side as usize];
        let tiles = &self.tiles[side as usize];
        let blocks = &self.blocks[side as usize];
        // Which balls and objects each tile's rays may meet.
        let reach: Vec<_> = scene
            .balls
            .iter()
            .map(|(c, r, _)| {
                let c = Vector3::from(*c);
                (c, r + 0.5 * c.norm() / scene.focal_px)
            })
            .collect();
        let ball_masks = tiles.masks(&reach);
        let reach: Vec<_> = scene
            .objects
            .iter()
            .map(|(s, _)| s.reach(scene.focal_px))
            .collect();
        let object_masks = tiles.masks(&reach);
        let (corners, plans) = if interpolate {
            self.smooth_blocks(scene, rays, blocks, w as usize)
        } else {
            (Vec::new(), Vec::new())
        };
        let nu = blocks.us.len();
        let mut radiance = RadianceImage {
            width: w,
            height: h,
            radiance: vec![[0.0; 3]; rays.len()],
            distance_mm: vec![f32::INFINITY; rays.len()],
        };
        radiance
            .radiance
            .par_chunks_mut(w as usize)
            .zip(radiance.distance_mm.par_chunks_mut(w as usize))
            .zip(rays.par_chunks(w as usize))
            .enumerate()
            .for_each_init(
                || (Vec::with_capacity(scene.objects.len()), Vec::new()),
                |(hits, panel), (v, ((rad, dist), rays))| {
                    // What lies behind everything, the panel or open water:
                    // interpolated in a smooth block, else exactly, a
                    // stretch of the row at a time.
                    let mut exact = |rad: &mut [Radiance], dist: &mut [f32], from, to| {
                        self.backgrounds(
                            scene,
                            &rays[from..to],
                            &mut rad[from..to],
                            &mut dist[from..to],
                            panel,
                        )
                    };
                    if plans.is_empty() {
                        exact(rad, dist, 0, rays.len());
                    } else {
                        let j = blocks.row_of(v);
                        let (v0, v1) = (blocks.vs[j], blocks.vs[j + 1]);
                        let across = blocks.across();
                        for i in 0..across {
                            let (u0, u1) = (blocks.us[i], blocks.us[i + 1]);
                            // The last block owns the last column too.
                            let end = if i + 1 == across { u1 + 1 } else { u1 };
                            let fill = |rad: &mut [Radiance],
                                        dist: &mut [f32],
                                        four: [&Corner; 4],
                                        (va, vb),
                                        (ua, ub),
                                        to| {
                                let fv = (v - va) as f32 / (vb - va) as f32;
                                let left = lerp(four[0].radiance, four[2].radiance, fv);
                                let right = lerp(four[1].radiance, four[3].radiance, fv);
                                // Along the row by a running fraction: no
                                // division or integer conversion per pixel.
                                let (step, mut fu) = (1.0 / (ub - ua) as f32, 0.0f32);
                                for r in &mut rad[ua..to] {
                                    *r = lerp(left, right, fu);
                                    fu += step;
                                }
                                let behind = four[0].behind;
                                scene.behind_distances(behind, &rays[ua..to], &mut dist[ua..to]);
                            };
                            match &plans[j * across + i] {
                                Plan::Exact => exact(rad, dist, u0, end),
                                Plan::Smooth => {
                                    let at = |ci: usize, cj: usize| &corners[cj * nu + ci];
                                    let four =
                                        [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
                                    fill(rad, dist, four, (v0, v1), (u0, u1), end);
                                }
                                Plan::Split(split) => {
                                    let (um, vm) = ((u0 + u1) / 2, (v0 + v1) / 2);
                                    let b = (v >= vm) as usize;
                                    let rows = [(v0, vm), (vm, v1)][b];
                                    for (a, (cols, to)) in
                                        [((u0, um), um), ((um, u1), end)].into_iter().enumerate()
                                    {
                                        if split.smooth[b * 2 + a] {
                                            fill(rad, dist, split.four(a, b), rows, cols, to);
                                        } else {
                                            exact(rad, dist, cols.0, to);
                                        }
                                    }
                                }
                            }
                        }
                    }
                    // Then the balls and objects, a tile's stretch of the row
                    // at a time where the tile may meet some.
                    for from in (0..rays.len()).step_by(TILE_PX) {
                        let tile = tiles.index(from, v);
                        let masks = (ball_masks[tile], object_masks[tile]);
                        if !scene.may_meet_any(masks) {
                            continue;
                        }
                        let to = (from + TILE_PX).min(rays.len());
                        for ((r, d), ray) in rad[from..to]
                            .iter_mut()
                            .zip(&mut dist[from..to])
                            .zip(&rays[from..to])
                        {
                            (*r, *d) =
                                self.shade(scene, Vector3::from(*ray), (*r, *d), masks, hits);
                        }
                    }
                },
            );
        radiance
    }

    /// The background of a stretch of pixels, exactly, into `rad` and
    /// `dist`; `panel` is scratch space.
    fn backgrounds(
        &self,
        scene: &CameraScene<'_, M::View>,
        rays: &[[f32; 3]],
        rad: &mut [Radiance],
        dist: &mut [f32],
        panel: &mut Vec<Option<(Radiance, f32, f32)>>,
    ) {
        // The panel first: a short loop whose pixels the processor
        // overlaps, where inside the long one below it waited on each
        // pixel's division.
        panel.clear();
        panel.extend(rays.iter().map(|ray| {
            let d = Vector3::from(*ray);
            d.x.is_finite().then(|| self.panel_hit(scene, d)).flatten()
        }));
        for (((r, d), ray), panel) in rad.iter_mut().zip(dist.iter_mut()).zip(rays).zip(&*panel) {
            (*r, *d) = self.background(scene, Vector3::from(*ray), *panel);
        }
    }

    /// Each block corner's background, exactly, and per block (row by
    /// row) how its background is shaded: never interpolated under a lamp
    /// (its cone's edge may cross a block); interpolated from its corners
    /// where [`CameraScene::one_surface`] and [`interpolates`] say so;
    /// exactly where all four corners see a finished panel (or have no
    /// ray); else split into four quarters with corners of their own, each
    /// interpolated where it passes the same tests (the quarter's slack
    /// twice the block's: its rays stray from the block's interpolation and
    /// so do its corners), the others exact.
    fn smooth_blocks(
        &self,
        scene: &CameraScene<'_, M::View>,
        rays: &[[f32; 3]],
        blocks: &Blocks,
        width: usize,
    ) -> (Vec<Corner>, Vec<Plan>) {
        let (across, down) = (blocks.across(), blocks.down());
        if !scene.lighting.lamps.is_empty() || across == 0 || down == 0 {
            return (Vec::new(), Vec::new());
        }
        let nu = blocks.us.len();
        let at_pixel = |u: usize, v: usize| self.corner(scene, Vector3::from(rays[v * width + u]));
        let corners: Vec<Corner> = blocks
            .vs
            .par_iter()
            .flat_map_iter(|&v| blocks.us.iter().map(move |&u| at_pixel(u, v)))
            .collect();
        let plans = (0..across * down)
            .into_par_iter()
            .map(|b| {
                let (i, j) = (b % across, b / across);
                let at = |ci: usize, cj: usize| &corners[cj * nu + ci];
                let four = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
                let (u0, u1, v0, v1) = (
                    blocks.us[i],
                    blocks.us[i + 1],
                    blocks.vs[j],
                    blocks.vs[j + 1],
                );
                let slack = blocks.slack(i, j);
                // A finished panel everywhere (or no rays): nothing to try.
                if four.iter().all(|c| c.behind == Behind::Unknown) {
                    return Plan::Exact;
                }
                let (um, vm) = ((u0 + u1) / 2, (v0 + v1) / 2);
                let centre = at_pixel(um, vm);
                if scene.one_surface(four, slack) && interpolates(four, (u0, u1, v0, v1), &centre) {
                    return Plan::Smooth;
                }
                if u1 - u0 < 4 || v1 - v0 < 4 || !slack.is_finite() {
                    return Plan::Exact;
                }
                let mut split = Split {
                    corners: [
                        *four[0],
                        at_pixel(um, v0),
                        *four[1],
                        at_pixel(u0, vm),
                        centre,
                        at_pixel(u1, vm),
                        *four[2],
                        at_pixel(um, v1),
                        *four[3],
                    ],
                    smooth: [false; 4],
                };
                for q in 0..4 {
                    let (a, b) = (q % 2, q / 2);
                    let cols = [(u0, um), (um, u1)][a];
                    let rows = [(v0, vm), (vm, v1)][b];
                    let quarter = split.four(a, b);
                    let mid = at_pixel((cols.0 + cols.1) / 2, (rows.0 + rows.1) / 2);
                    split.smooth[q] = scene.one_surface(quarter, 2.0 * slack)
                        && interpolates(quarter, (cols.0, cols.1, rows.0, rows.1), &mid);
                }
                if split.smooth.iter().any(|&s| s) {
                    Plan::Split(Box::new(split))
                } else {
                    Plan::Exact
                }
            })
            .collect();
        (corners, plans)
    }

    /// The background along unit `d` (optical frame), exactly, with what
    /// it is and where the ray meets the panel's plane.
    fn corner(&self, scene: &CameraScene<'_, M::View>, d: Vector3<f32>) -> Corner {
        if !d.x.is_finite() {
            return Corner {
                radiance: [0.0; 3],
                behind: Behind::Unknown,
                ray: d,
                on_plane: None,
            };
        }
        let hit = scene.plane_hit(&d);
        let region = hit.map(|(_, q)| scene.region(&q));
        let behind = match region {
            None | Some(Region::Outside) => Behind::Open,
            Some(Region::Hole) => Behind::Hole,
            Some(Region::Panel) if scene.finish.is_none() => Behind::Panel,
            Some(Region::Panel) => Behind::Unknown,
        };
        let panel = Self::panel_at(scene, hit);
        Corner {
            radiance: self.background(scene, d, panel).0,
            behind,
            ray: d,
            on_plane: hit.map(|(_, q)| [q.y, q.z]),
        }
    }

    /// Composites each particle's speck over the pixels it covers where it
    /// is nearer than the surface they see.
    fn draw_particles(
        &self,
        side: Side,
        scene: &CameraScene<'_, M::View>,
        particles: &[Particle],
        image: &mut RadianceImage,
    ) {
        let cam: &Camera = self.rig.camera(side);
        let from_vehicle = self.rig.camera_from_vehicle(side);
        let (w, h) = (image.width as i64, image.height as i64);
        for p in particles {
            let [x, y, z] = p.position_mm.map(f64::from);
            let at: Point<Optical> = from_vehicle.apply(&Point::new(x, y, z));
            let range = at.mm().coords.norm() as f32;
            let Some(px) = cam.project(&at) else {
                continue;
            };
            if at.mm().z <= 0.0 {
                continue;
            }
            let r_px = p.radius_mm * scene.focal_px / at.mm().z as f32;
            // A speck smaller than a pixel covers its area's share of one.
            let peak = (2.0 * r_px).powi(2).min(1.0);
            let reach = r_px.max(0.5) + 1.0;
            let direction = scene.to_vehicle * (at.mm().coords.cast::<f32>() / range);
            let ray = Ray {
                origin_mm: scene.origin_h,
                direction,
            };
            let speck = self
                .medium
                .path_from(&scene.water, &ray, range, scene.lighting)
                .seen(p.radiance);
            let (u0, u1) = (
                (px.u - reach as f64).floor() as i64,
                (px.u + reach as f64).ceil() as i64,
            );
            let (v0, v1) = (
                (px.v - reach as f64).floor() as i64,
                (px.v + reach as f64).ceil() as i64,
            );
            for v in v0.max(0)..=v1.min(h - 1) {
                for u in u0.max(0)..=u1.min(w - 1) {
                    let dist = ((u as f64 - px.u).hypot(v as f64 - px.v)) as f32;
                    let cover = peak * (r_px.max(0.5) + 0.5 - dist).clamp(0.0, 1.0);
                    let i = (v * w + u) as usize;
                    if cover <= 0.0 || image.distance_mm[i] <= range {
                        continue;
                    }
                    let r = &mut image.radiance[i];
                    for ch in 0..3 {
                        r[ch] = cover * speck[ch] + (1.0 - cover) * r[ch];
                    }
                }
            }
        }
    }

    fn camera_scene<'a>(
        &self,
        side: Side,
        pose: &MarkerPose,
        options: &RenderOptions,
        view: &View<'a>,
    ) -> CameraScene<'a, M::View> {
        let to_cam = self.rig.camera_from_vehicle(side) * *pose;
        let f32v = |p: Point<seadock_core::geometry::Optical>| {
            [p.mm().x as f32, p.mm().y as f32, p.mm().z as f32]
        };
        let mut balls: Vec<([f32; 3], f32, Radiance)> = if options.show_marker {
            self.marker
                .balls()
                .iter()
                .zip(&self.albedo)
                .map(|(b, a)| (f32v(to_cam.apply(&b.center)), b.radius_mm() as f32, *a))
                .collect()
        } else {
            Vec::new()
        };
        let norm2 = |c: &[f32; 3]| c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        balls.sort_by(|a, b| norm2(&b.0).total_cmp(&norm2(&a.0)));
        let r = to_cam.rotation_matrix().cast::<f32>();
        let panel_point = Vector3::from(f32v(to_cam.apply(&Point::<Marker>::new(
            view.station.panel_offset_mm,
            0.0,
            0.0,
        ))));
        let panel_normal = r * Vector3::new(-1.0, 0.0, 0.0);
        let to_vehicle = self
            .rig
            .camera_from_vehicle(side)
            .rotation_matrix()
            .transpose()
            .cast::<f32>();
        let origin_h = self
            .rig
            .camera_from_vehicle(side)
            .inverse()
            .translation_mm()
            .cast::<f32>();
        let k = self.rig.camera(side).intrinsics();
        CameraScene {
            station: *view.station,
            lighting: view.lighting,
            finish: view.finish.copied(),
            objects: camera_objects(view.objects, &to_cam),
            balls,
            panel_normal,
            panel_k: panel_normal.dot(&panel_point),
            to_marker: r.transpose(),
            marker_origin: to_cam.translation_mm().cast::<f32>(),
            lights: CameraLights::new(view.lighting, &to_vehicle, &origin_h),
            to_vehicle,
            water: self.medium.view(&origin_h, view.lighting),
            origin_h,
            focal_px: (k.fx * k.fy).sqrt() as f32,
        }
    }

    /// The radiance reaching the camera along one ray from what lies behind
    /// every ball and object, and its distance: the panel where the ray
    /// meets it (`panel`, from [`Renderer::panel_hit`]), else open water.
    fn background(
        &self,
        scene: &CameraScene<'_, M::View>,
        d: Vector3<f32>,
        panel: Option<(Radiance, f32, f32)>,
    ) -> (Radiance, f32) {
        if !d.x.is_finite() {
            return ([0.0; 3], f32::INFINITY);
        }
        let ray = scene.ray(&d);
        match panel {
            Some((albedo, gain, t)) => {
                let surface = self.lit(scene, &(d * t), &scene.panel_normal, &d, albedo, 0.0, gain);
                (
                    self.medium
                        .path_from(&scene.water, &ray, t, scene.lighting)
                        .seen(surface),
                    t,
                )
            }
            None => (
                self.medium
                    .open_water_from(&scene.water, &ray, scene.lighting),
                f32::INFINITY,
            ),
        }
    }

    /// The radiance reaching the camera along one ray and the distance to the
    /// surface that dominates the pixel: the balls and objects composited
    /// over its `background` ([`Renderer::background`]); `masks` say which
    /// balls and which objects the ray's tile may meet ([`Tiles::masks`]),
    /// `hits` is scratch space for the frame's objects the ray meets.
    fn shade(
        &self,
        scene: &CameraScene<'_, M::View>,
        d: Vector3<f32>,
        (mut colour, mut depth): (Radiance, f32),
        (ball_mask, object_mask): (u64, u64),
        hits: &mut Vec<(Hit, Radiance)>,
    ) -> (Radiance, f32) {
        if !d.x.is_finite() {
            return (colour, depth);
        }
        let ray = scene.ray(&d);
        let medium = &self.medium;
        let lighting = scene.lighting;
        hits.clear();
        if object_mask != 0 || scene.objects.len() > 64 {
            hits.extend(
                scene
                    .objects
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| may_meet(object_mask, *i))
                    .filter_map(|(_, (s, a))| s.hit(&d, scene.focal_px).map(|h| (h, *a))),
            );
            // Farthest first, like the balls, so that the nearest is on top.
            hits.sort_by(|a, b| b.0.t.total_cmp(&a.0.t));
        }
        let mut pending = hits.iter().peekable();
        let layer = |colour: &mut Radiance, depth: &mut f32, hit: &Hit, albedo: Radiance| {
            let surface = self.lit(
                scene,
                &(d * hit.t),
                &hit.normal,
                &d,
                albedo,
                OBJECT_SPECULAR,
                1.0,
            );
            let seen = medium
                .path_from(&scene.water, &ray, hit.t, lighting)
                .seen(surface);
            for ch in 0..3 {
                colour[ch] = hit.coverage * seen[ch] + (1.0 - hit.coverage) * colour[ch];
            }
            if hit.coverage >= 0.5 {
                *depth = hit.t;
            }
        };
        for (i, (c, radius, albedo)) in scene.balls.iter().enumerate() {
            let c = Vector3::from(*c);
            if !scene.objects.is_empty() {
                let front = c.norm() - radius;
                while let Some((hit, a)) = pending.next_if(|(h, _)| h.t > front) {
                    layer(&mut colour, &mut depth, hit, *a);
                }
            }
            if !may_meet(ball_mask, i) {
                continue;
            }
            let along = d.dot(&c);
            if along <= 0.0 {
                continue;
            }
            let miss = (c.norm_squared() - along * along).max(0.0).sqrt();
            let edge_px = (miss - radius) / along * scene.focal_px;
            let coverage = (0.5 - edge_px).clamp(0.0, 1.0);
            if coverage <= 0.0 {
                continue;
            }
            // The visible point: the ray's hit, or the silhouette point for a
            // ray that grazes past the edge.
            let (point, normal) = if miss < *radius {
                let t = along - (radius * radius - miss * miss).sqrt();
                let p = d * t;
                (p, (p - c) / *radius)
            } else {
                let n = (d * along - c).normalize();
                (c + n * *radius, n)
            };
            let surface = self.lit(scene, &point, &normal, &d, *albedo, SPECULAR, 1.0);
            let t = point.norm();
            let seen = medium
                .path_from(&scene.water, &ray, t, lighting)
                .seen(surface);
            for ch in 0..3 {
                colour[ch] = coverage * seen[ch] + (1.0 - coverage) * colour[ch];
            }
            if coverage >= 0.5 {
                depth = t;
            }
        }
        for (hit, a) in pending {
            layer(&mut colour, &mut depth, hit, *a);
        }
        (colour, depth)
    }

    /// The radiance leaving a surface point (camera frame) with unit `normal`
    /// toward a camera looking along `d`: Lambert's diffuse reflection of
    /// every source and the ambient light, with a Blinn–Phong highlight of
    /// strength `specular`; the direct light is scaled by `direct_gain`
    /// (caustics).
    #[allow(clippy::too_many_arguments)]
    fn lit(
        &self,
        scene: &CameraScene<'_, M::View>,
        point: &Vector3<f32>,
        normal: &Vector3<f32>,
        d: &Vector3<f32>,
        albedo: Radiance,
        specular: f32,
        direct_gain: f32,
    ) -> Radiance {
        let medium = &self.medium;
        let mut diffuse = [0.0f32; 3];
        let mut highlight = [0.0f32; 3];
        let ambient = scene.lights.illuminate(point, medium, |light| {
            let lambert = normal.dot(&light.toward).max(0.0);
            let spec = if specular > 0.0 {
                let half = (light.toward - d).normalize();
                specular * normal.dot(&half).max(0.0).powi(SHININESS)
            } else {
                0.0
            };
            for c in 0..3 {
                diffuse[c] += DIFFUSE * lambert * light.irradiance[c];
                highlight[c] += spec * light.irradiance[c];
            }
        });
        std::array::from_fn(|c| {
            albedo[c] * (ambient[c] + direct_gain * diffuse[c]) + direct_gain * highlight[c]
        })
    }

    /// Where the ray meets the panel: its albedo there (dark inside the hole),
    /// the gain of the direct light there and the distance.
    fn panel_hit(
        &self,
        scene: &CameraScene<'_, M::View>,
        d: Vector3<f32>,
    ) -> Option<(Radiance, f32, f32)> {
        Self::panel_at(scene, scene.plane_hit(&d))
    }

    /// [`Renderer::panel_hit`] from where the ray meets the panel's plane
    /// ([`CameraScene::plane_hit`]).
    #[inline]
    fn panel_at(
        scene: &CameraScene<'_, M::View>,
        hit: Option<(f32, Vector3<f32>)>,
    ) -> Option<(Radiance, f32, f32)> {
        let (t, q) = hit?;
        let s = &scene.station;
        match scene.region(&q) {
            Region::Outside => None,
            Region::Hole => Some(([HOLE_ALBEDO; 3], 1.0, t + HOLE_DEPTH_MM)),
            Region::Panel => Some(match &scene.finish {
                Some(f) => {
                    let (albedo, gain) = f.at(s.panel_albedo, q.y, q.z);
                    (albedo, gain, t)
                }
                None => (s.panel_albedo, 1.0, t),
            }),
        }
    }
}

/// How one block's background is shaded.
enum Plan {
    /// Interpolated from its corners.
    Smooth,
    /// Exactly, every pixel.
    Exact,
    /// In quarters, each interpolated or exact.
    Split(Box<Split>),
}

/// A block cut into quarters: the 3 × 3 corners (row by row: top, middle,
/// bottom) and whether each quarter (top left, top right, bottom left,
/// bottom right) is interpolated.
struct Split {
    corners: [Corner; 9],
    smooth: [bool; 4],
}

impl Split {
    /// Quarter (`a` across, `b` down)'s corners: top left, top right,
    /// bottom left, bottom right.
    fn four(&self, a: usize, b: usize) -> [&Corner; 4] {
        let c = &self.corners;
        [
            &c[b * 3 + a],
            &c[b * 3 + a + 1],
            &c[b * 3 + a + 3],
            &c[b * 3 + a + 4],
        ]
    }
}

/// Whether the bilinear interpolation of `four` corners (top left, top
/// right, bottom left, bottom right) of the block `(u0, u1, v0, v1)` meets
/// the exact background at its centre pixel, `centre`: the same surface,
/// and each channel within [`SMOOTH_REL`].
fn interpolates(
    four: [&Corner; 4],
    (u0, u1, v0, v1): (usize, usize, usize, usize),
    centre: &Corner,
) -> bool {
    let (uc, vc) = ((u0 + u1) / 2, (v0 + v1) / 2);
    let (fu, fv) = (
        (uc - u0) as f32 / (u1 - u0) as f32,
        (vc - v0) as f32 / (v1 - v0) as f32,
    );
    let guess = lerp(
        lerp(four[0].radiance, four[2].radiance, fv),
        lerp(four[1].radiance, four[3].radiance, fv),
        fu,
    );
    centre.behind == four[0].behind
        && (0..3).all(|c| {
            (guess[c] - centre.radiance[c]).abs() <= SMOOTH_REL * centre.radiance[c] + SMOOTH_ABS
        })
}

/// How far the interpolated background of a block may be from the exact
/// one at its centre, relative: 10⁻³ of a linear value is at most
/// `255 · (1/2.2) · 10⁻³ ≈ 0.12` digital numbers after the sensor's gamma
/// (its slope times the value is largest at white), whatever the exposure.
const SMOOTH_REL: f32 = 1e-3;
/// And absolutely, for black: far below one digital number's step near 0.
const SMOOTH_ABS: f32 = 1e-6;

/// Where on the panel's plane a point (Σ_M y and z) lies.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Region {
    /// Beyond the panel's rectangle: open water.
    Outside,
    /// In the docking hole.
    Hole,
    /// On the panel.
    Panel,
}

/// What a ray meets behind the balls and objects, as far as the block
/// tests are concerned.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Behind {
    /// Nothing: open water.
    Open,
    /// The dark cavity behind the hole.
    Hole,
    /// The plain panel.
    Panel,
    /// No ray, or the panel under a finish (texture, fouling, caustics):
    /// never interpolated.
    Unknown,
}

/// One block corner: its ray's background, exactly, and what the tests
/// need of it.
#[derive(Debug, Clone, Copy)]
struct Corner {
    radiance: Radiance,
    behind: Behind,
    /// The unit ray, optical frame.
    ray: Vector3<f32>,
    /// Where it meets the panel's plane in front of the camera (Σ_M y, z).
    on_plane: Option<[f32; 2]>,
}

impl<V> CameraScene<'_, V> {
    /// Where unit `d` meets the panel's plane in front of the camera: the
    /// distance and the point in Σ_M.
    #[inline]
    fn plane_hit(&self, d: &Vector3<f32>) -> Option<(f32, Vector3<f32>)> {
        let denom = self.panel_normal.dot(d);
        if denom >= -1e-6 {
            return None;
        }
        let t = self.panel_k / denom;
        if t <= 0.0 {
            return None;
        }
        Some((t, self.to_marker * (d * t - self.marker_origin)))
    }

    /// Which part of the panel's plane the point `q` (Σ_M) is in.
    #[inline]
    fn region(&self, q: &Vector3<f32>) -> Region {
        let s = &self.station;
        let [cy, cz] = s.panel_center_mm;
        if (q.y as f64 - cy).abs() > s.panel_half_width_mm
            || (q.z as f64 - cz).abs() > s.panel_half_height_mm
        {
            return Region::Outside;
        }
        let (dy, dz) = (
            q.y as f64 - s.hole_center_mm[0],
            q.z as f64 - s.hole_center_mm[1],
        );
        if dy * dy + dz * dz < s.hole_radius_mm * s.hole_radius_mm {
            Region::Hole
        } else {
            Region::Panel
        }
    }

    /// The range of the background along each unit ray of a block whose
    /// rays all meet `behind`, as [`Renderer::panel_hit`] gives it.
    #[inline]
    fn behind_distances(&self, behind: Behind, rays: &[[f32; 3]], dist: &mut [f32]) {
        let plane = |d: &[f32; 3]| self.panel_k / self.panel_normal.dot(&Vector3::from(*d));
        match behind {
            Behind::Panel => dist.iter_mut().zip(rays).for_each(|(t, d)| *t = plane(d)),
            Behind::Hole => dist
                .iter_mut()
                .zip(rays)
                .for_each(|(t, d)| *t = plane(d) + HOLE_DEPTH_MM),
            Behind::Open | Behind::Unknown => dist.fill(f32::INFINITY),
        }
    }

    /// Whether every ray of a block meets the same surface as its four
    /// `corners` do, conservatively, given the block's `slack`
    /// ([`Blocks`]). On the plane `z = 1` of the optical frame each ray is
    /// within `slack` of the corners' hull; the panel's plane `n·p = k`
    /// maps such a ray `r` to `p = r k/(n·r)`, so a stray of `ε` moves the
    /// point by at most `|k| ε/m (1 + R/m)` (`m` the least `|n·r|`, `R` the
    /// largest `|r|` of the corners, both extreme at the corners): the hull
    /// of the corners' points widened by that must lie wholly on the panel
    /// clear of the hole, wholly in the hole, or wholly off the panel.
    fn one_surface(&self, corners: [&Corner; 4], slack: f32) -> bool {
        let behind = corners[0].behind;
        if !slack.is_finite()
            || behind == Behind::Unknown
            || corners.iter().any(|c| c.behind != behind)
        {
            return false;
        }
        // A camera on or behind the panel's plane sees no panel anywhere.
        if behind == Behind::Open && self.panel_k >= 0.0 {
            return true;
        }
        // n·r and |r| on the plane z = 1.
        let nr = corners.map(|c| self.panel_normal.dot(&c.ray) / c.ray.z);
        let len = corners.map(|c| 1.0 / c.ray.z);
        if behind == Behind::Open && nr.iter().all(|&x| x > slack) {
            // Every ray looks away from the plane.
            return true;
        }
        let denoms = corners.map(|c| self.panel_normal.dot(&c.ray));
        let m = nr.iter().map(|x| x.abs()).fold(f32::INFINITY, f32::min);
        if denoms.iter().any(|&x| x >= -1e-3) || slack > 2.5e-4 || m <= 4.0 * slack {
            return false;
        }
        let [Some(a), Some(b), Some(c), Some(d)] = corners.map(|c| c.on_plane) else {
            return false;
        };
        let points = [a, b, c, d];
        let big = len.iter().copied().fold(0.0, f32::max);
        let reach = points
            .iter()
            .flat_map(|p| p.iter().map(|x| x.abs()))
            .fold(0.0, f32::max);
        // The stray of the rays, and the f32 rounding of the points.
        let margin =
            (self.panel_k.abs() * slack / m * (1.0 + big / m) + 1e-4 * reach + 0.01) as f64;
        let lo =
            |k: usize| points.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min) as f64 - margin;
        let hi = |k: usize| {
            points
                .iter()
                .map(|p| p[k])
                .fold(f32::NEG_INFINITY, f32::max) as f64
                + margin
        };
        let (y0, y1, z0, z1) = (lo(0), hi(0), lo(1), hi(1));
        let s = &self.station;
        let [cy, cz] = s.panel_center_mm;
        let (hw, hh) = (s.panel_half_width_mm, s.panel_half_height_mm);
        let on_panel = y0 > cy - hw && y1 < cy + hw && z0 > cz - hh && z1 < cz + hh;
        let [hy, hz] = s.hole_center_mm;
        let r2 = s.hole_radius_mm * s.hole_radius_mm;
        match behind {
            Behind::Open => y1 < cy - hw || y0 > cy + hw || z1 < cz - hh || z0 > cz + hh,
            Behind::Panel => {
                // The box's nearest point to the hole's centre.
                let (dy, dz) = (hy.clamp(y0, y1) - hy, hz.clamp(z0, z1) - hz);
                on_panel && dy * dy + dz * dz > r2
            }
            Behind::Hole => {
                let far = |a: f64, b: f64, c: f64| (a - c).abs().max((b - c).abs());
                let (dy, dz) = (far(y0, y1, hy), far(z0, z1, hz));
                on_panel && dy * dy + dz * dz < r2
            }
            Behind::Unknown => false,
        }
    }
}

/// The frame's objects moved into a camera frame, with their albedo.
fn camera_objects(
    objects: &[SceneObject],
    to_cam: &seadock_core::geometry::Transform<Optical, Marker>,
) -> Vec<(CameraShape, Radiance)> {
    let (r, t) = (to_cam.rotation_matrix(), to_cam.translation_mm());
    objects
        .iter()
        .map(|o| (CameraShape::new(&o.shape, &r, &t), o.albedo))
        .collect()
}

/// The distance along unit `d` to the near side of a sphere, if it is met.
fn sphere_distance(d: &Vector3<f32>, c: &Vector3<f32>, r: f32) -> Option<f32> {
    let along = d.dot(c);
    let miss2 = c.norm_squared() - along * along;
    (along > 0.0 && miss2 < r * r).then(|| along - (r * r - miss2).sqrt())
}

/// A linear motion blur of `length_px` pixels at `angle_deg` over the
/// exposure: each pixel the mean of bilinear samples along the path.
fn motion_blur(image: &mut RadianceImage, length_px: f32, angle_deg: f32) {
    let (w, h) = (image.width as usize, image.height as usize);
    let samples = (length_px.ceil() as usize + 1).max(2);
    let (du, dv) = (angle_deg.to_radians().cos(), angle_deg.to_radians().sin());
    let source = image.radiance.clone();
    let at = |u: f32, v: f32| -> Radiance {
        let u = u.clamp(0.0, (w - 1) as f32);
        let v = v.clamp(0.0, (h - 1) as f32);
        let (u0, v0) = (u.floor() as usize, v.floor() as usize);
        let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
        let (fu, fv) = (u - u0 as f32, v - v0 as f32);
        let p = |u: usize, v: usize| source[v * w + u];
        std::array::from_fn(|c| {
            let top = p(u0, v0)[c] * (1.0 - fu) + p(u1, v0)[c] * fu;
            let bottom = p(u0, v1)[c] * (1.0 - fu) + p(u1, v1)[c] * fu;
            top * (1.0 - fv) + bottom * fv
        })
    };
    image
        .radiance
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(v, row)| {
            for (u, out) in row.iter_mut().enumerate() {
                let mut sum = [0.0f32; 3];
                for k in 0..samples {
                    let s = (k as f32 / (samples - 1) as f32 - 0.5) * length_px;
                    let p = at(u as f32 + s * du, v as f32 + s * dv);
                    for c in 0..3 {
                        sum[c] += p[c];
                    }
                }
                *out = sum.map(|c| c / samples as f32);
            }
        });
}

/// The image as a JPEG encoder at `quality` and its decoder leave it.
fn jpeg_round_trip(image: &RgbImage, quality: u8) -> Result<RgbImage, RenderError> {
    if !(1..=100).contains(&quality) {
        return Err(RenderError::JpegQuality(quality));
    }
    let failed = |e: image::ImageError| RenderError::Jpeg {
        quality,
        message: e.to_string(),
    };
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode_image(image)
        .map_err(failed)?;
    Ok(
        image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
            .map_err(failed)?
            .to_rgb8(),
    )
}

/// The linear albedo of paint of hue `h` (degrees): saturated, fairly bright.
fn albedo_of_hue(h: f64) -> Radiance {
    let (s, v) = (0.92, 0.85);
    let c = v * s;
    let hp = h.rem_euclid(360.0) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    // Display-referred to linear.
    [r + m, g + m, b + m].map(|ch| (ch as f32).powf(2.2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use seadock_core::geometry::rotation_from_rpy_deg;
    use seadock_core::vision::rgb_to_hsv;

    fn renderer() -> Renderer {
        Renderer::new(
            StereoRig::paper(),
            MarkerModel::default(),
            &SceneConfig::default(),
        )
    }

    #[test]
    fn balls_appear_where_the_camera_projects_them_with_their_hue() {
        let r = renderer();
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 10.0),
        );
        let pair = r.render(&pose, &RenderOptions::default(), 1);
        for side in Side::BOTH {
            let img = if side == Side::Left {
                &pair.left
            } else {
                &pair.right
            };
            let to_cam = r.rig().camera_from_vehicle(side) * pose;
            for ball in r.marker().balls() {
                let px = r
                    .rig()
                    .camera(side)
                    .project(&to_cam.apply(&ball.center))
                    .unwrap();
                let p = img.get_pixel(px.u.round() as u32, px.v.round() as u32);
                let (h, s, v) = rgb_to_hsv(p[0], p[1], p[2]);
                assert!(
                    ball.hue.matches(h, s, v),
                    "{} on {side:?} at {px:?}: hsv ({h}, {s}, {v})",
                    ball.name
                );
            }
        }
    }

    #[test]
    fn the_docking_hole_is_dark_and_the_panel_grey() {
        let r = renderer();
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 0.0),
        );
        let img = r.render_side(Side::Left, &pose, &RenderOptions::default(), 1);
        let to_cam = r.rig().camera_from_vehicle(Side::Left) * pose;
        let project = |y, z| {
            let px = r
                .rig()
                .camera(Side::Left)
                .project(&to_cam.apply(&Point::new(50.0, y, z)))
                .unwrap();
            *img.get_pixel(px.u.round() as u32, px.v.round() as u32)
        };
        let hole = project(145.0, 0.0);
        let panel = project(-150.0, 150.0);
        assert!(hole.0.iter().all(|&c| c < 60), "hole {hole:?}");
        let (_, s, v) = rgb_to_hsv(panel[0], panel[1], panel[2]);
        assert!(s < 0.35 && v > 0.3, "panel {panel:?}");
    }

    #[test]
    fn at_night_only_a_lamps_cone_lights_the_panel() {
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 0.0),
        );
        let dark = SceneConfig {
            lighting: Lighting {
                daylight: None,
                ..Lighting::default()
            },
            ..SceneConfig::default()
        };
        let mut lamp_lit = dark.clone();
        lamp_lit.lighting.lamps.push(crate::Lamp {
            position_mm: [0.0, 0.0, 0.0],
            half_angle_deg: 12.0,
            ..crate::Lamp::default()
        });
        let options = RenderOptions {
            noise_sigma_dn: 0.0,
            ..RenderOptions::default()
        };
        let render = |scene: &SceneConfig| {
            Renderer::new(StereoRig::paper(), MarkerModel::default(), scene).render_side(
                Side::Left,
                &pose,
                &options,
                1,
            )
        };
        let (day, night, lamp) = (
            renderer().render_side(Side::Left, &pose, &options, 1),
            render(&dark),
            render(&lamp_lit),
        );
        let to_cam = StereoRig::paper().camera_from_vehicle(Side::Left) * pose;
        let at = |img: &RgbImage, y: f64, z: f64| {
            let px = StereoRig::paper()
                .camera(Side::Left)
                .project(&to_cam.apply(&Point::new(50.0, y, z)))
                .unwrap();
            img.get_pixel(px.u.round() as u32, px.v.round() as u32).0
        };
        // The panel beside the balls 9° off the lamp's axis, and 26° off it.
        let (in_cone, outside) = ((-100.0, -40.0), (-250.0, 200.0));
        let sum = |p: [u8; 3]| p.iter().map(|&c| c as u32).sum::<u32>();
        assert!(sum(at(&lamp, in_cone.0, in_cone.1)) > sum(at(&night, in_cone.0, in_cone.1)) + 60);
        assert_eq!(
            at(&lamp, outside.0, outside.1),
            at(&night, outside.0, outside.1)
        );
        assert!(sum(at(&day, outside.0, outside.1)) > sum(at(&night, outside.0, outside.1)) + 60);
    }

    #[test]
    fn the_configured_water_is_the_one_rendered_through() {
        let pose = MarkerPose::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 0.0),
        );
        let murky = SceneConfig {
            water: crate::WaterConfig::Clear(crate::ClearWater {
                attenuation_per_m: [3.0, 1.5, 1.0],
                ..crate::ClearWater::default()
            }),
            ..SceneConfig::default()
        };
        let options = RenderOptions::default();
        let clear = renderer().render_side(Side::Left, &pose, &options, 2);
        let murky = Renderer::new(StereoRig::paper(), MarkerModel::default(), &murky).render_side(
            Side::Left,
            &pose,
            &options,
            2,
        );
        // The panel 650 mm away loses most of its red in the murky water.
        let (c, m) = (clear.get_pixel(320, 240), murky.get_pixel(320, 240));
        assert!(m[0] + 40 < c[0], "clear {c:?}, murky {m:?}");
    }

    /// Pixels of `img` in ball `b`'s hue window.
    fn in_window(img: &RgbImage, b: usize) -> usize {
        let hue = MarkerModel::default().balls()[b].hue;
        img.pixels()
            .filter(|p| {
                let (h, s, v) = rgb_to_hsv(p[0], p[1], p[2]);
                hue.matches(h, s, v)
            })
            .count()
    }

    fn still() -> MarkerPose {
        MarkerPose::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 0.0),
        )
    }

    #[test]
    fn a_red_float_makes_a_second_red_blob_where_it_projects() {
        let r = renderer();
        let mut frame = FrameScene::plain(&SceneConfig::default());
        let center_mm = [20.0, -180.0, 120.0];
        frame.objects.push(SceneObject {
            name: "red float".into(),
            role: crate::Role::Distractor,
            shape: crate::Shape::Sphere {
                center_mm,
                radius_mm: 30.0,
            },
            albedo: [0.75, 0.04, 0.04],
        });
        let options = RenderOptions::default();
        let plain = r.render_side(Side::Left, &still(), &options, 1);
        let with = r.render_scene(&still(), &options, &frame, 1).unwrap().left;
        let to_cam = r.rig().camera_from_vehicle(Side::Left) * still();
        let [x, y, z] = center_mm;
        let at = r
            .rig()
            .camera(Side::Left)
            .project(&to_cam.apply(&Point::new(x, y, z)))
            .unwrap();
        let p = with.get_pixel(at.u.round() as u32, at.v.round() as u32);
        let (h, s, v) = rgb_to_hsv(p[0], p[1], p[2]);
        assert!(r.marker().balls()[0].hue.matches(h, s, v), "float {p:?}");
        // A 60 mm float at 600 mm is some 2,800 px; the red ball about 1,000.
        let (before, after) = (in_window(&plain, 0), in_window(&with, 0));
        assert!(after > before + 1500, "red pixels {before} → {after}");
        assert_eq!(r.occluded_fraction(&still(), &frame), vec![0.0; 3]);
    }

    #[test]
    fn a_pole_across_a_ball_hides_part_of_it() {
        let r = renderer();
        let red = r.marker().balls()[0].center.mm().coords;
        let eye = still()
            .inverse()
            .apply(&Point::new(0.0, 0.0, 0.0))
            .mm()
            .coords;
        // A pole 60 mm in front of the red ball, vertical in the image: near
        // enough to cross the ball in both cameras despite the parallax.
        let at = red + (eye - red).normalize() * 60.0;
        let mut frame = FrameScene::plain(&SceneConfig::default());
        frame.objects.push(SceneObject {
            name: "pole".into(),
            role: crate::Role::Occluder,
            shape: crate::Shape::Cylinder {
                from_mm: (at - Vector3::z() * 600.0).into(),
                to_mm: (at + Vector3::z() * 600.0).into(),
                radius_mm: 6.0,
            },
            albedo: [0.2; 3],
        });
        let options = RenderOptions::default();
        let plain = r.render(&still(), &options, 1);
        let with = r.render_scene(&still(), &options, &frame, 1).unwrap();
        for (a, b) in [(&plain.left, &with.left), (&plain.right, &with.right)] {
            let (before, after) = (in_window(a, 0), in_window(b, 0));
            assert!(
                after < before * 9 / 10 && after > before / 5,
                "{before} → {after}"
            );
            assert_eq!(in_window(a, 1), in_window(b, 1), "green is not behind it");
        }
        let hidden = r.occluded_fraction(&still(), &frame);
        assert!(hidden[0] > 0.1 && hidden[0] < 0.8, "{hidden:?}");
        assert_eq!(&hidden[1..], &[0.0, 0.0]);
    }

    #[test]
    fn sensor_effects_and_particles_change_pixels_deterministically() {
        let r = renderer();
        let options = RenderOptions::default();
        let plain = FrameScene::plain(&SceneConfig::default());
        let base = r.render_scene(&still(), &options, &plain, 4).unwrap();
        assert_eq!(base.left, r.render(&still(), &options, 4).left);
        let effects = SensorEffects {
            full_well_electrons: 2000.0,
            motion_blur_px: 3.0,
            motion_angle_deg: 30.0,
            jpeg_quality: Some(40),
        };
        let mut noisy = plain.clone();
        noisy.sensor = Some(effects);
        noisy.particles.push(Particle {
            position_mm: [200.0, 0.0, 0.0],
            radius_mm: 2.0,
            radiance: [1.0; 3],
        });
        let a = r.render_scene(&still(), &options, &noisy, 4).unwrap();
        assert_eq!(
            a.left,
            r.render_scene(&still(), &options, &noisy, 4).unwrap().left
        );
        let differ = a
            .left
            .pixels()
            .zip(base.left.pixels())
            .filter(|(x, y)| x != y)
            .count();
        assert!(differ > 100_000, "{differ} pixels changed");
        // The bubble straight ahead of Σ_H, 89 mm right of the left camera.
        let at = r
            .rig()
            .camera(Side::Left)
            .project(
                &r.rig()
                    .camera_from_vehicle(Side::Left)
                    .apply(&Point::new(200.0, 0.0, 0.0)),
            )
            .unwrap();
        let speck = a.left.get_pixel(at.u.round() as u32, at.v.round() as u32);
        let behind = base
            .left
            .get_pixel(at.u.round() as u32, at.v.round() as u32);
        assert!(
            speck[1] as u32 > behind[1] as u32 + 30,
            "{speck:?} over {behind:?}"
        );
        noisy.sensor = Some(SensorEffects {
            jpeg_quality: Some(0),
            ..effects
        });
        assert_eq!(
            r.render_scene(&still(), &options, &noisy, 4).unwrap_err(),
            RenderError::JpegQuality(0)
        );
    }

    /// The docking loop's rig: 320×240 pinholes, f = 300 px, 178 mm apart.
    fn dock_rig() -> StereoRig {
        StereoRig::paper_scaled(2)
    }

    #[test]
    fn the_interpolated_background_is_within_a_tenth_of_a_level_of_the_exact_one() {
        let options = RenderOptions::default();
        let dn = |x: f32| 255.0 * x.clamp(0.0, 1.0).powf(1.0 / 2.2);
        let (mut worst, mut blocks, mut smooth, mut split) = (0.0f32, 0usize, 0usize, 0usize);
        for rig in [dock_rig(), StereoRig::paper()] {
            for water in ["clear", "3C", "10ftu"] {
                let scene = SceneConfig {
                    water: water.parse().unwrap(),
                    ..SceneConfig::default()
                };
                let r = Renderer::new(rig.clone(), MarkerModel::default(), &scene);
                for (x, y, z, roll, pitch, yaw, tilt) in [
                    (350.0, 10.0, -20.0, 2.0, -3.0, 5.0, 0.0),
                    (600.0, 140.0, 60.0, -4.0, 6.0, -20.0, 0.05),
                    (1500.0, -200.0, 100.0, 8.0, -8.0, 35.0, -0.08),
                    (900.0, 0.0, 0.0, 0.0, 0.0, 70.0, 0.02),
                ] {
                    let pose = MarkerPose::from_parts(
                        Vector3::new(x, y, z),
                        rotation_from_rpy_deg(roll, pitch, yaw),
                    );
                    let mut frame = FrameScene::plain(&scene);
                    frame.lighting.down = [tilt, -tilt, 1.0];
                    frame.lighting.depth_mm = 2100.0;
                    let view = View {
                        station: &frame.station,
                        lighting: &frame.lighting,
                        objects: &[],
                        finish: None,
                        particles: &[],
                        sensor: None,
                    };
                    for side in Side::BOTH {
                        let cs = r.camera_scene(side, &pose, &options, &view);
                        let fast = r.shade_image(side, &cs, true);
                        let exact = r.shade_image(side, &cs, false);
                        assert_eq!(fast.distance_mm, exact.distance_mm, "{water} {x} {side:?}");
                        for (a, b) in fast.radiance.iter().zip(&exact.radiance) {
                            for c in 0..3 {
                                worst = worst.max((dn(a[c]) - dn(b[c])).abs());
                            }
                        }
                        let rays = &r.rays[side as usize];
                        let bl = &r.blocks[side as usize];
                        let width = r.rig.camera(side).width() as usize;
                        let (_, plans) = r.smooth_blocks(&cs, rays, bl, width);
                        blocks += plans.len();
                        smooth += plans.iter().filter(|p| matches!(p, Plan::Smooth)).count();
                        split += plans.iter().filter(|p| matches!(p, Plan::Split(_))).count();
                    }
                }
            }
        }
        assert!(worst <= 0.1, "worst {worst} DN");
        // Most blocks are smooth: the interpolation is what runs; and some
        // of the others are interpolated in part.
        assert!(
            smooth * 4 > blocks * 3,
            "{smooth} of {blocks} blocks smooth"
        );
        assert!(split > 100, "{split} of {blocks} blocks split");
    }

    #[test]
    fn under_a_lamp_or_a_finish_the_panel_is_shaded_exactly() {
        let options = RenderOptions::default();
        let r = Renderer::new(dock_rig(), MarkerModel::default(), &SceneConfig::default());
        let mut frame = FrameScene::plain(&SceneConfig::default());
        frame.lighting.lamps.push(crate::Lamp::default());
        let finish = PanelFinish {
            seed: 1,
            texture_contrast: 0.3,
            texture_scale_mm: 20.0,
            fouling: None,
            caustics: None,
        };
        for (lighting, finish) in [
            (&frame.lighting, None),
            (&Lighting::default(), Some(&finish)),
        ] {
            let view = View {
                station: &frame.station,
                lighting,
                objects: &[],
                finish,
                particles: &[],
                sensor: None,
            };
            let cs = r.camera_scene(Side::Left, &still(), &options, &view);
            let fast = r.shade_image(Side::Left, &cs, true);
            let exact = r.shade_image(Side::Left, &cs, false);
            // Everything under the lamp; the panel (not the plain hole) under
            // the finish.
            let rays = &r.rays[Side::Left as usize];
            let on_panel = |d: &[f32; 3]| {
                let hit = cs.plane_hit(&Vector3::from(*d));
                hit.map(|(_, q)| cs.region(&q)) == Some(Region::Panel)
            };
            let seen: Vec<usize> = (0..rays.len())
                .filter(|&i| finish.is_none() || on_panel(&rays[i]))
                .collect();
            assert!(seen.len() > 10_000, "{} pixels", seen.len());
            for i in seen {
                assert_eq!(fast.radiance[i], exact.radiance[i], "pixel {i}");
            }
        }
    }

    #[test]
    fn same_seed_same_image() {
        let r = renderer();
        let pose = MarkerPose::from_parts(
            Vector3::new(500.0, 10.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 0.0),
        );
        let a = r.render_side(Side::Right, &pose, &RenderOptions::default(), 5);
        let b = r.render_side(Side::Right, &pose, &RenderOptions::default(), 5);
        let c = r.render_side(Side::Right, &pose, &RenderOptions::default(), 6);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
