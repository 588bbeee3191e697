//! A physically based water: absorption, scattering and backscattering per
//! colour channel, the daylight's diffuse attenuation, and what they do to a
//! camera's view in Akkaynak & Treibitz's revised image formation model
//! (CVPR 2018, "A revised underwater image formation model").
//!
//! For a surface at range `z` the camera receives, per channel,
//!
//! ```text
//!   I = J e^{−c z}                              direct, unscattered: sharp
//!     + J (e^{−β_D z} − e^{−c z})               forward-scattered: blurred
//!     + B∞ (1 − e^{−β_B z})                     backscatter (veiling light)
//! ```
//!
//! with `c = a + b` the beam attenuation, `β_D = a + b_b` the attenuation of
//! everything that still arrives from the surface's direction (light scattered
//! by a small forward angle is displaced, not lost; this is why Akkaynak &
//! Treibitz measure `β_D < c`), and `β_B = c` for the veiling light, which
//! builds up from single scattering along the path as in Jaffe (1990, IEEE JOE
//! 15(2)) and McGlamery (1980). The renderer asks [`Medium::path_from`], with
//! the camera's [`Veil`] ([`Medium::view`]), for `β_D` and the backscatter;
//! [`Medium::across_pixels`] then keeps the share
//! `e^{−b_f z}` (`b_f = b − b_b`) of each pixel sharp and blurs the rest
//! (the forward-scatter blur of `water::blur`), so that exactly `e^{−c z}` of the
//! surface stays unscattered.
//!
//! The veiling light `B∞ = ¼ E₀ b/c` is the radiance of an infinite path lit
//! by the scalar irradiance `E₀` of the daylight at the camera's depth, after
//! `e^{−K_d depth}`, scattered isotropically (path radiance saturates at
//! `b E₀ /(4π c)`; the renderer's radiance unit is π times the physical one,
//! a white surface facing an irradiance showing that irradiance), brighter
//! looking up toward the surface than down. Vehicle lamps add their own
//! backscatter: the light of each lamp's cone scattered back along the ray,
//! integrated numerically.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use seadock_core::camera::Camera;

use super::{Medium, PathOptics, Radiance, RadianceImage, Ray};
use super::{blur, fastexp};
use crate::lighting::Lighting;

/// A water given by its inherent optical properties per colour channel
/// (red, green, blue at 600, 525 and 450 nm), all per metre. Build one from
/// a Jerlov type ([`PhysicalWater::jerlov`]), add sediment
/// ([`PhysicalWater::turbid`]), or give the numbers (`kind = "physical"` in
/// a scene file).
///
/// ```
/// use nalgebra::Vector3;
/// use seadock_sim::{JerlovType, Lighting, Medium, PhysicalWater, Ray};
/// let water = PhysicalWater::jerlov(JerlovType::C3);
/// let ahead = Ray { origin_mm: Vector3::zeros(), direction: Vector3::x() };
/// let path = water.path(&ahead, 500.0, &Lighting::default());
/// // Half a metre of coastal water: the green survives best, and the
/// // veiling light is greenish.
/// let [r, g, b] = path.transmittance;
/// assert!(g > r && g > b);
/// assert!(path.in_scattered[1] > path.in_scattered[2]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicalWater {
    /// Absorption `a`, m⁻¹.
    pub absorption_per_m: [f32; 3],
    /// Scattering `b`, m⁻¹.
    pub scattering_per_m: [f32; 3],
    /// Backscattering `b_b` (the part of `b` into the backward hemisphere), m⁻¹.
    pub backscattering_per_m: [f32; 3],
    /// Diffuse attenuation of the downwelling daylight `K_d`, m⁻¹.
    pub kd_per_m: [f32; 3],
    /// Width of one forward-scattering event, degrees: the core of the
    /// forward peak. Petzold's (1972) measured phase functions fall roughly as
    /// θ⁻² between 0.1° and 10°, which spreads the forward-scattered power
    /// about evenly over the logarithm of the angle, half of it within ≈1°
    /// (the presets' value). A Gaussian of this width stands for the real,
    /// peaked and heavy-tailed point spread; the tail's light is left to the
    /// veiling light.
    pub forward_angle_deg: f32,
}

impl Default for PhysicalWater {
    /// Jerlov type I, the clearest ocean.
    fn default() -> Self {
        PhysicalWater::jerlov(crate::JerlovType::I)
    }
}

/// [`PhysicalWater::forward_angle_deg`] of the presets, degrees.
pub(crate) const FORWARD_ANGLE_DEG: f32 = 1.0;

/// The share of the scalar irradiance an isotropic scatterer sends into one
/// view, in the renderer's radiance unit: π · 1/(4π).
const ISOTROPIC_VIEW_SHARE: f32 = 0.25;

/// Samples along a ray for a lamp's backscatter (geometrically spaced).
const LAMP_SAMPLES: usize = 24;
/// Nearest sample of a lamp's backscatter, mm; and no lamp irradiance is
/// taken from closer than this to the lamp (its housing).
const LAMP_NEAR_MM: f32 = 20.0;

impl PhysicalWater {
    /// The beam attenuation `c = a + b`, m⁻¹.
    #[inline]
    pub fn attenuation_per_m(&self) -> [f32; 3] {
        std::array::from_fn(|c| self.absorption_per_m[c] + self.scattering_per_m[c])
    }

    /// The share of a surface's light that crosses `length_mm` unscattered,
    /// `e^{−c z}`: what stays sharp.
    #[inline]
    pub fn unscattered(&self, length_mm: f32) -> [f32; 3] {
        let c = self.attenuation_per_m();
        fastexp::exp3(std::array::from_fn(|ch| -c[ch] * length_mm / 1000.0))
    }

    /// Forward scattering `b_f = b − b_b`, m⁻¹.
    #[inline]
    pub fn forward_scattering_per_m(&self) -> [f32; 3] {
        std::array::from_fn(|c| (self.scattering_per_m[c] - self.backscattering_per_m[c]).max(0.0))
    }

    /// The veiling light `B∞` along `ray` under `lighting`: the radiance of an
    /// endless path lit by daylight (lamps not included).
    #[inline]
    pub fn veiling_light(&self, ray: &Ray, lighting: &Lighting) -> Radiance {
        self.view(&ray.origin_mm, lighting).along(&ray.direction)
    }

    /// The lamps' light scattered back along `ray` over its first `length_mm`:
    /// `∫ (b_b / 2π) E_lamp(s) e^{−c s} ds` over the points in each cone (in
    /// the renderer's unit, times π), the backward hemisphere taken as
    /// uniform — a lamp beside the camera lights the water it looks at from
    /// behind, at scattering angles near 180°.
    #[inline]
    fn lamp_backscatter(&self, ray: &Ray, length_mm: f32, lighting: &Lighting) -> Radiance {
        let mut out = [0.0f32; 3];
        if lighting.lamps.is_empty() {
            return out;
        }
        let c = self.attenuation_per_m();
        let slowest = c.iter().copied().fold(f32::INFINITY, f32::min).max(0.05);
        // Beyond eight attenuation lengths (both ways) nothing comes back.
        let far = length_mm.min(8.0 / slowest * 1000.0);
        if far <= LAMP_NEAR_MM {
            return out;
        }
        let ratio = (far / LAMP_NEAR_MM).powf(1.0 / LAMP_SAMPLES as f32);
        let mut s0 = LAMP_NEAR_MM;
        for _ in 0..LAMP_SAMPLES {
            let s1 = s0 * ratio;
            let s = 0.5 * (s0 + s1);
            let point = ray.origin_mm + ray.direction * s;
            let back = self.unscattered(s);
            for lamp in &lighting.lamps {
                let Some(distance) = lamp.reaches(&point) else {
                    continue;
                };
                let distance = distance.max(LAMP_NEAR_MM);
                let falloff = (1000.0 / distance).powi(2);
                let through = self.transmittance(ray, distance);
                for ch in 0..3 {
                    out[ch] += 0.5
                        * self.backscattering_per_m[ch]
                        * lamp.intensity[ch]
                        * falloff
                        * through[ch]
                        * back[ch]
                        * (s1 - s0)
                        / 1000.0;
                }
            }
            s0 = s1;
        }
        out
    }
}

/// What the daylight's veiling light is for every ray from one origin
/// ([`PhysicalWater`]'s [`Medium::View`]): `B∞` of a horizontal ray and the
/// way down, toward which `B∞` dims. The daylight left at the origin's
/// depth (an exponential per channel) and the normalisation of the way down
/// were a third of the water's work per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Veil {
    /// `¼ E₀ b/c` per channel at the origin; `None` without daylight.
    horizontal: Option<Radiance>,
    /// The unit way down, Σ_H.
    down: Vector3<f32>,
}

impl Veil {
    /// `B∞` along unit `direction`: looking up toward the lit surface is
    /// brighter than looking down (the radiance distribution in water;
    /// ClearWater's same approximation).
    #[inline]
    fn along(&self, direction: &Vector3<f32>) -> Radiance {
        let Some(horizontal) = self.horizontal else {
            return [0.0; 3];
        };
        let gain = 1.0 - 0.6 * direction.dot(&self.down).clamp(-1.0, 1.0);
        horizontal.map(|b| b * gain)
    }
}

impl Medium for PhysicalWater {
    type View = Veil;

    fn view(&self, origin_mm: &Vector3<f32>, lighting: &Lighting) -> Veil {
        let down = Vector3::from(lighting.down)
            .try_normalize(0.0)
            .unwrap_or_else(Vector3::z);
        let horizontal = lighting.daylight.as_ref().map(|day| {
            let left = self.downwelling(lighting.depth_mm + down.dot(origin_mm));
            let c = self.attenuation_per_m();
            std::array::from_fn(|ch| {
                let e0 = (day.irradiance[ch] + day.ambient[ch]) * left[ch];
                let albedo = if c[ch] > 0.0 {
                    self.scattering_per_m[ch] / c[ch]
                } else {
                    0.0
                };
                ISOTROPIC_VIEW_SHARE * e0 * albedo
            })
        });
        Veil { horizontal, down }
    }

    #[inline]
    fn path_from(&self, view: &Veil, ray: &Ray, length_mm: f32, lighting: &Lighting) -> PathOptics {
        let veil = view.along(&ray.direction);
        let lamps = self.lamp_backscatter(ray, length_mm, lighting);
        let unscattered = self.unscattered(length_mm);
        PathOptics {
            transmittance: self.transmittance(ray, length_mm),
            in_scattered: std::array::from_fn(|c| veil[c] * (1.0 - unscattered[c]) + lamps[c]),
        }
    }

    #[inline]
    fn open_water_from(&self, view: &Veil, ray: &Ray, lighting: &Lighting) -> Radiance {
        let veil = view.along(&ray.direction);
        let lamps = self.lamp_backscatter(ray, f32::INFINITY, lighting);
        std::array::from_fn(|c| veil[c] + lamps[c])
    }

    /// `e^{−β_D z}` with `β_D = a + b_b`: the light that arrives, sharp or
    /// forward-scattered (a lamp's forward-scattered light still lights).
    #[inline]
    fn transmittance(&self, _ray: &Ray, length_mm: f32) -> [f32; 3] {
        fastexp::exp3(std::array::from_fn(|c| {
            let beta_d = self.absorption_per_m[c] + self.backscattering_per_m[c];
            -beta_d * length_mm / 1000.0
        }))
    }

    #[inline]
    fn downwelling(&self, depth_mm: f32) -> [f32; 3] {
        let metres = depth_mm.max(0.0) / 1000.0;
        fastexp::exp3(self.kd_per_m.map(|k| -k * metres))
    }

    fn across_pixels(&self, camera: &Camera, image: &mut RadianceImage) {
        let k = camera.intrinsics();
        let focal_px = (k.fx * k.fy).sqrt() as f32;
        blur::forward_scatter(
            image,
            self.forward_scattering_per_m(),
            focal_px * self.forward_angle_deg.to_radians(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JerlovType, Lamp};

    fn ahead() -> Ray {
        Ray {
            origin_mm: Vector3::zeros(),
            direction: Vector3::x(),
        }
    }

    #[test]
    fn each_channel_stays_sharp_as_exp_minus_c_z() {
        for t in [JerlovType::I, JerlovType::C3, JerlovType::C9] {
            let water = PhysicalWater::jerlov(t);
            let c = water.attenuation_per_m();
            let bf = water.forward_scattering_per_m();
            for z_mm in [100.0f32, 400.0, 800.0, 2000.0] {
                let arrives = water
                    .path(&ahead(), z_mm, &Lighting::default())
                    .transmittance;
                for ch in 0..3 {
                    // What the path passes, less the share across_pixels blurs.
                    let sharp = arrives[ch] * (-bf[ch] * z_mm / 1000.0).exp();
                    let expected = (-c[ch] * z_mm / 1000.0).exp();
                    assert!(
                        (sharp - expected).abs() <= 1e-5 * expected.max(1e-3),
                        "{t} ch {ch} at {z_mm} mm: {sharp} vs {expected}"
                    );
                    let unscattered = water.unscattered(z_mm)[ch];
                    assert!(
                        (unscattered - expected).abs() <= 1e-6 * expected,
                        "{unscattered}"
                    );
                }
            }
        }
    }

    #[test]
    fn veiling_light_approaches_b_infinity_and_follows_the_daylight() {
        let water = PhysicalWater::jerlov(JerlovType::C5);
        let lighting = Lighting::default();
        let b_inf = water.veiling_light(&ahead(), &lighting);
        assert_eq!(water.open_water(&ahead(), &lighting), b_inf);
        let mut last = [0.0; 3];
        for z in [100.0, 500.0, 2000.0, 6000.0] {
            let v = water.path(&ahead(), z, &lighting).in_scattered;
            for ch in 0..3 {
                assert!(v[ch] > last[ch] && v[ch] <= b_inf[ch], "{v:?} at {z} mm");
            }
            last = v;
        }
        for ch in 0..3 {
            assert!(
                (b_inf[ch] - last[ch]) / b_inf[ch] < 1e-4,
                "{last:?} vs {b_inf:?}"
            );
        }
        // Deeper is darker; at night the daylight's veil is gone.
        let deep = Lighting {
            depth_mm: 5000.0,
            ..Lighting::default()
        };
        let deeper = water.veiling_light(&ahead(), &deep);
        assert!((0..3).all(|c| deeper[c] < b_inf[c]));
        let night = Lighting {
            daylight: None,
            ..Lighting::default()
        };
        assert_eq!(water.open_water(&ahead(), &night), [0.0; 3]);
    }

    #[test]
    fn a_lamp_lights_the_water_in_its_cone_and_more_in_turbid_water() {
        let night = Lighting {
            daylight: None,
            lamps: vec![Lamp::default()],
            ..Lighting::default()
        };
        let clear = PhysicalWater::jerlov(JerlovType::I);
        let silty = PhysicalWater::turbid(5.0, JerlovType::C1);
        let glow = |w: &PhysicalWater, ray: &Ray| w.path(ray, 1000.0, &night).in_scattered;
        let (c, s) = (glow(&clear, &ahead()), glow(&silty, &ahead()));
        assert!(c.iter().all(|&v| v > 0.0));
        assert!((0..3).all(|ch| s[ch] > 5.0 * c[ch]), "{c:?} vs {s:?}");
        // Looking backward (away from the cone) the water stays black.
        let behind = Ray {
            origin_mm: Vector3::zeros(),
            direction: -Vector3::x(),
        };
        assert_eq!(glow(&silty, &behind), [0.0; 3]);
        // A longer path collects more of the cone.
        let short = silty.path(&ahead(), 200.0, &night).in_scattered;
        assert!((0..3).all(|ch| short[ch] < s[ch]));
    }

    #[test]
    fn daylight_fades_by_kd_and_reads_from_a_scene_file() {
        let water = PhysicalWater::jerlov(JerlovType::C3);
        let left = water.downwelling(2000.0);
        for (l, k) in left.iter().zip(water.kd_per_m) {
            assert!((l - (-2.0 * k).exp()).abs() < 1e-6);
        }
        let parsed: PhysicalWater =
            serde_json::from_str(r#"{"absorption_per_m": [1.0, 0.5, 0.2]}"#).unwrap();
        assert_eq!(parsed.absorption_per_m, [1.0, 0.5, 0.2]);
        assert_eq!(parsed.kd_per_m, PhysicalWater::default().kd_per_m);
        assert!(serde_json::from_str::<PhysicalWater>(r#"{"c": 1}"#).is_err());
    }
}
