//! What one frame's scene holds beyond the default station: objects in the
//! water (distractors in ball-like colours, occluders across the balls), the
//! panel's paint, texture, fouling and caustics, suspended particles and
//! bubbles, and the sensor's effects after the optics (shot noise, motion
//! blur, JPEG compression).
//!
//! A [`FrameScene`] is plain data: [`SceneRandomizer`](crate::SceneRandomizer)
//! draws one from a seed, and [`Renderer::render_scene`](crate::Renderer::render_scene)
//! draws it. [`FrameScene::plain`] is the default scene exactly, so that
//! everything here is opt-in.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::lighting::Lighting;
use crate::scene::{SceneConfig, Station};
use crate::water::Radiance;

/// One frame's scene: the station and light of the frame, and what the
/// default scene lacks.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameScene {
    /// The docking station's face.
    pub station: Station,
    /// The light sources.
    pub lighting: Lighting,
    /// Objects in the water, Σ_M (they stand still with the station).
    pub objects: Vec<SceneObject>,
    /// The panel's texture, fouling and caustics; `None`: the plain albedo.
    pub panel_finish: Option<PanelFinish>,
    /// Suspended particles and bubbles, Σ_H (they are near the cameras).
    pub particles: Vec<Particle>,
    /// What the sensor adds after the optics; `None`: the default sensor.
    pub sensor: Option<SensorEffects>,
}

impl FrameScene {
    /// The scene `config` describes and nothing else: rendering it gives the
    /// same pixels as [`Renderer::render`](crate::Renderer::render).
    pub fn plain(config: &SceneConfig) -> Self {
        FrameScene {
            station: config.station,
            lighting: config.lighting.clone(),
            objects: Vec::new(),
            panel_finish: None,
            particles: Vec::new(),
            sensor: None,
        }
    }
}

/// What an object is there for, as the ground truth records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Something in a ball's colour near the marker (a float, a hose).
    Distractor,
    /// Something between the cameras and a ball (a pole, a cable, a fish).
    Occluder,
}

/// A solid's shape, Σ_M, millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A sphere (a float).
    Sphere {
        /// Its centre.
        center_mm: [f64; 3],
        /// Its radius.
        radius_mm: f64,
    },
    /// A capsule: every point within `radius_mm` of the segment (a pole, a
    /// cable, a hose).
    Cylinder {
        /// One end of the axis.
        from_mm: [f64; 3],
        /// The other end.
        to_mm: [f64; 3],
        /// Its radius.
        radius_mm: f64,
    },
    /// An ellipsoid (a fish).
    Ellipsoid {
        /// Its centre.
        center_mm: [f64; 3],
        /// Its semi-axes along the columns of `axes`.
        semi_axes_mm: [f64; 3],
        /// Its orientation: unit, orthogonal columns, Σ_M.
        axes: Matrix3<f64>,
    },
}

/// A solid object in the water, lit and seen through the water like the balls.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// What it is, for the ground truth ("red float", "pole").
    pub name: String,
    /// Why it is there.
    pub role: Role,
    /// Its shape and place.
    pub shape: Shape,
    /// Its linear albedo.
    pub albedo: Radiance,
}

/// The panel's finish: multiplicative value-noise texture, fouling blotches
/// and a caustic pattern on the direct light, all functions of the point on
/// the panel and a seed (so both cameras see the same panel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelFinish {
    /// Seed of the procedural patterns.
    pub seed: u64,
    /// Relative albedo variation of the texture (0: none, 0.4: strong).
    pub texture_contrast: f32,
    /// The texture's feature size, mm.
    pub texture_scale_mm: f32,
    /// Growth on the panel, if any.
    pub fouling: Option<Fouling>,
    /// Caustics on the direct light, if any.
    pub caustics: Option<Caustics>,
}

/// Blotches of growth on the panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fouling {
    /// Share of the panel covered (0..1).
    pub cover: f32,
    /// Blotch size, mm.
    pub scale_mm: f32,
    /// Linear albedo of the growth.
    pub albedo: Radiance,
}

/// Caustics: the wavy surface focuses the sun into a moving net of bright
/// lines; here a seeded ridged-noise net that scales the direct light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caustics {
    /// Gain of the bright lines over the mean direct light (0: none).
    pub strength: f32,
    /// Mesh size of the net, mm.
    pub scale_mm: f32,
}

/// A suspended particle or bubble: a small bright speck, Σ_H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Its centre, Σ_H, mm.
    pub position_mm: [f32; 3],
    /// Its radius, mm.
    pub radius_mm: f32,
    /// Its radiance before the water between it and the camera.
    pub radiance: Radiance,
}

/// The sensor's effects beyond the default Gaussian noise and quantisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorEffects {
    /// Electrons at full scale: the shot noise of a pixel is Poisson in its
    /// electron count (Janesick, *Photon Transfer*, SPIE 2007, ch. 2), so its
    /// standard deviation is √(signal · full well) electrons. The
    /// [`RenderOptions`](crate::RenderOptions) noise is then the read noise.
    pub full_well_electrons: f32,
    /// Length of a linear motion blur during the exposure, pixels (0: none).
    pub motion_blur_px: f32,
    /// Its direction in the image, degrees from +u toward +v.
    pub motion_angle_deg: f32,
    /// JPEG quality (1–100) the image is compressed at and decoded from.
    pub jpeg_quality: Option<u8>,
}

/// A hash of a lattice point: uniform in [0, 1).
fn lattice(seed: u64, ix: i64, iy: i64) -> f32 {
    // SplitMix64's finaliser (Steele, Lea & Flood, OOPSLA 2014).
    let mut z = seed
        ^ (ix as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (iy as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// Smooth value noise in [0, 1) at `(x, y)` in lattice units.
fn value_noise(seed: u64, x: f32, y: f32) -> f32 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (tx, ty) = (s(x - fx), s(y - fy));
    let a = lattice(seed, ix, iy);
    let b = lattice(seed, ix + 1, iy);
    let c = lattice(seed, ix, iy + 1);
    let d = lattice(seed, ix + 1, iy + 1);
    let top = a + (b - a) * tx;
    let bottom = c + (d - c) * tx;
    top + (bottom - top) * ty
}

/// Three octaves of value noise, in [0, 1).
fn fractal(seed: u64, x: f32, y: f32) -> f32 {
    let mut sum = 0.0;
    let (mut amp, mut freq, mut norm) = (0.5, 1.0, 0.0);
    for octave in 0..3u64 {
        sum += amp * value_noise(seed.wrapping_add(octave), x * freq, y * freq);
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / norm
}

impl PanelFinish {
    /// The albedo at panel point `(y, z)` (Σ_M, mm) of a panel painted
    /// `base`, and the gain of the direct light there.
    pub fn at(&self, base: Radiance, y: f32, z: f32) -> (Radiance, f32) {
        let t = self.texture_scale_mm.max(1.0);
        let grain = 1.0 + self.texture_contrast * (2.0 * fractal(self.seed, y / t, z / t) - 1.0);
        let mut albedo = base.map(|c| (c * grain).max(0.0));
        if let Some(f) = &self.fouling {
            let s = f.scale_mm.max(1.0);
            let n = fractal(self.seed ^ 0xf001, y / s, z / s);
            // Fractal noise is near-normal around 0.5 with σ ≈ 0.07 (measured
            // by the tests): the threshold at the normal quantile of 1 − cover
            // (logit / 1.7, Bowling et al., J. Ind. Eng. Manag. 2009) covers
            // about `cover` of the panel, with a soft edge.
            let p = f.cover.clamp(0.01, 0.99);
            let edge = 0.5 + 0.07 * ((1.0 - p) / p).ln() / 1.7;
            let w = ((n - edge) / 0.03).clamp(0.0, 1.0);
            albedo = std::array::from_fn(|c| albedo[c] * (1.0 - w) + f.albedo[c] * w);
        }
        let gain = match &self.caustics {
            Some(c) => {
                let s = c.scale_mm.max(1.0);
                let n = value_noise(self.seed ^ 0xca, y / s, z / s);
                let ridge = (1.0 - (2.0 * n - 1.0).abs()).powi(6);
                // The net's mean is ≈ 0.15: the gain keeps the mean direct
                // light about unchanged.
                (1.0 + c.strength * (ridge - 0.15)).max(0.0)
            }
            None => 1.0,
        };
        (albedo, gain)
    }
}

/// A shape in a camera's optical frame, ready for ray casting.
#[derive(Debug, Clone, Copy)]
pub(crate) enum CameraShape {
    Sphere {
        c: Vector3<f32>,
        r: f32,
    },
    Capsule {
        a: Vector3<f32>,
        axis: Vector3<f32>,
        len: f32,
        r: f32,
    },
    Ellipsoid {
        c: Vector3<f32>,
        /// Optical frame → unit-sphere frame.
        to_unit: Matrix3<f32>,
        min_r: f32,
        /// The largest semi-axis, for [`CameraShape::reach`].
        max_r: f32,
    },
}

/// A ray's meeting with a shape: distance, unit normal and the share of the
/// pixel covered (anti-aliased by the distance of the ray to the silhouette).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    pub t: f32,
    pub normal: Vector3<f32>,
    pub coverage: f32,
}

impl CameraShape {
    /// `shape` moved into a camera frame by rotation `r` and translation `t`.
    pub fn new(shape: &Shape, r: &Matrix3<f64>, t: &Vector3<f64>) -> Self {
        let map = |p: &[f64; 3]| (r * Vector3::from(*p) + t).cast::<f32>();
        match shape {
            Shape::Sphere {
                center_mm,
                radius_mm,
            } => CameraShape::Sphere {
                c: map(center_mm),
                r: *radius_mm as f32,
            },
            Shape::Cylinder {
                from_mm,
                to_mm,
                radius_mm,
            } => {
                let (a, b) = (map(from_mm), map(to_mm));
                let len = (b - a).norm();
                CameraShape::Capsule {
                    a,
                    axis: if len > 0.0 {
                        (b - a) / len
                    } else {
                        Vector3::x()
                    },
                    len,
                    r: *radius_mm as f32,
                }
            }
            Shape::Ellipsoid {
                center_mm,
                semi_axes_mm,
                axes,
            } => {
                let in_camera = (r * axes).cast::<f32>();
                let scale = Matrix3::from_diagonal(&Vector3::from(*semi_axes_mm).cast::<f32>());
                let to_unit = (in_camera * scale)
                    .try_inverse()
                    .unwrap_or_else(Matrix3::zeros);
                CameraShape::Ellipsoid {
                    c: map(center_mm),
                    to_unit,
                    min_r: semi_axes_mm.iter().copied().fold(f64::INFINITY, f64::min) as f32,
                    max_r: semi_axes_mm.iter().copied().fold(0.0, f64::max) as f32,
                }
            }
        }
    }

    /// A sphere (centre, radius in mm) that holds every point a ray must pass
    /// near for [`CameraShape::hit`] at `focal_px` to meet the shape: the
    /// shape's bounding sphere grown by its anti-aliasing fringe of half a
    /// pixel at the farthest the shape reaches. A ray that misses it misses
    /// the shape, which lets the renderer skip the shape where it is not.
    pub fn reach(&self, focal_px: f32) -> (Vector3<f32>, f32) {
        match *self {
            CameraShape::Sphere { c, r } => (c, r + 0.5 * c.norm() / focal_px),
            CameraShape::Capsule { a, axis, len, r } => {
                let mid = a + axis * (0.5 * len);
                let far = mid.norm() + 0.5 * len;
                (mid, 0.5 * len + r + 0.5 * far / focal_px)
            }
            CameraShape::Ellipsoid {
                c, min_r, max_r, ..
            } => (c, max_r * (1.0 + 0.5 * c.norm() / (min_r * focal_px))),
        }
    }

    /// Where the ray from the optical centre along unit `d` meets the shape.
    pub fn hit(&self, d: &Vector3<f32>, focal_px: f32) -> Option<Hit> {
        match *self {
            CameraShape::Sphere { c, r } => sphere_hit(d, &c, r, focal_px),
            CameraShape::Capsule { a, axis, len, r } => {
                // The closest points of the ray and the axis segment.
                let b = d.dot(&axis);
                let (dd, de) = (d.dot(&a), axis.dot(&a));
                let denom = 1.0 - b * b;
                let s = if denom > 1e-9 {
                    ((b * dd - de) / denom).clamp(0.0, len)
                } else {
                    0.0
                };
                sphere_hit(d, &(a + axis * s), r, focal_px).map(|mut h| {
                    // On the side wall the normal is perpendicular to the axis.
                    if s > 0.0 && s < len {
                        let p = d * h.t - a;
                        let radial = p - axis * p.dot(&axis);
                        if radial.norm() > 0.0 {
                            h.normal = radial.normalize();
                        }
                    }
                    h
                })
            }
            CameraShape::Ellipsoid {
                c, to_unit, min_r, ..
            } => {
                let (o, v) = (to_unit * -c, to_unit * d);
                let (a2, b2, c2) = (v.dot(&v), o.dot(&v), o.dot(&o) - 1.0);
                let disc = b2 * b2 - a2 * c2;
                let along = -b2 / a2;
                if along <= 0.0 {
                    return None;
                }
                // Distance of the ray to the unit sphere in unit space, back
                // in millimetres by the smallest semi-axis (a lower bound).
                let miss = (o + v * along).norm() - 1.0;
                let t_mm = d.dot(&c);
                let edge_px = miss * min_r / t_mm.max(1.0) * focal_px;
                let coverage = (0.5 - edge_px).clamp(0.0, 1.0);
                if coverage <= 0.0 {
                    return None;
                }
                let t = if disc > 0.0 {
                    (-b2 - disc.sqrt()) / a2
                } else {
                    along
                };
                let q = o + v * t;
                let normal = (to_unit.transpose() * q).normalize();
                Some(Hit {
                    t,
                    normal,
                    coverage,
                })
            }
        }
    }
}

/// A ray's meeting with a sphere, anti-aliased like the renderer's balls.
fn sphere_hit(d: &Vector3<f32>, c: &Vector3<f32>, radius: f32, focal_px: f32) -> Option<Hit> {
    let along = d.dot(c);
    if along <= 0.0 {
        return None;
    }
    let miss = (c.norm_squared() - along * along).max(0.0).sqrt();
    let edge_px = (miss - radius) / along * focal_px;
    let coverage = (0.5 - edge_px).clamp(0.0, 1.0);
    if coverage <= 0.0 {
        return None;
    }
    let (t, normal) = if miss < radius {
        let t = along - (radius * radius - miss * miss).sqrt();
        (t, (d * t - c) / radius)
    } else {
        let n = (d * along - c).normalize();
        ((c + n * radius).norm(), n)
    };
    Some(Hit {
        t,
        normal,
        coverage,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_a_function_of_seed_and_place() {
        assert_eq!(value_noise(3, 1.3, 2.7), value_noise(3, 1.3, 2.7));
        assert_ne!(value_noise(3, 1.3, 2.7), value_noise(4, 1.3, 2.7));
        let samples: Vec<f32> = (0..400)
            .map(|i| fractal(9, i as f32 * 0.37, i as f32 * 0.11))
            .collect();
        assert!(samples.iter().all(|&n| (0.0..1.0).contains(&n)));
        let mean = samples.iter().sum::<f32>() / samples.len() as f32;
        assert!((mean - 0.5).abs() < 0.1, "mean {mean}");
    }

    #[test]
    fn fouling_covers_about_its_share_and_caustics_keep_the_mean() {
        let finish = PanelFinish {
            seed: 5,
            texture_contrast: 0.0,
            texture_scale_mm: 50.0,
            fouling: Some(Fouling {
                cover: 0.25,
                scale_mm: 40.0,
                albedo: [0.0, 1.0, 0.0],
            }),
            caustics: Some(Caustics {
                strength: 1.0,
                scale_mm: 60.0,
            }),
        };
        let (mut green, mut gain, mut n) = (0, 0.0, 0);
        for y in (-600..600).step_by(7) {
            for z in (-600..600).step_by(7) {
                let (a, g) = finish.at([0.5, 0.5, 0.5], y as f32, z as f32);
                green += (a[1] > 0.75) as usize;
                gain += g;
                n += 1;
            }
        }
        let share = green as f32 / n as f32;
        assert!((0.08..0.45).contains(&share), "fouled share {share}");
        let mean = gain / n as f32;
        assert!((0.8..1.2).contains(&mean), "mean caustic gain {mean}");
    }

    #[test]
    fn shapes_are_hit_where_they_are() {
        let (r, t) = (Matrix3::identity(), Vector3::zeros());
        let ahead = Vector3::new(0.0f32, 0.0, 1.0);
        let aside = Vector3::new(0.3f32, 0.0, 1.0).normalize();
        let sphere = CameraShape::new(
            &Shape::Sphere {
                center_mm: [0.0, 0.0, 500.0],
                radius_mm: 20.0,
            },
            &r,
            &t,
        );
        let h = sphere.hit(&ahead, 600.0).unwrap();
        assert!((h.t - 480.0).abs() < 1e-3 && h.coverage == 1.0);
        assert!(sphere.hit(&aside, 600.0).is_none());
        let pole = CameraShape::new(
            &Shape::Cylinder {
                from_mm: [-500.0, 0.0, 300.0],
                to_mm: [500.0, 0.0, 300.0],
                radius_mm: 5.0,
            },
            &r,
            &t,
        );
        let h = pole.hit(&ahead, 600.0).unwrap();
        assert!((h.t - 295.0).abs() < 1e-2, "{}", h.t);
        assert!((h.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-3);
        assert!(pole.hit(&aside, 600.0).is_some());
        let up = Vector3::new(0.0f32, 0.2, 1.0).normalize();
        assert!(pole.hit(&up, 600.0).is_none());
        let fish = CameraShape::new(
            &Shape::Ellipsoid {
                center_mm: [0.0, 0.0, 400.0],
                semi_axes_mm: [100.0, 20.0, 30.0],
                axes: Matrix3::identity(),
            },
            &r,
            &t,
        );
        assert!((fish.hit(&ahead, 600.0).unwrap().t - 370.0).abs() < 1e-2);
        let along = Vector3::new(0.2f32, 0.0, 1.0).normalize();
        assert!(fish.hit(&along, 600.0).is_some(), "along its long axis");
        assert!(fish.hit(&up, 600.0).is_none(), "across its short one");
    }
}
