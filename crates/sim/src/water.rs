//! The optics of the water between the scene and the camera: the one seam where
//! a water model plugs into the renderer.
//!
//! For every ray the renderer asks the water model what reaches the sensor from
//! a surface of known radiance at a known distance ([`Water::through`]), or
//! from open water when the ray meets nothing ([`Water::open`]); partial pixels
//! at ball edges blend those answers. Effects that spread light between pixels
//! (forward scatter) act on the finished radiance image ([`Water::scatter`]).
//! Clear water attenuates each colour channel along the path and adds a little
//! veiling light; a turbid-water model adds backscatter and blur here, and
//! nothing else in the renderer changes.

use nalgebra::Vector3;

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

/// A model of the water's effect on what the cameras see.
pub trait Water: Sync {
    /// The radiance reaching the camera from a surface of radiance `surface`
    /// `distance_mm` away along the unit Σ_H direction `direction`.
    fn through(&self, surface: Radiance, distance_mm: f32, direction: Vector3<f32>) -> Radiance;

    /// The radiance of a ray that meets no surface.
    fn open(&self, direction: Vector3<f32>) -> Radiance;

    /// Effects across pixels (forward scatter), applied to the whole image;
    /// none in clear water.
    fn scatter(&self, _image: &mut RadianceImage) {}
}

/// Clear water: per-channel exponential attenuation `exp(−c d)` and the
/// veiling light of the water body, brighter toward the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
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

impl Water for ClearWater {
    fn through(&self, surface: Radiance, distance_mm: f32, direction: Vector3<f32>) -> Radiance {
        let body = self.open(direction);
        let metres = distance_mm / 1000.0;
        std::array::from_fn(|c| {
            let t = (-self.attenuation_per_m[c] * metres).exp();
            surface[c] * t + body[c] * (1.0 - t)
        })
    }

    fn open(&self, direction: Vector3<f32>) -> Radiance {
        // Looking up (−z_H) toward the lit surface is brighter than looking down.
        let gain = 1.0 - 0.6 * direction.z.clamp(-1.0, 1.0);
        self.veiling_light.map(|c| c * gain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn red_fades_first_and_distance_tends_to_open_water() {
        let water = ClearWater::default();
        let ahead = Vector3::new(1.0, 0.0, 0.0);
        let [r, g, b] = water.through([1.0; 3], 1000.0, ahead);
        assert!(r < g && g < b && b < 1.0);
        let far = water.through([1.0; 3], 1e9, ahead);
        assert_eq!(far, water.open(ahead));
        assert!(water.open(Vector3::new(0.0, 0.0, -1.0))[2] > water.open(ahead)[2]);
    }
}
