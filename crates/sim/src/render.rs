//! A ray-casting renderer of the docking scene for any calibrated rig.
//!
//! Each pixel's ray (lens distortion included) is cast into the scene: the
//! marker's shaded balls in front of the docking-station panel with its Ø130 mm
//! hole (section 6.1.1), lit by the scene's [`Lighting`], seen through its
//! [`Medium`] and recorded by a sensor with gamma and Gaussian noise. Ball edges
//! are anti-aliased by their exact coverage of the pixel, so that the images
//! have the sub-pixel edge information a real camera gives.

use image::RgbImage;
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::lighting::{CameraLights, Lighting};
use crate::scene::{SceneConfig, Station};
use crate::water::{Medium, Radiance, RadianceImage, Ray, WaterConfig};
use seadock_core::camera::{Pixel, Side, StereoRig};
use seadock_core::geometry::{Marker, MarkerPose, Point};
use seadock_core::marker::MarkerModel;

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
    albedo: Vec<Radiance>,
}

/// The scene as one camera sees it for one pose, in its optical frame.
struct CameraScene {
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

impl Renderer {
    /// A renderer of `scene`; precomputes every pixel's ray of both cameras.
    pub fn new(rig: StereoRig, marker: MarkerModel, scene: &SceneConfig) -> Self {
        Self::with_medium(
            rig,
            marker,
            scene.station,
            scene.lighting.clone(),
            scene.water.clone(),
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
        Renderer {
            rig,
            marker,
            station,
            lighting,
            medium,
            rays,
            albedo,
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
        let cam = self.rig.camera(side);
        let (w, h) = (cam.width(), cam.height());
        let scene = self.camera_scene(side, pose, options);
        let rays = &self.rays[side as usize];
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
            .for_each(|((rad, dist), rays)| {
                for ((r, d), ray) in rad.iter_mut().zip(dist.iter_mut()).zip(rays) {
                    (*r, *d) = self.shade(&scene, Vector3::from(*ray));
                }
            });
        self.medium
            .across_pixels(self.rig.camera(side), &mut radiance);
        sensor(
            &radiance,
            options,
            seed ^ (side as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        )
    }

    fn camera_scene(&self, side: Side, pose: &MarkerPose, options: &RenderOptions) -> CameraScene {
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
            self.station.panel_offset_mm,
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
            balls,
            panel_normal,
            panel_k: panel_normal.dot(&panel_point),
            to_marker: r.transpose(),
            marker_origin: to_cam.translation_mm().cast::<f32>(),
            lights: CameraLights::new(&self.lighting, &to_vehicle, &origin_h),
            to_vehicle,
            origin_h,
            focal_px: (k.fx * k.fy).sqrt() as f32,
        }
    }

    /// The radiance reaching the camera along one ray, and the distance to the
    /// surface that dominates the pixel.
    fn shade(&self, scene: &CameraScene, d: Vector3<f32>) -> (Radiance, f32) {
        if !d.x.is_finite() {
            return ([0.0; 3], f32::INFINITY);
        }
        let ray = Ray {
            origin_mm: scene.origin_h,
            direction: scene.to_vehicle * d,
        };
        let medium = &self.medium;
        let (mut colour, mut depth) = match self.panel_hit(scene, d) {
            Some((albedo, t)) => {
                let surface = self.lit(scene, &(d * t), &scene.panel_normal, &d, albedo, 0.0);
                (medium.path(&ray, t, &self.lighting).seen(surface), t)
            }
            None => (medium.open_water(&ray, &self.lighting), f32::INFINITY),
        };
        for (c, radius, albedo) in &scene.balls {
            let c = Vector3::from(*c);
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
            let surface = self.lit(scene, &point, &normal, &d, *albedo, SPECULAR);
            let t = point.norm();
            let seen = medium.path(&ray, t, &self.lighting).seen(surface);
            for ch in 0..3 {
                colour[ch] = coverage * seen[ch] + (1.0 - coverage) * colour[ch];
            }
            if coverage >= 0.5 {
                depth = t;
            }
        }
        (colour, depth)
    }

    /// The radiance leaving a surface point (camera frame) with unit `normal`
    /// toward a camera looking along `d`: Lambert's diffuse reflection of
    /// every source and the ambient light, with a Blinn–Phong highlight of
    /// strength `specular`.
    fn lit(
        &self,
        scene: &CameraScene,
        point: &Vector3<f32>,
        normal: &Vector3<f32>,
        d: &Vector3<f32>,
        albedo: Radiance,
        specular: f32,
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
        std::array::from_fn(|c| albedo[c] * (ambient[c] + diffuse[c]) + highlight[c])
    }

    /// Where the ray meets the panel: its albedo there (dark inside the hole)
    /// and the distance.
    fn panel_hit(&self, scene: &CameraScene, d: Vector3<f32>) -> Option<(Radiance, f32)> {
        let denom = scene.panel_normal.dot(&d);
        if denom >= -1e-6 {
            return None;
        }
        let t = scene.panel_k / denom;
        if t <= 0.0 {
            return None;
        }
        let q = scene.to_marker * (d * t - scene.marker_origin);
        let s = &self.station;
        if q.y.abs() as f64 > s.panel_half_width_mm || q.z.abs() as f64 > s.panel_half_height_mm {
            return None;
        }
        let (dy, dz) = (
            q.y as f64 - s.hole_center_mm[0],
            q.z as f64 - s.hole_center_mm[1],
        );
        if dy * dy + dz * dz < s.hole_radius_mm * s.hole_radius_mm {
            return Some(([HOLE_ALBEDO; 3], t + HOLE_DEPTH_MM));
        }
        Some((s.panel_albedo, t))
    }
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

/// The sensor: exposure, gamma 1/2.2, Gaussian noise, 8-bit quantisation.
fn sensor(image: &RadianceImage, options: &RenderOptions, seed: u64) -> RgbImage {
    let (w, h) = (image.width, image.height);
    let mut out = RgbImage::new(w, h);
    out.par_chunks_mut(w as usize * 3)
        .zip(image.radiance.par_chunks(w as usize))
        .enumerate()
        .for_each(|(row, (px, rad))| {
            // One stream per row: the same seed gives the same image whatever
            // the thread schedule.
            let mut rng = Pcg64Mcg::seed_from_u64(
                seed.wrapping_add(row as u64)
                    .wrapping_mul(0xd134_2543_de82_ef95),
            );
            for (dst, r) in px.chunks_exact_mut(3).zip(rad) {
                for ch in 0..3 {
                    let linear = (r[ch] * options.exposure).clamp(0.0, 1.0);
                    let noise: f32 = if options.noise_sigma_dn > 0.0 {
                        StandardNormal.sample(&mut rng)
                    } else {
                        0.0
                    };
                    let dn = linear.powf(1.0 / 2.2) * 255.0 + noise * options.noise_sigma_dn;
                    dst[ch] = dn.round().clamp(0.0, 255.0) as u8;
                }
            }
        });
    out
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
