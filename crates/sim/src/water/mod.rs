//! The optics of the water: the one seam where a water model plugs into the
//! renderer.
//!
//! A [`Medium`] answers, for a ray from an origin in a direction (both in
//! Σ_H) over a path length, what the water does to radiance along it: the
//! share of each colour channel that gets through ([`PathOptics::transmittance`])
//! and the light it scatters into the ray on the way ([`PathOptics::in_scattered`],
//! the veiling light or backscatter, which may depend on the [`Lighting`]: a
//! vehicle lamp's cone lights the water in front of the camera). It also gives
//! the radiance of a ray that meets nothing ([`Medium::open_water`]), how much
//! daylight is left at a depth ([`Medium::downwelling`]), and its effects
//! across pixels, given the camera and the range seen in each pixel
//! ([`Medium::across_pixels`], forward-scatter blur that grows with range).
//! The light reaching a surface from a lamp is attenuated by the same medium
//! ([`Medium::transmittance`]), so lamps and daylight fade with the water.
//! What every ray from one camera shares ([`Medium::View`]) is worked out
//! once per camera and frame, not once per pixel.
//!
//! [`ClearWater`] is the tank water of section 5.1, the default.
//! [`PhysicalWater`] is natural water in Akkaynak & Treibitz's revised model:
//! unscattered light `e^{−c z}`, forward-scattered light blurred more with
//! range, backscatter `B∞ (1 − e^{−β_B z})`, daylight dimmed by `K_d` and the
//! backscatter of the vehicle's lamps (its [module](physical) docs give the
//! model); [`jerlov`] gives its presets for Jerlov's water types and the
//! turbidity knob in FTU, with their sources. Which medium a scene renders
//! through is configuration ([`WaterConfig`], in
//! [`SceneConfig`](crate::SceneConfig)), not a type at each call site.

use std::borrow::Cow;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use seadock_core::camera::Camera;

use crate::lighting::Lighting;

mod blur;
pub(crate) mod fastexp;
pub mod jerlov;
pub mod physical;

pub use jerlov::{JerlovType, UnknownJerlovType};
pub use physical::{PhysicalWater, Veil};

/// Linear RGB radiance, each channel ≥ 0 (1.0 is the sensor's white).
pub type Radiance = [f32; 3];

/// A radiance image with the distance to the surface seen in each pixel.
#[derive(Debug, Clone)]
pub struct RadianceImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Radiance per pixel, row by row.
    pub radiance: Vec<Radiance>,
    /// Distance to the nearest surface in the pixel, millimetres (infinite for
    /// open water).
    pub distance_mm: Vec<f32>,
}

/// A ray through the water, in Σ_H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where the ray starts (a camera's optical centre, a lamp), Σ_H, mm.
    pub origin_mm: Vector3<f32>,
    /// Its unit direction, Σ_H (z_H down).
    pub direction: Vector3<f32>,
}

/// What the water does to light along one path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathOptics {
    /// The share of each channel (red, green, blue) that crosses the path.
    pub transmittance: [f32; 3],
    /// The radiance the water scatters into the path toward its origin.
    pub in_scattered: Radiance,
}

impl PathOptics {
    /// The radiance reaching the path's origin from a surface of radiance
    /// `surface` at its end.
    ///
    /// ```
    /// use seadock_sim::PathOptics;
    /// let path = PathOptics { transmittance: [0.5, 1.0, 0.0], in_scattered: [0.1, 0.0, 0.2] };
    /// assert_eq!(path.seen([1.0, 0.5, 1.0]), [0.6, 0.5, 0.2]);
    /// ```
    #[inline]
    pub fn seen(&self, surface: Radiance) -> Radiance {
        std::array::from_fn(|c| surface[c] * self.transmittance[c] + self.in_scattered[c])
    }
}

/// A model of the water between the light sources, the scene and the cameras.
///
/// Rays and depths are in Σ_H (millimetres, z_H down); the renderer asks once
/// per surface a pixel sees, so implementations should not allocate.
///
/// A grey fog that halves the light every metre, and (across pixels) hides
/// everything farther than 620 mm:
///
/// ```
/// use seadock_core::{camera::{Camera, Side, StereoRig}, geometry::MarkerPose, marker::MarkerModel};
/// use seadock_sim::{Lighting, Medium, PathOptics, Radiance, RadianceImage, Ray};
/// use seadock_sim::{RenderOptions, Renderer, SceneConfig};
/// struct Fog;
/// impl Medium for Fog {
///     type View = ();
///     fn view(&self, _: &nalgebra::Vector3<f32>, _: &Lighting) {}
///     fn path_from(&self, _: &(), ray: &Ray, length_mm: f32, _: &Lighting) -> PathOptics {
///         let t = self.transmittance(ray, length_mm);
///         PathOptics { transmittance: t, in_scattered: t.map(|t| 0.2 * (1.0 - t)) }
///     }
///     fn open_water_from(&self, _: &(), _: &Ray, _: &Lighting) -> Radiance {
///         [0.2; 3]
///     }
///     fn transmittance(&self, _: &Ray, length_mm: f32) -> [f32; 3] {
///         [0.5f32.powf(length_mm / 1000.0); 3]
///     }
///     fn downwelling(&self, _: f32) -> [f32; 3] {
///         [1.0; 3]
///     }
///     fn across_pixels(&self, _: &Camera, image: &mut RadianceImage) {
///         for (r, d) in image.radiance.iter_mut().zip(&image.distance_mm) {
///             if *d > 620.0 {
///                 *r = [0.2; 3];
///             }
///         }
///     }
/// }
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let red = marker.balls()[0].center;
/// let scene = SceneConfig::default();
/// let fog = Renderer::with_medium(rig.clone(), marker, scene.station, scene.lighting, Fog);
/// let pose = MarkerPose::from_parts(nalgebra::Vector3::new(600.0, 0.0, 0.0), Default::default());
/// let options = RenderOptions { noise_sigma_dn: 0.0, ..RenderOptions::default() };
/// let image = fog.render_side(Side::Left, &pose, &options, 0);
/// let grey = (0.2f32.powf(1.0 / 2.2) * 255.0).round() as u8;
/// // Open water (the corner) and the panel 650 mm away are fog; the red ball is not.
/// assert_eq!(image.get_pixel(0, 0).0, [grey; 3]);
/// assert_eq!(image.get_pixel(320, 240).0, [grey; 3]);
/// let at = rig.camera(Side::Left).project(&(rig.camera_from_vehicle(Side::Left) * pose).apply(&red));
/// let [r, g, b] = image.get_pixel(at.unwrap().u as u32, at.unwrap().v as u32).0;
/// assert!(r > g && r > b && r > grey);
/// ```
pub trait Medium: Send + Sync {
    /// What every ray from one origin shares under one lighting (in a
    /// natural water, the daylight left at the camera's depth and the
    /// veiling light it makes): worked out once per camera and frame by
    /// [`Medium::view`], not once per pixel; `()` where rays share nothing.
    type View: Copy + Send + Sync;

    /// The [`Medium::View`] of rays from `origin_mm` (Σ_H) under `lighting`.
    fn view(&self, origin_mm: &Vector3<f32>, lighting: &Lighting) -> Self::View;

    /// What the water does along `ray` over its first `length_mm`: the
    /// transmittance and the light scattered into the ray under `lighting`;
    /// `view` is [`Medium::view`] of the ray's origin and `lighting`.
    fn path_from(
        &self,
        view: &Self::View,
        ray: &Ray,
        length_mm: f32,
        lighting: &Lighting,
    ) -> PathOptics;

    /// The radiance along a ray that meets no surface; `view` as in
    /// [`Medium::path_from`].
    fn open_water_from(&self, view: &Self::View, ray: &Ray, lighting: &Lighting) -> Radiance;

    /// [`Medium::path_from`] for one ray alone (its view worked out for it).
    fn path(&self, ray: &Ray, length_mm: f32, lighting: &Lighting) -> PathOptics {
        self.path_from(
            &self.view(&ray.origin_mm, lighting),
            ray,
            length_mm,
            lighting,
        )
    }

    /// [`Medium::open_water_from`] for one ray alone.
    fn open_water(&self, ray: &Ray, lighting: &Lighting) -> Radiance {
        self.open_water_from(&self.view(&ray.origin_mm, lighting), ray, lighting)
    }

    /// The transmittance alone along `ray` over `length_mm`: the share of a
    /// lamp's light that reaches a surface that far away.
    fn transmittance(&self, ray: &Ray, length_mm: f32) -> [f32; 3];

    /// The share of the daylight just below the surface that is left
    /// `depth_mm` below it, per channel (`exp(−K_d depth)` in a Jerlov water).
    fn downwelling(&self, depth_mm: f32) -> [f32; 3];

    /// Effects across pixels (forward-scatter blur), applied to a camera's
    /// whole radiance image, whose `distance_mm` gives each pixel's range;
    /// none by default.
    fn across_pixels(&self, _camera: &Camera, _image: &mut RadianceImage) {}
}

/// Clear water: per-channel exponential attenuation `exp(−c d)` and the
/// veiling light of the water body, brighter toward the surface.
///
/// Clear tank water is shallow and lit from above: its veiling light is a
/// fixed radiance (it does not follow the [`Lighting`]), the daylight reaches
/// the scene undimmed (no `K_d`), and nothing spreads light between pixels.
///
/// ```
/// use nalgebra::Vector3;
/// use seadock_sim::{ClearWater, Lighting, Medium, Ray};
/// let water = ClearWater::default();
/// let ahead = Ray { origin_mm: Vector3::zeros(), direction: Vector3::x() };
/// let [r, g, b] = water.path(&ahead, 1000.0, &Lighting::default()).transmittance;
/// assert!(r < g && g < b && b < 1.0); // red fades first
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClearWater {
    /// Attenuation coefficients (red, green, blue), per metre.
    pub attenuation_per_m: [f32; 3],
    /// Radiance of the water body seen horizontally.
    pub veiling_light: Radiance,
}

impl Default for ClearWater {
    /// Clear tank water (section 5.1): red fades fastest (≈0.35 /m), blue least.
    fn default() -> Self {
        ClearWater {
            attenuation_per_m: [0.35, 0.07, 0.04],
            veiling_light: [0.035, 0.16, 0.19],
        }
    }
}

impl Medium for ClearWater {
    /// The tank's veiling light follows neither the camera's depth nor the
    /// lighting.
    type View = ();

    #[inline]
    fn view(&self, _origin_mm: &Vector3<f32>, _lighting: &Lighting) {}

    #[inline]
    fn path_from(&self, _: &(), ray: &Ray, length_mm: f32, lighting: &Lighting) -> PathOptics {
        let body = self.open_water_from(&(), ray, lighting);
        let transmittance = self.transmittance(ray, length_mm);
        PathOptics {
            transmittance,
            in_scattered: std::array::from_fn(|c| body[c] * (1.0 - transmittance[c])),
        }
    }

    #[inline]
    fn open_water_from(&self, _: &(), ray: &Ray, _lighting: &Lighting) -> Radiance {
        // Looking up (−z_H) toward the lit surface is brighter than looking down.
        let gain = 1.0 - 0.6 * ray.direction.z.clamp(-1.0, 1.0);
        self.veiling_light.map(|c| c * gain)
    }

    #[inline]
    fn transmittance(&self, _ray: &Ray, length_mm: f32) -> [f32; 3] {
        let metres = length_mm / 1000.0;
        fastexp::exp3(self.attenuation_per_m.map(|c| -c * metres))
    }

    #[inline]
    fn downwelling(&self, _depth_mm: f32) -> [f32; 3] {
        [1.0; 3]
    }
}

/// Which water a scene is rendered through: a serde-deserialisable choice
/// (`kind = "clear"` in a scene file, with optional overrides of the
/// medium's numbers; `kind = "jerlov", water_type = "3C"`; `kind = "turbid",
/// ftu = 10.0, base = "1C"`; or `kind = "physical"` with its coefficients),
/// clear water by default. It is the medium it names: it passes every
/// question to that one, without a dynamic call per ray (a Jerlov or turbid
/// water's coefficients are a few multiplications from its name).
///
/// ```
/// use seadock_sim::{ClearWater, JerlovType, WaterConfig};
/// let water: WaterConfig = serde_json::from_str(r#"{"kind": "clear"}"#).unwrap();
/// assert_eq!(water, WaterConfig::default());
/// let murky: WaterConfig =
///     serde_json::from_str(r#"{"kind": "clear", "attenuation_per_m": [0.5, 0.2, 0.1]}"#).unwrap();
/// assert_ne!(murky, WaterConfig::Clear(ClearWater::default()));
/// let coastal: WaterConfig = serde_json::from_str(r#"{"kind": "jerlov", "water_type": "3C"}"#).unwrap();
/// assert_eq!(coastal, WaterConfig::Jerlov { water_type: JerlovType::C3 });
/// assert_eq!("3C".parse::<WaterConfig>().unwrap(), coastal);
/// let silty: WaterConfig = "10ftu".parse().unwrap();
/// assert_eq!(silty, WaterConfig::Turbid { ftu: 10.0, base: JerlovType::C1 });
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WaterConfig {
    /// [`ClearWater`].
    Clear(ClearWater),
    /// A Jerlov water type, [`PhysicalWater::jerlov`].
    Jerlov {
        /// The type: `"I"`, `"IB"`, `"II"`, `"III"`, `"1C"`, `"3C"`, `"5C"`,
        /// `"7C"` or `"9C"`.
        water_type: JerlovType,
    },
    /// Sediment-laden water, [`PhysicalWater::turbid`].
    Turbid {
        /// Turbidity, FTU (≈ NTU).
        ftu: f32,
        /// The water the sediment is suspended in.
        #[serde(default = "default_turbid_base")]
        base: JerlovType,
    },
    /// A water given by its coefficients.
    Physical(PhysicalWater),
}

/// The base of a turbid water unless a scene file names one: coastal 1C.
fn default_turbid_base() -> JerlovType {
    JerlovType::C1
}

impl Default for WaterConfig {
    fn default() -> Self {
        WaterConfig::Clear(ClearWater::default())
    }
}

/// A medium a [`WaterConfig`] stands for, resolved for one question: a
/// water given by its coefficients by reference (a copy of them per ray was
/// an eighth of a 10 FTU frame's rendering), a named one by value.
enum Resolved<'a> {
    Clear(&'a ClearWater),
    Physical(Cow<'a, PhysicalWater>),
}

impl WaterConfig {
    /// The medium behind the name (see [`Resolved`]: a named water's
    /// coefficients follow from its type in a few operations).
    #[inline]
    fn resolved(&self) -> Resolved<'_> {
        match self {
            WaterConfig::Clear(w) => Resolved::Clear(w),
            WaterConfig::Jerlov { water_type } => {
                Resolved::Physical(Cow::Owned(PhysicalWater::jerlov(*water_type)))
            }
            WaterConfig::Turbid { ftu, base } => {
                Resolved::Physical(Cow::Owned(PhysicalWater::turbid(*ftu, *base)))
            }
            WaterConfig::Physical(w) => Resolved::Physical(Cow::Borrowed(w)),
        }
    }

    /// The same water with a Jerlov or turbid name replaced by its
    /// coefficients: the medium a renderer keeps, so that no question per
    /// ray derives them again (the derivation was a tenth of a turbid
    /// frame). Every answer is unchanged.
    ///
    /// ```
    /// use seadock_sim::{Medium, WaterConfig};
    /// let named: WaterConfig = "10ftu".parse().unwrap();
    /// let resolved = named.resolve();
    /// assert!(matches!(resolved, WaterConfig::Physical(_)));
    /// assert_eq!(resolved.downwelling(2000.0), named.downwelling(2000.0));
    /// ```
    pub fn resolve(&self) -> WaterConfig {
        match self.resolved() {
            Resolved::Clear(w) => WaterConfig::Clear(*w),
            Resolved::Physical(w) => WaterConfig::Physical(*w),
        }
    }

    /// The coefficients of a natural water (`None` for the clear tank water).
    pub fn physical(&self) -> Option<PhysicalWater> {
        match self.resolved() {
            Resolved::Clear(_) => None,
            Resolved::Physical(w) => Some(*w),
        }
    }
}

/// A water name that [`WaterConfig::from_str`] does not know.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "unknown water {0:?}: expected clear, a Jerlov type (I, IB, II, III, 1C, 3C, 5C, 7C, 9C) \
     or a turbidity in FTU (10ftu or ftu:10)"
)]
pub struct UnknownWater(pub String);

impl FromStr for WaterConfig {
    type Err = UnknownWater;

    /// `clear`, a Jerlov type (`3C`), or a turbidity over coastal 1C water
    /// (`10ftu`, `ftu:10`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let name = s.trim();
        if name.eq_ignore_ascii_case("clear") {
            return Ok(WaterConfig::default());
        }
        if let Ok(water_type) = name.parse::<JerlovType>() {
            return Ok(WaterConfig::Jerlov { water_type });
        }
        let lower = name.to_ascii_lowercase();
        let number = lower
            .strip_suffix("ftu")
            .or_else(|| lower.strip_prefix("ftu:"))
            .ok_or_else(|| UnknownWater(s.to_string()))?;
        match number.trim().parse::<f32>() {
            Ok(ftu) if ftu.is_finite() && ftu >= 0.0 => Ok(WaterConfig::Turbid {
                ftu,
                base: default_turbid_base(),
            }),
            _ => Err(UnknownWater(s.to_string())),
        }
    }
}

impl Medium for WaterConfig {
    /// A natural water's [`Veil`]; the clear water's is unused.
    type View = Veil;

    #[inline]
    fn view(&self, origin_mm: &Vector3<f32>, lighting: &Lighting) -> Veil {
        match self.resolved() {
            Resolved::Clear(_) => Veil::default(),
            Resolved::Physical(w) => w.view(origin_mm, lighting),
        }
    }

    #[inline]
    fn path_from(&self, view: &Veil, ray: &Ray, length_mm: f32, lighting: &Lighting) -> PathOptics {
        match self.resolved() {
            Resolved::Clear(w) => w.path_from(&(), ray, length_mm, lighting),
            Resolved::Physical(w) => w.path_from(view, ray, length_mm, lighting),
        }
    }

    #[inline]
    fn open_water_from(&self, view: &Veil, ray: &Ray, lighting: &Lighting) -> Radiance {
        match self.resolved() {
            Resolved::Clear(w) => w.open_water_from(&(), ray, lighting),
            Resolved::Physical(w) => w.open_water_from(view, ray, lighting),
        }
    }

    #[inline]
    fn transmittance(&self, ray: &Ray, length_mm: f32) -> [f32; 3] {
        match self.resolved() {
            Resolved::Clear(w) => w.transmittance(ray, length_mm),
            Resolved::Physical(w) => w.transmittance(ray, length_mm),
        }
    }

    #[inline]
    fn downwelling(&self, depth_mm: f32) -> [f32; 3] {
        match self.resolved() {
            Resolved::Clear(w) => w.downwelling(depth_mm),
            Resolved::Physical(w) => w.downwelling(depth_mm),
        }
    }

    fn across_pixels(&self, camera: &Camera, image: &mut RadianceImage) {
        match self.resolved() {
            Resolved::Clear(w) => w.across_pixels(camera, image),
            Resolved::Physical(w) => w.across_pixels(camera, image),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(direction: Vector3<f32>) -> Ray {
        Ray {
            origin_mm: Vector3::zeros(),
            direction,
        }
    }

    #[test]
    fn red_fades_first_and_distance_tends_to_open_water() {
        let (water, light) = (ClearWater::default(), Lighting::default());
        let ahead = ray(Vector3::new(1.0, 0.0, 0.0));
        let [r, g, b] = water.path(&ahead, 1000.0, &light).seen([1.0; 3]);
        assert!(r < g && g < b && b < 1.0);
        let far = water.path(&ahead, 1e9, &light).seen([1.0; 3]);
        assert_eq!(far, water.open_water(&ahead, &light));
        let up = ray(Vector3::new(0.0, 0.0, -1.0));
        assert!(water.open_water(&up, &light)[2] > water.open_water(&ahead, &light)[2]);
    }

    #[test]
    fn a_lamps_light_fades_like_the_view_and_daylight_is_undimmed() {
        let water = ClearWater::default();
        let ahead = ray(Vector3::new(1.0, 0.0, 0.0));
        let path = water.path(&ahead, 700.0, &Lighting::default());
        assert_eq!(water.transmittance(&ahead, 700.0), path.transmittance);
        assert_eq!(water.transmittance(&ahead, 0.0), [1.0; 3]);
        assert_eq!(water.downwelling(30_000.0), [1.0; 3]);
    }

    #[test]
    fn the_water_is_chosen_by_configuration() {
        let parsed: WaterConfig = serde_json::from_str(r#"{"kind": "clear"}"#).unwrap();
        assert_eq!(parsed, WaterConfig::default());
        let custom: WaterConfig =
            serde_json::from_str(r#"{"kind": "clear", "veiling_light": [0.0, 0.0, 0.0]}"#).unwrap();
        let lighting = Lighting::default();
        let open = custom.open_water(&ray(Vector3::x()), &lighting);
        assert_eq!(open, [0.0; 3]);
        for name in [
            "clear", "I", "IB", "II", "III", "1C", "3C", "5C", "7C", "9C", "10ftu",
        ] {
            let water: WaterConfig = name.parse().unwrap();
            let back: WaterConfig =
                serde_json::from_str(&serde_json::to_string(&water).unwrap()).unwrap();
            assert_eq!(back, water, "{name}");
        }
        assert_eq!(
            "ftu:2.5".parse::<WaterConfig>(),
            Ok(WaterConfig::Turbid {
                ftu: 2.5,
                base: JerlovType::C1
            })
        );
        for bad in ["murky", "4C", "ftu:-1", "xftu", ""] {
            let e = bad.parse::<WaterConfig>().unwrap_err().to_string();
            assert!(
                e.contains("clear") && e.contains("9C") && e.contains("10ftu"),
                "{e}"
            );
        }
        let silty: WaterConfig =
            serde_json::from_str(r#"{"kind": "turbid", "ftu": 10.0, "base": "3C"}"#).unwrap();
        assert_eq!(
            silty,
            WaterConfig::Turbid {
                ftu: 10.0,
                base: JerlovType::C3
            }
        );
        for bad in [
            r#"{"kind": "turbid"}"#,
            r#"{"kind": "jerlov", "water_type": "4C"}"#,
            r#"{"kind": "jerlov", "water_type": "3C", "ftu": 1}"#,
            r#"{"kind": "physical", "c": [1, 1, 1]}"#,
            r#"{"kind": "clear", "attenuation": [1, 1, 1]}"#,
            r#"{}"#,
        ] {
            assert!(serde_json::from_str::<WaterConfig>(bad).is_err(), "{bad}");
        }
    }
}
