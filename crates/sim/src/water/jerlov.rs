//! Jerlov's water types as [`PhysicalWater`] presets, and the turbidity knob
//! that adds suspended sediment to any of them.
//!
//! # Where the numbers come from
//!
//! Each preset is built, per colour channel (red, green, blue taken at 600,
//! 525 and 450 nm), from three published quantities:
//!
//! - **K_d**, the diffuse attenuation of downwelling irradiance, from Jerlov's
//!   classification (Jerlov 1976, *Marine Optics*; the oceanic types as
//!   revised by Austin & Petzold 1986, the coastal ones as plotted by
//!   Akkaynak et al. 2017, CVPR, "What is the space of attenuation coefficients
//!   in underwater computer vision?", Fig. 2), rounded to two digits.
//! - **Pure sea water** absorption `a_w` (Pope & Fry 1997, Applied Optics
//!   36(33)) and scattering `b_w = 0.00288 (λ/500)^−4.32` m⁻¹ (Morel 1974,
//!   "Optical properties of pure water and pure sea water").
//! - **Particle scattering** `b_p` at 525 nm per type, rising from ≈0.03 m⁻¹ in
//!   type I to ≈3.5 m⁻¹ in 9C, with the λ⁻¹ spectral slope of marine particles
//!   (Gordon & Morel 1983). These are our choice, not a table's: they give the
//!   single-scattering albedos `b/c` rising from the ocean to the coast that
//!   Solonenko & Mobley 2015 (Applied Optics 54(17), "Inherent optical
//!   properties of Jerlov water types") derive for the types, without
//!   reproducing their numbers, and beam attenuations `c` of ≈1.1–1.6 m⁻¹ in
//!   3C and ≈4–5.5 m⁻¹ in 9C, as the issue measured in independent renders of
//!   such water.
//!
//! Absorption then follows from Gordon's relation `K_d ≈ (a + b_b)/μ_d`
//! (Gordon 1989, L&O 34(8)) with a mean downwelling cosine `μ_d = 0.85`
//! (Kirk 1994, *Light and Photosynthesis in Aquatic Ecosystems*, sun high,
//! near the surface), never below pure water's. Backscattering is half of pure
//! water's scattering (its phase function is symmetric) plus the particles'
//! share `b_bp/b_p = 0.0183` (Petzold's average-particle phase function, as
//! in Mobley 1994, *Light and Water*, §3.8).
//!
//! This is an approximation of the real, continuous variety of natural water
//! (Solonenko & Mobley show each type spans a range); it orders the types as
//! their names do and gives them the right colours and magnitudes, not a
//! particular sea's exact spectrum.
//!
//! # Turbidity
//!
//! [`PhysicalWater::turbid`] adds suspended sediment of a turbidity in
//! formazine turbidity units (FTU ≈ NTU) on top of a base type:
//!
//! - scattering `Δb = 1.0 m⁻¹ per FTU`, spectrally flat (Kirk 1994's rule of
//!   thumb that `b` in m⁻¹ is about the turbidity in NTU; mineral particles
//!   scatter nearly neutrally);
//! - backscattering `Δb_b = 0.02 Δb` (mineral particles' `b_b/b` ≈ 0.02,
//!   Twardowski et al. 2001, JGR 106(C7));
//! - absorption `Δa = 0.05 Δb` (a single-scattering albedo ≈ 0.95 of
//!   suspended minerals, Babin & Stramski 2004, L&O 49(3));
//! - `K_d` grows by the increase of Kirk's (1984, L&O 29(2)) relation
//!   `K_d = √(a² + (0.473 μ0 − 0.218) a b) / μ0` (μ0 = 0.85) from the base
//!   water's IOPs to the turbid ones.
//!
//! At 10 FTU on a 1C base this gives `c ≈ 11 m⁻¹` (so the unscattered light
//! from 0.5 m is ≈ e⁻⁵·⁵ ≈ 0.4 % of what leaves the marker, and almost all that
//! survives is forward-scattered and blurred) and `K_d ≈ 1.5 m⁻¹`. Section 6 of
//! the paper measured 3,000 lx at 1 m under 80,000 lx at the surface
//! (≈ 3.3 m⁻¹ including the surface's own losses and the waves).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::physical::{FORWARD_ANGLE_DEG, PhysicalWater};

/// One of Jerlov's water types: oceanic I (clearest) to III, coastal 1C to 9C
/// (murkiest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum JerlovType {
    /// Oceanic type I: the clearest open ocean.
    #[serde(rename = "I")]
    I,
    /// Oceanic type IB.
    #[serde(rename = "IB")]
    IB,
    /// Oceanic type II.
    #[serde(rename = "II")]
    II,
    /// Oceanic type III.
    #[serde(rename = "III")]
    III,
    /// Coastal type 1C.
    #[serde(rename = "1C")]
    C1,
    /// Coastal type 3C.
    #[serde(rename = "3C")]
    C3,
    /// Coastal type 5C.
    #[serde(rename = "5C")]
    C5,
    /// Coastal type 7C: a harbour.
    #[serde(rename = "7C")]
    C7,
    /// Coastal type 9C: the murkiest coastal water.
    #[serde(rename = "9C")]
    C9,
}

impl JerlovType {
    /// Every type, clearest first.
    pub const ALL: [JerlovType; 9] = [
        JerlovType::I,
        JerlovType::IB,
        JerlovType::II,
        JerlovType::III,
        JerlovType::C1,
        JerlovType::C3,
        JerlovType::C5,
        JerlovType::C7,
        JerlovType::C9,
    ];

    /// The type's name as Jerlov wrote it (`"3C"`).
    pub fn name(self) -> &'static str {
        ["I", "IB", "II", "III", "1C", "3C", "5C", "7C", "9C"][self as usize]
    }
}

impl fmt::Display for JerlovType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a Jerlov type.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown Jerlov water type {0:?}: expected one of I, IB, II, III, 1C, 3C, 5C, 7C, 9C")]
pub struct UnknownJerlovType(pub String);

impl FromStr for JerlovType {
    type Err = UnknownJerlovType;

    /// Jerlov's names, case-insensitively (`"3c"` is 3C).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        JerlovType::ALL
            .into_iter()
            .find(|t| t.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownJerlovType(s.to_string()))
    }
}

/// K_d (red 600, green 525, blue 450 nm), m⁻¹, per type in [`JerlovType::ALL`]
/// order: Jerlov 1976 (oceanic as revised by Austin & Petzold 1986; coastal
/// after Akkaynak et al. 2017, Fig. 2).
const KD_PER_M: [[f32; 3]; 9] = [
    [0.237, 0.046, 0.019],
    [0.243, 0.054, 0.029],
    [0.258, 0.073, 0.053],
    [0.286, 0.107, 0.096],
    [0.33, 0.12, 0.23],
    [0.40, 0.19, 0.42],
    [0.49, 0.30, 0.70],
    [0.65, 0.48, 1.10],
    [0.90, 0.76, 1.70],
];

/// Particle scattering at 525 nm, m⁻¹, per type (our choice; see the module
/// docs).
const PARTICLE_SCATTERING_525_PER_M: [f32; 9] = [0.03, 0.08, 0.2, 0.4, 0.5, 1.0, 1.6, 2.5, 3.5];

/// Particle scattering's λ⁻¹ slope (Gordon & Morel 1983) at 600, 525, 450 nm
/// relative to 525 nm.
const PARTICLE_SPECTRUM: [f32; 3] = [525.0 / 600.0, 1.0, 525.0 / 450.0];

/// Pure water absorption at 600, 525, 450 nm, m⁻¹ (Pope & Fry 1997).
const PURE_WATER_ABSORPTION_PER_M: [f32; 3] = [0.244, 0.050, 0.0092];

/// Pure sea water scattering at 600, 525, 450 nm, m⁻¹:
/// `0.00288 (λ/500)^−4.32` (Morel 1974).
const PURE_WATER_SCATTERING_PER_M: [f32; 3] = [0.0013, 0.0023, 0.0045];

/// Particles' backscattering ratio `b_bp/b_p` (Petzold's average particle,
/// Mobley 1994 §3.8).
const PARTICLE_BACKSCATTER_RATIO: f32 = 0.0183;

/// Mean cosine of downwelling light near the surface (Kirk 1994).
const MEAN_DOWNWELLING_COSINE: f32 = 0.85;

/// Sediment scattering per FTU, m⁻¹ (Kirk 1994: b ≈ turbidity in NTU).
pub const SCATTERING_PER_FTU: f32 = 1.0;
/// Sediment's backscattering ratio (Twardowski et al. 2001: ≈0.02 for minerals).
pub const SEDIMENT_BACKSCATTER_RATIO: f32 = 0.02;
/// Sediment's absorption per unit scattering (albedo ≈ 0.95, Babin & Stramski 2004).
const SEDIMENT_ABSORPTION_PER_SCATTERING: f32 = 0.05;

/// Kirk's (1984) K_d from `a` and `b` for a refracted sun of cosine μ0.
fn kirk_kd(a: f32, b: f32) -> f32 {
    let mu0 = MEAN_DOWNWELLING_COSINE;
    (a * a + (0.473 * mu0 - 0.218) * a * b).sqrt() / mu0
}

impl PhysicalWater {
    /// The preset for Jerlov water type `t` (see the module docs of
    /// [`jerlov`](self) for the sources and the approximation).
    ///
    /// ```
    /// use seadock_sim::{JerlovType, PhysicalWater};
    /// let ocean = PhysicalWater::jerlov(JerlovType::I);
    /// let harbour = PhysicalWater::jerlov(JerlovType::C7);
    /// assert!(ocean.attenuation_per_m()[2] < 0.1);
    /// assert!(harbour.attenuation_per_m()[1] > 2.0);
    /// ```
    pub fn jerlov(t: JerlovType) -> PhysicalWater {
        let i = t as usize;
        let kd = KD_PER_M[i];
        let particles = PARTICLE_SCATTERING_525_PER_M[i];
        let scattering: [f32; 3] = std::array::from_fn(|c| {
            PURE_WATER_SCATTERING_PER_M[c] + particles * PARTICLE_SPECTRUM[c]
        });
        let backscattering: [f32; 3] = std::array::from_fn(|c| {
            0.5 * PURE_WATER_SCATTERING_PER_M[c]
                + PARTICLE_BACKSCATTER_RATIO * particles * PARTICLE_SPECTRUM[c]
        });
        PhysicalWater {
            absorption_per_m: std::array::from_fn(|c| {
                (MEAN_DOWNWELLING_COSINE * kd[c] - backscattering[c])
                    .max(PURE_WATER_ABSORPTION_PER_M[c])
            }),
            scattering_per_m: scattering,
            backscattering_per_m: backscattering,
            kd_per_m: kd,
            forward_angle_deg: FORWARD_ANGLE_DEG,
        }
    }

    /// `base` with suspended sediment of turbidity `ftu` added (see the module
    /// docs of [`jerlov`](self) for the mapping); a negative or non-finite
    /// turbidity counts as none.
    ///
    /// ```
    /// use seadock_sim::{JerlovType, PhysicalWater};
    /// let silty = PhysicalWater::turbid(10.0, JerlovType::C1);
    /// let c = silty.attenuation_per_m();
    /// assert!(c.iter().all(|&c| (10.0..12.5).contains(&c)), "{c:?}");
    /// assert_eq!(PhysicalWater::turbid(0.0, JerlovType::C1), PhysicalWater::jerlov(JerlovType::C1));
    /// ```
    pub fn turbid(ftu: f32, base: JerlovType) -> PhysicalWater {
        let water = PhysicalWater::jerlov(base);
        let ftu = if ftu.is_finite() { ftu.max(0.0) } else { 0.0 };
        if ftu == 0.0 {
            return water;
        }
        let db = SCATTERING_PER_FTU * ftu;
        let a: [f32; 3] = std::array::from_fn(|c| {
            water.absorption_per_m[c] + SEDIMENT_ABSORPTION_PER_SCATTERING * db
        });
        let b: [f32; 3] = std::array::from_fn(|c| water.scattering_per_m[c] + db);
        PhysicalWater {
            absorption_per_m: a,
            scattering_per_m: b,
            backscattering_per_m: std::array::from_fn(|c| {
                water.backscattering_per_m[c] + SEDIMENT_BACKSCATTER_RATIO * db
            }),
            kd_per_m: std::array::from_fn(|c| {
                water.kd_per_m[c] + kirk_kd(a[c], b[c])
                    - kirk_kd(water.absorption_per_m[c], water.scattering_per_m[c])
            }),
            ..water
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_both_ways_and_unknown_ones_list_the_accepted() {
        for t in JerlovType::ALL {
            assert_eq!(t.name().parse::<JerlovType>(), Ok(t));
            assert_eq!(t.name().to_lowercase().parse::<JerlovType>(), Ok(t));
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("\"{t}\""));
        }
        let e = "4C".parse::<JerlovType>().unwrap_err().to_string();
        assert!(
            e.contains("\"4C\"") && e.contains("IB") && e.contains("9C"),
            "{e}"
        );
    }

    #[test]
    fn the_types_get_murkier_in_order_and_coastal_water_is_greenest() {
        let c: Vec<[f32; 3]> = JerlovType::ALL
            .iter()
            .map(|&t| PhysicalWater::jerlov(t).attenuation_per_m())
            .collect();
        for pair in c.windows(2) {
            for ch in 0..3 {
                assert!(pair[0][ch] < pair[1][ch], "{pair:?}");
            }
        }
        // Open ocean transmits blue best; coastal water (yellow substance
        // and particles) green.
        let ocean = PhysicalWater::jerlov(JerlovType::I).kd_per_m;
        assert!(ocean[2] < ocean[1] && ocean[1] < ocean[0]);
        let coast = PhysicalWater::jerlov(JerlovType::C3).kd_per_m;
        assert!(coast[1] < coast[2] && coast[1] < coast[0]);
        // The magnitudes the issue measured in other renders: 3C c ≈ 1.1–1.7,
        // murky water c ≈ 4–5.5.
        let c3 = c[JerlovType::C3 as usize];
        assert!(c3.iter().all(|c| (1.0..1.7).contains(c)), "{c3:?}");
        let c9 = c[JerlovType::C9 as usize];
        assert!(c9.iter().all(|c| (3.5..5.6).contains(c)), "{c9:?}");
    }

    #[test]
    fn turbidity_adds_kirks_scattering_and_its_backscatter_share() {
        let base = PhysicalWater::jerlov(JerlovType::C1);
        let silty = PhysicalWater::turbid(10.0, JerlovType::C1);
        for ch in 0..3 {
            let db = silty.scattering_per_m[ch] - base.scattering_per_m[ch];
            assert!((db - 10.0).abs() < 1e-4);
            let dbb = silty.backscattering_per_m[ch] - base.backscattering_per_m[ch];
            assert!((dbb / db - 0.02).abs() < 1e-4);
            assert!(silty.kd_per_m[ch] > base.kd_per_m[ch] + 0.8);
        }
        assert_eq!(PhysicalWater::turbid(f32::NAN, JerlovType::C1), base);
        assert_eq!(PhysicalWater::turbid(-3.0, JerlovType::C1), base);
    }
}
