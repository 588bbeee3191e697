//! The light sources of the scene: daylight from above and lamps on the
//! vehicle, and the light each brings to a surface point after the water
//! ([`Medium`]) has taken its share on the way.
//!
//! A scene's [`Lighting`] is configuration in Σ_H (serde-deserialisable, the
//! tank's daylight by default). The renderer turns it into each camera's
//! optical frame once per image and asks it, for every surface point, for the
//! diffuse ambient light and each source's direction and irradiance there.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::water::{Medium, Radiance, Ray};

/// The scene's light sources, in Σ_H.
///
/// ```
/// use seadock_sim::{Lamp, Lighting};
/// // A night dive: no daylight, one lamp on the vehicle's nose.
/// let night = Lighting { daylight: None, lamps: vec![Lamp::default()], ..Lighting::default() };
/// assert!(night.lamps[0].half_angle_deg > 0.0);
/// assert!(Lighting::default().daylight.is_some());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lighting {
    /// Depth of Σ_H's origin (the vehicle) below the water surface, mm:
    /// daylight fades with a point's depth.
    pub depth_mm: f32,
    /// The world's downward direction in Σ_H (normalised on use); `[0, 0, 1]`
    /// for a level vehicle.
    pub down: [f32; 3],
    /// Daylight from above, if any.
    pub daylight: Option<Daylight>,
    /// Lamps on the vehicle.
    pub lamps: Vec<Lamp>,
}

impl Default for Lighting {
    /// The tank of section 5.1: daylight from above, no lamp, the vehicle 1 m
    /// down and level.
    fn default() -> Self {
        Lighting {
            depth_mm: 1000.0,
            down: [0.0, 0.0, 1.0],
            daylight: Some(Daylight::default()),
            lamps: Vec::new(),
        }
    }
}

/// Daylight: a direct beam from the refracted sun and diffuse light from
/// every direction, both given just below the surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Daylight {
    /// Direction toward the light, Σ_H (normalised on use).
    pub toward_light: [f32; 3],
    /// Irradiance of the direct beam on a surface facing it (1.0: a white
    /// surface facing it shows its full diffuse reflectance).
    pub irradiance: Radiance,
    /// Diffuse light from every direction, in the same units.
    pub ambient: Radiance,
}

impl Default for Daylight {
    /// Light falls from above (−z_H) and a little from ahead, with a third of
    /// its strength as diffuse light.
    fn default() -> Self {
        Daylight {
            toward_light: [-0.3, 0.15, -1.0],
            irradiance: [1.0; 3],
            ambient: [0.30; 3],
        }
    }
}

/// A lamp on the vehicle: a point source lighting a cone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lamp {
    /// Where the lamp sits, Σ_H, mm.
    pub position_mm: [f32; 3],
    /// The axis of its beam, Σ_H (normalised on use).
    pub direction: [f32; 3],
    /// Half the beam's opening angle, degrees; nothing outside it is lit.
    pub half_angle_deg: f32,
    /// Irradiance on a surface facing the lamp 1 m away on its axis, before
    /// the water takes its share; it falls with the square of the distance.
    pub intensity: Radiance,
}

impl Default for Lamp {
    /// A lamp 100 mm below the cameras, looking ahead with a 30° half-angle.
    fn default() -> Self {
        Lamp {
            position_mm: [0.0, 0.0, 100.0],
            direction: [1.0, 0.0, 0.0],
            half_angle_deg: 30.0,
            intensity: [1.0; 3],
        }
    }
}

impl Lamp {
    /// The distance from the lamp to `point_mm` (Σ_H) if the point lies in
    /// its cone, for a medium's backscatter of the beam.
    pub fn reaches(&self, point_mm: &Vector3<f32>) -> Option<f32> {
        let to_point = point_mm - Vector3::from(self.position_mm);
        let distance = to_point.norm();
        let axis = Vector3::from(self.direction).try_normalize(0.0)?;
        (distance > 0.0 && axis.dot(&to_point) >= distance * self.half_angle_deg.to_radians().cos())
            .then_some(distance)
    }
}

/// The light a source brings to one surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Incident {
    /// Unit direction from the point toward the source (camera frame).
    pub toward: Vector3<f32>,
    /// Irradiance on a surface facing the source.
    pub irradiance: Radiance,
}

/// A lamp in one camera's optical frame.
#[derive(Debug, Clone, Copy)]
struct CameraLamp {
    position: Vector3<f32>,
    axis: Vector3<f32>,
    cos_half_angle: f32,
    intensity: Radiance,
}

/// The lighting as one camera sees it: directions and positions in its
/// optical frame, with what it takes to ask the medium about them in Σ_H.
#[derive(Debug, Clone)]
pub(crate) struct CameraLights {
    /// Direction toward the daylight, its direct irradiance and its ambient.
    daylight: Option<(Vector3<f32>, Radiance, Radiance)>,
    lamps: Vec<CameraLamp>,
    /// Optical → Σ_H rotation, for the rays the medium is asked about.
    to_vehicle: Matrix3<f32>,
    /// Depth below the surface of the camera's centre, mm, and the world's
    /// down in the optical frame: a point's depth is `depth0 + down · p`.
    depth0_mm: f32,
    down: Vector3<f32>,
}

impl CameraLights {
    /// `lighting` seen from a camera whose optical frame turns into Σ_H by
    /// `to_vehicle` and whose centre is at `origin_mm` in Σ_H.
    pub fn new(lighting: &Lighting, to_vehicle: &Matrix3<f32>, origin_mm: &Vector3<f32>) -> Self {
        let to_camera = to_vehicle.transpose();
        let down_h = Vector3::from(lighting.down).normalize();
        let daylight = lighting.daylight.map(|d| {
            (
                to_camera * Vector3::from(d.toward_light).normalize(),
                d.irradiance,
                d.ambient,
            )
        });
        let lamps = lighting
            .lamps
            .iter()
            .map(|l| CameraLamp {
                position: to_camera * (Vector3::from(l.position_mm) - origin_mm),
                axis: to_camera * Vector3::from(l.direction).normalize(),
                cos_half_angle: l.half_angle_deg.to_radians().cos(),
                intensity: l.intensity,
            })
            .collect();
        CameraLights {
            daylight,
            lamps,
            to_vehicle: *to_vehicle,
            depth0_mm: lighting.depth_mm + down_h.dot(origin_mm),
            down: to_camera * down_h,
        }
    }

    /// The light reaching `point` (camera frame, mm), the water's share
    /// taken: calls `f` with each source's, and returns the diffuse ambient
    /// light there.
    #[inline]
    pub fn illuminate(
        &self,
        point: &Vector3<f32>,
        medium: &impl Medium,
        mut f: impl FnMut(Incident),
    ) -> Radiance {
        let mut ambient = [0.0; 3];
        if let Some((toward, irradiance, diffuse)) = &self.daylight {
            let left = medium.downwelling(self.depth_mm(point));
            ambient = std::array::from_fn(|c| diffuse[c] * left[c]);
            f(Incident {
                toward: *toward,
                irradiance: std::array::from_fn(|c| irradiance[c] * left[c]),
            });
        }
        for lamp in &self.lamps {
            let to_lamp = lamp.position - point;
            let distance_mm = to_lamp.norm();
            if distance_mm <= 0.0 {
                continue;
            }
            let toward = to_lamp / distance_mm;
            if lamp.axis.dot(&-toward) < lamp.cos_half_angle {
                continue;
            }
            let beam = Ray {
                origin_mm: self.to_vehicle * lamp.position,
                direction: self.to_vehicle * -toward,
            };
            let through = medium.transmittance(&beam, distance_mm);
            let falloff = (1000.0 / distance_mm).powi(2);
            f(Incident {
                toward,
                irradiance: std::array::from_fn(|c| lamp.intensity[c] * falloff * through[c]),
            });
        }
        ambient
    }

    #[inline]
    fn depth_mm(&self, point: &Vector3<f32>) -> f32 {
        self.depth0_mm + self.down.dot(point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ClearWater;

    fn incident(lights: &CameraLights, point: Vector3<f32>) -> Vec<Incident> {
        let mut out = Vec::new();
        lights.illuminate(&point, &ClearWater::default(), |i| out.push(i));
        out
    }

    fn ambient(lights: &CameraLights, point: Vector3<f32>) -> Radiance {
        lights.illuminate(&point, &ClearWater::default(), |_| {})
    }

    #[test]
    fn daylight_comes_from_above_with_its_ambient() {
        let lights = CameraLights::new(
            &Lighting::default(),
            &Matrix3::identity(),
            &Vector3::zeros(),
        );
        let seen = incident(&lights, Vector3::new(600.0, 0.0, 0.0));
        assert_eq!(seen.len(), 1);
        assert!(seen[0].toward.z < -0.9 && (seen[0].toward.norm() - 1.0).abs() < 1e-6);
        assert_eq!(seen[0].irradiance, [1.0; 3]);
        assert_eq!(ambient(&lights, Vector3::zeros()), [0.30; 3]);
    }

    #[test]
    fn a_lamp_lights_its_cone_fading_with_distance_and_red_first() {
        let lighting = Lighting {
            daylight: None,
            lamps: vec![Lamp {
                position_mm: [0.0, 0.0, 0.0],
                ..Lamp::default()
            }],
            ..Lighting::default()
        };
        let lights = CameraLights::new(&lighting, &Matrix3::identity(), &Vector3::zeros());
        assert_eq!(ambient(&lights, Vector3::x()), [0.0; 3]);
        let near = incident(&lights, Vector3::new(500.0, 0.0, 0.0));
        let far = incident(&lights, Vector3::new(1000.0, 0.0, 0.0));
        let [r, g, b] = far[0].irradiance;
        assert!(r < g && g < b && b < 1.0, "{:?}", far[0].irradiance);
        assert!(near[0].irradiance[2] > 3.0 * b);
        assert!((near[0].toward - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-6);
        // 45° off the axis lies outside the 30° cone, and so does the lamp itself.
        assert!(incident(&lights, Vector3::new(500.0, 500.0, 0.0)).is_empty());
        assert!(incident(&lights, Vector3::zeros()).is_empty());
    }

    #[test]
    fn lamps_and_depth_move_into_the_camera_frame() {
        let lighting = Lighting {
            lamps: vec![Lamp::default()],
            ..Lighting::default()
        };
        // The default mount's left camera: x_H = z_c, y_H = x_c, z_H = y_c,
        // its centre 89 mm to port of Σ_H's origin.
        let to_vehicle = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let lights = CameraLights::new(&lighting, &to_vehicle, &Vector3::new(0.0, -89.0, 0.0));
        // 800 mm ahead of the lamp, which sits 89 mm right of and 100 mm below
        // the camera.
        let lit = incident(&lights, Vector3::new(89.0, 100.0, 800.0));
        assert_eq!(lit.len(), 2);
        assert!((lit[1].toward - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-6);
        assert!((lit[0].toward.y + 0.9).abs() < 0.1, "daylight from above");
        assert!((lights.depth_mm(&Vector3::new(0.0, 250.0, 0.0)) - 1250.0).abs() < 1e-3);
    }

    #[test]
    fn a_lamp_reaches_the_points_of_its_cone() {
        let lamp = Lamp::default();
        let ahead = Vector3::new(600.0, 0.0, 100.0);
        assert_eq!(lamp.reaches(&ahead), Some(600.0));
        assert_eq!(lamp.reaches(&Vector3::new(600.0, 600.0, 100.0)), None);
        assert_eq!(lamp.reaches(&Vector3::new(-600.0, 0.0, 100.0)), None);
        assert_eq!(lamp.reaches(&Vector3::new(0.0, 0.0, 100.0)), None);
    }

    #[test]
    fn lighting_reads_from_a_scene_file() {
        let night: Lighting =
            serde_json::from_str(r#"{"daylight": null, "lamps": [{"half_angle_deg": 20}]}"#)
                .unwrap();
        assert_eq!(night.daylight, None);
        assert_eq!(night.lamps[0].half_angle_deg, 20.0);
        assert_eq!(night.lamps[0].intensity, Lamp::default().intensity);
        assert!(serde_json::from_str::<Lighting>(r#"{"sun": 1}"#).is_err());
    }
}
