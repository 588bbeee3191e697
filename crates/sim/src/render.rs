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
//! Where the time goes, and why the loops look as they do: a row is shaded
//! in passes (where each ray meets the panel, then the panel or open water
//! behind everything, then the balls and objects), because short loops let
//! the processor overlap pixels; only the pixels of screen tiles whose cone
//! of rays can meet a ball or an object test it ([`tiles`]); the sensor's
//! gamma is a table that defers to `powf` wherever the two could round to
//! different digital numbers. All of it computes the same numbers in the
//! same order as one ray at a time would; the water's exponentials and
//! blur are the fast forms of [`crate::water`].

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

mod sensor;
mod tiles;
use sensor::{Transfer, sensor};
use tiles::{Tiles, may_meet};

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
struct CameraScene<'a> {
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
    lights: CameraLights,
    focal_px: f32,
}

impl CameraScene<'_> {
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
        Renderer {
            rig,
            marker,
            station,
            lighting,
            medium,
            rays,
            tiles,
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
        let cam = self.rig.camera(side);
        let (w, h) = (cam.width(), cam.height());
        let scene = self.camera_scene(side, pose, options, view);
        let rays = &self.rays[side as usize];
        let tiles = &self.tiles[side as usize];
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
                    // The panel first, for the whole row: a short loop whose
                    // pixels the processor overlaps, where inside the long
                    // one below it waited on each pixel's division.
                    panel.clear();
                    panel.extend(rays.iter().map(|ray| {
                        let d = Vector3::from(*ray);
                        d.x.is_finite().then(|| self.panel_hit(&scene, d)).flatten()
                    }));
                    // Then what lies behind everything, the panel or open water.
                    for (((r, d), ray), panel) in
                        rad.iter_mut().zip(dist.iter_mut()).zip(rays).zip(&*panel)
                    {
                        (*r, *d) = self.background(&scene, Vector3::from(*ray), *panel);
                    }
                    // Then the balls and objects, where a tile may meet some.
                    for (u, ((r, d), ray)) in
                        rad.iter_mut().zip(dist.iter_mut()).zip(rays).enumerate()
                    {
                        let tile = tiles.index(u, v);
                        let masks = (ball_masks[tile], object_masks[tile]);
                        if scene.may_meet_any(masks) {
                            (*r, *d) =
                                self.shade(&scene, Vector3::from(*ray), (*r, *d), masks, hits);
                        }
                    }
                },
            );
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

    /// Composites each particle's speck over the pixels it covers where it
    /// is nearer than the surface they see.
    fn draw_particles(
        &self,
        side: Side,
        scene: &CameraScene<'_>,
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
                .path(&ray, range, scene.lighting)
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
    ) -> CameraScene<'a> {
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
            origin_h,
            focal_px: (k.fx * k.fy).sqrt() as f32,
        }
    }

    /// The radiance reaching the camera along one ray from what lies behind
    /// every ball and object, and its distance: the panel where the ray
    /// meets it (`panel`, from [`Renderer::panel_hit`]), else open water.
    fn background(
        &self,
        scene: &CameraScene<'_>,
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
                (self.medium.path(&ray, t, scene.lighting).seen(surface), t)
            }
            None => (self.medium.open_water(&ray, scene.lighting), f32::INFINITY),
        }
    }

    /// The radiance reaching the camera along one ray and the distance to the
    /// surface that dominates the pixel: the balls and objects composited
    /// over its `background` ([`Renderer::background`]); `masks` say which
    /// balls and which objects the ray's tile may meet ([`Tiles::masks`]),
    /// `hits` is scratch space for the frame's objects the ray meets.
    fn shade(
        &self,
        scene: &CameraScene<'_>,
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
            let seen = medium.path(&ray, hit.t, lighting).seen(surface);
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
            let seen = medium.path(&ray, t, lighting).seen(surface);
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
        scene: &CameraScene<'_>,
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
    fn panel_hit(&self, scene: &CameraScene<'_>, d: Vector3<f32>) -> Option<(Radiance, f32, f32)> {
        let denom = scene.panel_normal.dot(&d);
        if denom >= -1e-6 {
            return None;
        }
        let t = scene.panel_k / denom;
        if t <= 0.0 {
            return None;
        }
        let q = scene.to_marker * (d * t - scene.marker_origin);
        let s = &scene.station;
        let [cy, cz] = s.panel_center_mm;
        if (q.y as f64 - cy).abs() > s.panel_half_width_mm
            || (q.z as f64 - cz).abs() > s.panel_half_height_mm
        {
            return None;
        }
        let (dy, dz) = (
            q.y as f64 - s.hole_center_mm[0],
            q.z as f64 - s.hole_center_mm[1],
        );
        if dy * dy + dz * dz < s.hole_radius_mm * s.hole_radius_mm {
            return Some(([HOLE_ALBEDO; 3], 1.0, t + HOLE_DEPTH_MM));
        }
        Some(match &scene.finish {
            Some(f) => {
                let (albedo, gain) = f.at(s.panel_albedo, q.y, q.z);
                (albedo, gain, t)
            }
            None => (s.panel_albedo, 1.0, t),
        })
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
