//! Domain randomisation: from a seed, a [`FrameScene`] unlike the default
//! one — a panel of another size, place, paint and finish with open water
//! around it, daylight from another angle and strength, floats and hoses in
//! the balls' colours near the marker, poles, cables and fish across the
//! balls, particles and bubbles, and a sensor with shot noise, motion blur
//! and JPEG compression. The same seed gives the same scene.
//!
//! Colours are drawn from wide families (grey, white, yellow and rusty
//! panels; red and orange floats), not from the marker's exact paint, so that
//! a front end tested on them is not tested on one renderer's colours.

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use seadock_core::camera::{Side, StereoRig};
use seadock_core::geometry::{MarkerPose, Point, Vehicle};
use seadock_core::marker::MarkerModel;

use crate::extras::{
    Caustics, Fouling, FrameScene, PanelFinish, Particle, Role, SceneObject, SensorEffects, Shape,
};
use crate::scene::SceneConfig;
use crate::water::Radiance;

/// Draws random scenes around a base scene (whose water it keeps), each part
/// switchable: a robustness study runs with and without distractors or
/// occluders.
///
/// ```
/// use seadock_core::{camera::StereoRig, geometry::MarkerPose, marker::MarkerModel};
/// use seadock_sim::{SceneConfig, SceneRandomizer};
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let pose = MarkerPose::from_parts(nalgebra::Vector3::new(600.0, 0.0, 0.0), Default::default());
/// let randomizer = SceneRandomizer::new(SceneConfig::default());
/// let a = randomizer.scene(7, &pose, &rig, &marker);
/// assert_eq!(a, randomizer.scene(7, &pose, &rig, &marker));
/// assert_ne!(a, randomizer.scene(8, &pose, &rig, &marker));
/// let calm = SceneRandomizer { occluders: false, ..randomizer };
/// assert!(calm.scene(7, &pose, &rig, &marker).frame.objects.iter().all(|o| o.name != "pole"));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SceneRandomizer {
    /// The scene randomised: its water is kept, its station and light varied.
    pub base: SceneConfig,
    /// Floats and hoses in ball colours near the marker, green growth on the panel.
    pub distractors: bool,
    /// Poles, cables and fish across the balls.
    pub occluders: bool,
    /// Suspended particles and bubbles.
    pub particles: bool,
    /// Shot noise, motion blur and JPEG compression.
    pub sensor: bool,
}

/// A drawn scene and what its ground truth says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomScene {
    /// The seed it was drawn from.
    pub seed: u64,
    /// The scene.
    pub frame: FrameScene,
    /// The panel's paint family.
    pub paint: Paint,
}

/// The paint families of a random panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Paint {
    /// Grey steel or concrete.
    Grey,
    /// White paint.
    White,
    /// Yellow safety paint.
    Yellow,
    /// Rusted steel.
    Rusty,
}

/// An object of a random scene, as `truth.jsonl` records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectRecord {
    /// What it is ("red float", "pole", "fish").
    pub name: String,
    /// Why it is there.
    pub role: Role,
}

/// A ball's share hidden by the scene's objects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OcclusionRecord {
    /// The ball's name.
    pub ball: String,
    /// The share of its disc hidden in the camera that sees most of it
    /// hidden (0..1, two decimals).
    pub hidden: f64,
}

/// The fields a random scene adds to a frame's truth record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneRecord {
    /// The scene's seed: [`SceneRandomizer::scene`] with it draws it again.
    pub scene_seed: u64,
    /// The panel's paint.
    pub panel: Paint,
    /// The objects in the water.
    pub objects: Vec<ObjectRecord>,
    /// Each ball's hidden share.
    pub occlusion: Vec<OcclusionRecord>,
    /// The JPEG quality, if compressed.
    pub jpeg_quality: Option<u8>,
}

impl RandomScene {
    /// The truth fields of this scene, given each ball's hidden share (from
    /// [`Renderer::occluded_fraction`](crate::Renderer::occluded_fraction)).
    pub fn record(&self, marker: &MarkerModel, hidden: &[f64]) -> SceneRecord {
        SceneRecord {
            scene_seed: self.seed,
            panel: self.paint,
            objects: self
                .frame
                .objects
                .iter()
                .map(|o| ObjectRecord {
                    name: o.name.clone(),
                    role: o.role,
                })
                .collect(),
            occlusion: marker
                .balls()
                .iter()
                .zip(hidden)
                .map(|(b, h)| OcclusionRecord {
                    ball: b.name.clone(),
                    hidden: (h * 100.0).round() / 100.0,
                })
                .collect(),
            jpeg_quality: self.frame.sensor.and_then(|s| s.jpeg_quality),
        }
    }
}

/// A uniform draw in `[a, b)`.
fn u(rng: &mut Pcg64Mcg, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.random::<f64>()
}

/// A colour varied in brightness by ±`spread` and in each channel a little.
fn vary(rng: &mut Pcg64Mcg, base: [f64; 3], spread: f64) -> Radiance {
    let gain = u(rng, 1.0 - spread, 1.0 + spread);
    base.map(|c| (c * gain * u(rng, 0.9, 1.1)).clamp(0.0, 0.95) as f32)
}

/// A unit vector perpendicular to unit `v`.
fn perpendicular(v: &Vector3<f64>) -> Vector3<f64> {
    let other = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    v.cross(&other).normalize()
}

impl SceneRandomizer {
    /// Every part randomised around `base`.
    pub fn new(base: SceneConfig) -> Self {
        SceneRandomizer {
            base,
            distractors: true,
            occluders: true,
            particles: true,
            sensor: true,
        }
    }

    /// The scene of `seed` for the marker at `pose` seen by `rig`: the
    /// occluders are placed on the lines of sight to the balls at this pose.
    pub fn scene(
        &self,
        seed: u64,
        pose: &MarkerPose,
        rig: &StereoRig,
        marker: &MarkerModel,
    ) -> RandomScene {
        // A stream of its own, not the sensor noise's of the same seed.
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5ce7_e5ee_d000_0000);
        let rng = &mut rng;
        let mut frame = FrameScene::plain(&self.base);

        // The station: smaller or offset panels leave open water in view.
        let s = &mut frame.station;
        s.panel_offset_mm = u(rng, 35.0, 90.0);
        s.panel_half_width_mm = u(rng, 150.0, 450.0);
        s.panel_half_height_mm = u(rng, 150.0, 550.0);
        s.panel_center_mm = [u(rng, -150.0, 150.0), u(rng, -150.0, 150.0)];
        let paint = match rng.random::<f64>() {
            p if p < 0.35 => Paint::Grey,
            p if p < 0.55 => Paint::White,
            p if p < 0.75 => Paint::Yellow,
            _ => Paint::Rusty,
        };
        s.panel_albedo = match paint {
            Paint::Grey => vary(rng, [0.38, 0.38, 0.37], 0.3),
            Paint::White => vary(rng, [0.72, 0.72, 0.70], 0.12),
            Paint::Yellow => vary(rng, [0.70, 0.52, 0.06], 0.2),
            Paint::Rusty => vary(rng, [0.36, 0.15, 0.06], 0.3),
        };
        let fouling = (self.distractors && rng.random_bool(0.5)).then(|| Fouling {
            cover: u(rng, 0.03, 0.2) as f32,
            scale_mm: u(rng, 15.0, 60.0) as f32,
            albedo: vary(rng, [0.06, 0.30, 0.05], 0.3),
        });
        let caustics = rng.random_bool(0.7).then(|| Caustics {
            strength: u(rng, 0.3, 1.5) as f32,
            scale_mm: u(rng, 40.0, 160.0) as f32,
        });
        frame.panel_finish = Some(PanelFinish {
            seed: rng.random(),
            texture_contrast: u(rng, 0.0, 0.35) as f32,
            texture_scale_mm: u(rng, 15.0, 120.0) as f32,
            fouling,
            caustics,
        });

        // Daylight from above at up to 50° off the vertical, its strength
        // flickering with the waves' focusing.
        if let Some(day) = &mut frame.lighting.daylight {
            let (zenith, azimuth) = (
                u(rng, 0.0, 50.0).to_radians(),
                u(rng, 0.0, 360.0).to_radians(),
            );
            day.toward_light = [
                (zenith.sin() * azimuth.cos()) as f32,
                (zenith.sin() * azimuth.sin()) as f32,
                -zenith.cos() as f32,
            ];
            let flicker = u(rng, 0.6, 1.3) as f32;
            day.irradiance = day.irradiance.map(|c| c * flicker);
            let ambient = u(rng, 0.7, 1.2) as f32;
            day.ambient = day.ambient.map(|c| c * ambient);
        }

        let panel_x = frame.station.panel_offset_mm;
        if self.distractors {
            self.distractors(rng, panel_x, &mut frame.objects);
        }
        if self.occluders {
            occluders(rng, pose, rig, marker, &mut frame.objects);
        }
        if self.particles {
            frame.particles = particles(rng, pose);
        }
        if self.sensor && rng.random_bool(0.85) {
            frame.sensor = Some(SensorEffects {
                full_well_electrons: u(rng, 1500.0, 20_000.0) as f32,
                motion_blur_px: if rng.random_bool(0.5) {
                    u(rng, 0.5, 4.0) as f32
                } else {
                    0.0
                },
                motion_angle_deg: u(rng, 0.0, 180.0) as f32,
                jpeg_quality: rng.random_bool(0.7).then(|| u(rng, 35.0, 96.0) as u8),
            });
        }
        RandomScene { seed, frame, paint }
    }

    /// Floats (red or orange spheres) and a blue hose near the marker, in
    /// front of the panel at `panel_x`.
    fn distractors(&self, rng: &mut Pcg64Mcg, panel_x: f64, objects: &mut Vec<SceneObject>) {
        let floats = [0.6, 0.25].iter().filter(|&&p| rng.random_bool(p)).count();
        for _ in 0..floats {
            let orange = rng.random_bool(0.4);
            let radius = u(rng, 18.0, 50.0);
            let (angle, distance) = (u(rng, 0.0, std::f64::consts::TAU), u(rng, 110.0, 230.0));
            objects.push(SceneObject {
                name: if orange { "orange float" } else { "red float" }.into(),
                role: Role::Distractor,
                shape: Shape::Sphere {
                    center_mm: [
                        panel_x - radius - u(rng, 0.0, 60.0),
                        distance * angle.cos(),
                        distance * angle.sin(),
                    ],
                    radius_mm: radius,
                },
                albedo: if orange {
                    vary(rng, [0.80, 0.22, 0.02], 0.15)
                } else {
                    vary(rng, [0.75, 0.04, 0.04], 0.15)
                },
            });
        }
        if rng.random_bool(0.5) {
            let radius = u(rng, 7.0, 15.0);
            let (angle, pass) = (u(rng, 0.0, std::f64::consts::PI), u(rng, 90.0, 200.0));
            let (along, across) = (
                Vector3::new(0.0, angle.cos(), angle.sin()),
                Vector3::new(0.0, -angle.sin(), angle.cos()),
            );
            let x = panel_x - radius - u(rng, 0.0, 20.0);
            let mid = Vector3::new(x, 0.0, 0.0) + across * pass;
            let (a, b) = (mid - along * 700.0, mid + along * 700.0);
            objects.push(SceneObject {
                name: "blue hose".into(),
                role: Role::Distractor,
                shape: Shape::Cylinder {
                    from_mm: a.into(),
                    to_mm: b.into(),
                    radius_mm: radius,
                },
                albedo: vary(rng, [0.03, 0.10, 0.62], 0.2),
            });
        }
    }
}

/// Poles, cables and fish placed across the lines of sight to random balls.
fn occluders(
    rng: &mut Pcg64Mcg,
    pose: &MarkerPose,
    rig: &StereoRig,
    marker: &MarkerModel,
    objects: &mut Vec<SceneObject>,
) {
    let count = [0.6, 0.25].iter().filter(|&&p| rng.random_bool(p)).count();
    let eye_h = Side::BOTH
        .map(|side| rig.camera_from_vehicle(side).inverse().translation_mm())
        .iter()
        .sum::<Vector3<f64>>()
        / 2.0;
    let eye = pose
        .inverse()
        .apply(&Point::<Vehicle>::new(eye_h.x, eye_h.y, eye_h.z))
        .mm()
        .coords;
    for _ in 0..count {
        let ball = &marker.balls()[rng.random_range(0..marker.balls().len())];
        let c = ball.center.mm().coords;
        let sight = (eye - c).normalize();
        // Near the ball (a fifth of the way or less): farther in front, the
        // stereo parallax would put it across the ball in one camera only.
        let s = u(rng, 0.05, 0.2);
        let e1 = perpendicular(&sight);
        let e2 = sight.cross(&e1);
        let theta = u(rng, 0.0, std::f64::consts::TAU);
        let axis = e1 * theta.cos() + e2 * theta.sin();
        let side = sight.cross(&axis);
        // Off the line of sight by half to 1.2 of the ball's apparent radius
        // there, so that usually a part of the ball stays visible (a thick
        // pole or a fish may hide it all in one camera: the truth records
        // the hidden share).
        let shift = u(rng, 0.5, 1.2) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let at = c + (eye - c) * s + side * (shift * ball.radius_mm() * (1.0 - s));
        let kind = rng.random::<f64>();
        let object = if kind < 0.4 {
            let radius = u(rng, 5.0, 14.0);
            SceneObject {
                name: "pole".into(),
                role: Role::Occluder,
                shape: Shape::Cylinder {
                    from_mm: (at - axis * 900.0).into(),
                    to_mm: (at + axis * 900.0).into(),
                    radius_mm: radius,
                },
                albedo: vary(rng, [0.25, 0.25, 0.24], 0.4),
            }
        } else if kind < 0.7 {
            SceneObject {
                name: "cable".into(),
                role: Role::Occluder,
                shape: Shape::Cylinder {
                    from_mm: (at - axis * 900.0).into(),
                    to_mm: (at + axis * 900.0).into(),
                    radius_mm: u(rng, 1.5, 5.0),
                },
                albedo: if rng.random_bool(0.5) {
                    vary(rng, [0.04, 0.04, 0.04], 0.3)
                } else {
                    vary(rng, [0.60, 0.50, 0.08], 0.2)
                },
            }
        } else {
            SceneObject {
                name: "fish".into(),
                role: Role::Occluder,
                shape: Shape::Ellipsoid {
                    center_mm: at.into(),
                    semi_axes_mm: [u(rng, 45.0, 110.0), u(rng, 10.0, 22.0), u(rng, 15.0, 35.0)],
                    axes: Matrix3::from_columns(&[axis, sight.cross(&axis), sight]),
                },
                albedo: vary(rng, [0.34, 0.37, 0.40], 0.25),
            }
        };
        objects.push(object);
    }
}

/// Particles (up to 250, a fraction of a millimetre) and bubbles (a dozen,
/// up to 2.5 mm) in the water between the cameras and the marker, Σ_H.
fn particles(rng: &mut Pcg64Mcg, pose: &MarkerPose) -> Vec<Particle> {
    let reach = (pose.translation_mm().x * 0.95).clamp(100.0, 900.0);
    let count = rng.random_range(0..250usize);
    let bubbles = rng.random_range(0..12usize);
    (0..count + bubbles)
        .map(|i| {
            let x = u(rng, 60.0, reach);
            let bubble = i >= count;
            let (radius, bright) = if bubble {
                (u(rng, 0.8, 2.5), u(rng, 0.8, 1.4))
            } else {
                (u(rng, 0.15, 0.8), u(rng, 0.25, 0.9))
            };
            Particle {
                position_mm: [
                    x as f32,
                    (u(rng, -0.55, 0.55) * x) as f32,
                    (u(rng, -0.42, 0.42) * x) as f32,
                ],
                radius_mm: radius as f32,
                radiance: [0.92, 0.97, 1.0].map(|c| (c * bright) as f32),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RenderOptions, Renderer};
    use seadock_core::geometry::rotation_from_rpy_deg;

    fn pose() -> MarkerPose {
        MarkerPose::from_parts(
            Vector3::new(550.0, 20.0, -10.0),
            rotation_from_rpy_deg(2.0, -4.0, 12.0),
        )
    }

    #[test]
    fn the_same_seed_draws_the_same_scene_and_pixels() {
        let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
        let randomizer = SceneRandomizer::new(SceneConfig::default());
        let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
        let options = RenderOptions::default();
        let draw = |seed| {
            let scene = randomizer.scene(seed, &pose(), &rig, &marker);
            renderer
                .render_scene(&pose(), &options, &scene.frame, seed)
                .unwrap()
        };
        let (a, b, c) = (draw(11), draw(11), draw(12));
        assert_eq!((&a.left, &a.right), (&b.left, &b.right));
        assert_ne!(a.left, c.left);
    }

    #[test]
    fn scenes_vary_and_each_part_switches_off() {
        let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
        let all = SceneRandomizer::new(SceneConfig::default());
        let scenes: Vec<_> = (0..40)
            .map(|s| all.scene(s, &pose(), &rig, &marker))
            .collect();
        let any = |f: &dyn Fn(&RandomScene) -> bool| scenes.iter().any(f);
        assert!(any(&|s| s.paint == Paint::Rusty) && any(&|s| s.paint == Paint::White));
        assert!(any(&|s| s
            .frame
            .objects
            .iter()
            .any(|o| o.name == "blue hose")));
        assert!(any(&|s| s
            .frame
            .objects
            .iter()
            .any(|o| o.role == Role::Occluder)));
        assert!(any(&|s| s
            .frame
            .sensor
            .is_some_and(|e| e.jpeg_quality.is_some())));
        assert!(any(&|s| s.frame.station.panel_half_width_mm < 250.0));
        let none = SceneRandomizer {
            distractors: false,
            occluders: false,
            particles: false,
            sensor: false,
            ..all
        };
        for s in 0..20 {
            let scene = none.scene(s, &pose(), &rig, &marker);
            assert!(scene.frame.objects.is_empty() && scene.frame.particles.is_empty());
            assert!(scene.frame.sensor.is_none());
            assert!(scene.frame.panel_finish.unwrap().fouling.is_none());
        }
    }
}
