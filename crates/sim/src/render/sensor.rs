//! The sensor: exposure, shot noise, the gamma 1/2.2 transfer, Gaussian read
//! noise with one seeded stream per row, and 8-bit quantisation; what
//! [`super::Renderer`] does to a frame's radiance last.

use image::RgbImage;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use super::RenderOptions;
use crate::water::RadianceImage;

#[cfg(target_arch = "x86_64")]
mod avx2;
mod normal;

use normal::Normals;

/// The sensor's gamma 1/2.2 in digital numbers, `255 x^(1/2.2)`, by table:
/// a `powf` per channel was a fifth of the render time.
///
/// The table holds the curve at [`Transfer::STEPS`] points per octave of the
/// linear value (its `f32` exponent and top mantissa bits index it), from
/// 2⁻²⁴ to 1, and interpolates linearly between them. The interpolation is
/// off by at most ≈5·10⁻⁴ DN (`h² g''/8` for a step `h` of 1/128 of the
/// value); [`Transfer::quantise`] uses it only where it cannot change the
/// rounded digital number, and `powf` itself otherwise, so the image is
/// exactly the one `powf` gives.
pub(super) struct Transfer {
    /// `255 x^(1/2.2)` at the table's points, each with its slope to the
    /// next point (the difference of the two `f32` values, as the
    /// interpolation would compute it), so that a value is one load.
    table: Vec<[f32; 2]>,
}

impl Transfer {
    /// Table points per octave of the linear value: the top 7 mantissa bits.
    const MANTISSA_BITS: u32 = 7;
    const STEPS: usize = 1 << Self::MANTISSA_BITS;
    /// Octaves below 1.0 the table covers; darker values use `powf`.
    const OCTAVES: u32 = 24;
    /// The `f32` bits of 2⁻²⁴, the table's first point.
    const BASE_BITS: u32 = (127 - Self::OCTAVES) << 23;
    /// The bits of 1.0 above [`Transfer::BASE_BITS`]: the table's span.
    const SPAN_BITS: u32 = 1.0f32.to_bits() - Self::BASE_BITS;
    /// The low bits of a value's offset that interpolate within a step.
    const SHIFT: u32 = 23 - Self::MANTISSA_BITS;
    /// How close to a rounding boundary (x.5 DN) the table's value may fall
    /// before `powf` decides: eight times the interpolation's bound, which a
    /// test checks.
    const MARGIN_DN: f32 = 4e-3;
    const GAMMA: f32 = 1.0 / 2.2;
    /// Adding and taking away 1.5·2²³ (where an `f32`'s step is 1) rounds
    /// to the nearest integer, ties to even.
    const ROUNDER: f32 = 12_582_912.0;

    pub(super) fn new() -> Self {
        let points = Self::OCTAVES as usize * Self::STEPS + 2;
        let values: Vec<f32> = (0..points)
            .map(|i| {
                let x = f32::from_bits(Self::BASE_BITS + ((i as u32) << Self::SHIFT));
                (255.0 * (x as f64).powf(Self::GAMMA as f64)) as f32
            })
            .collect();
        let table = values.windows(2).map(|p| [p[0], p[1] - p[0]]).collect();
        Transfer { table }
    }

    /// The exact curve, as the sensor has always computed it.
    #[inline]
    fn exact(linear: f32) -> f32 {
        linear.powf(Self::GAMMA) * 255.0
    }

    /// The table's interpolation at `offset`, the bits of a linear value
    /// above [`Transfer::BASE_BITS`] (at most [`Transfer::SPAN_BITS`]).
    #[inline(always)]
    fn interpolate(&self, offset: u32) -> f32 {
        let i = (offset >> Self::SHIFT) as usize;
        let frac = (offset & ((1 << Self::SHIFT) - 1)) as f32 * (1.0 / (1 << Self::SHIFT) as f32);
        let [a, slope] = self.table[i];
        a + slope * frac
    }

    /// The curve by the table at a linear value in [2⁻²⁴, 1], or `None`
    /// outside it (black, NaN, very dark).
    #[inline]
    fn approx(&self, linear: f32) -> Option<f32> {
        // Also refuses NaN and −0.0, whose bits would index past the table.
        if !(f32::from_bits(Self::BASE_BITS)..=1.0).contains(&linear) {
            return None;
        }
        Some(self.interpolate(linear.to_bits() - Self::BASE_BITS))
    }

    /// The digital number of `linear` (in [0, 1]) plus `noise_dn`:
    /// `(255 x^(1/2.2) + noise).round().clamp(0, 255)`, exactly.
    #[inline]
    fn quantise(&self, linear: f32, noise_dn: f32) -> u8 {
        if let Some(dn) = self.approx(linear) {
            let value = dn + noise_dn;
            // The nearest integer without the float → int → float chain of
            // a conversion: it ties to even, not away, but a tie is within
            // the margin and goes to `powf`. Beyond ±2²² the sum is rounded
            // to a step of 2 or more, which the clamp makes 0 or 255 all
            // the same.
            let nearest = (value + Self::ROUNDER) - Self::ROUNDER;
            if (value - nearest).abs() < 0.5 - Self::MARGIN_DN {
                return nearest.clamp(0.0, 255.0) as u8;
            }
        }
        round_half_away(Self::exact(linear) + noise_dn).0
    }

    /// [`Transfer::quantise`] of a row's values `exposure · radiance`,
    /// clamped to [0, 1], each plus its `noise · sigma_dn`, into `out`,
    /// without a branch per value: the table's digital number is written
    /// for every value, and the index of each that may be
    /// wrong (the value outside the table or within the margin of a
    /// rounding boundary) is pushed onto `doubtful`, for
    /// [`Transfer::quantise`] to decide. Elsewhere `out` holds
    /// [`Transfer::quantise`]'s digital number: the same operations on the
    /// same values. `avx2` (where the CPU has it) does eight values a step.
    fn quantise_row(
        &self,
        radiance: &[f32],
        noise: &[f32],
        (exposure, sigma_dn): (f32, f32),
        out: &mut [u8],
        doubtful: &mut Vec<u32>,
        avx2: bool,
    ) {
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2; the caller
            // gives slices of one length.
            done = unsafe {
                avx2::quantise_blocks(self, radiance, noise, exposure, sigma_dn, out, doubtful)
            };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = avx2;
        let last = Self::SPAN_BITS;
        for (k, ((r, n), o)) in radiance
            .iter()
            .zip(noise)
            .zip(out.iter_mut())
            .enumerate()
            .skip(done)
        {
            let linear = (r * exposure).clamp(0.0, 1.0);
            // Outside [2⁻²⁴, 1] (NaN and −0.0 included) the offset wraps
            // or exceeds the span; such a value reads the table's last
            // point instead and is doubtful.
            let offset = linear.to_bits().wrapping_sub(Self::BASE_BITS);
            let outside = offset > last;
            let value = self.interpolate(offset.min(last)) + n * sigma_dn;
            let nearest = (value + Self::ROUNDER) - Self::ROUNDER;
            // Doubtful unless below the margin (a NaN is not).
            let clear = (value - nearest).abs() < 0.5 - Self::MARGIN_DN;
            if outside | !clear {
                doubtful.push(k as u32);
            }
            *o = nearest.clamp(0.0, 255.0) as u8;
        }
    }
}

/// `x.round().clamp(0.0, 255.0) as u8` without the `roundf` call (the
/// baseline x86-64 has no rounding instruction), and `x`'s distance above
/// its integer part (in [0, 1) for x ≥ 0; below 0.5 for values that round
/// to 0 or 255 whichever way).
#[inline]
fn round_half_away(x: f32) -> (u8, f32) {
    if x.is_nan() || x <= -0.5 {
        return (0, 0.0);
    }
    if x >= 255.5 {
        return (255, 0.0);
    }
    let whole = x as i32;
    // Exact: `whole` has `x`'s exponent or is 0 (Sterbenz).
    let frac = x - whole as f32;
    ((whole + (frac >= 0.5) as i32) as u8, frac)
}

/// The sensor: exposure, shot noise for a full well of `full_well`
/// electrons (none without), gamma 1/2.2, Gaussian read noise, 8-bit
/// quantisation.
pub(super) fn sensor(
    image: &RadianceImage,
    transfer: &Transfer,
    options: &RenderOptions,
    full_well: Option<f32>,
    seed: u64,
) -> RgbImage {
    let (w, h) = (image.width, image.height);
    let mut out = RgbImage::new(w, h);
    let avx2 = seadock_core::cpu::has_avx2();
    out.par_chunks_mut(w as usize * 3)
        .zip(image.radiance.par_chunks(w as usize))
        .enumerate()
        .for_each_init(RowScratch::default, |scratch, (row, (px, rad))| {
            // One stream per row: the same seed gives the same image whatever
            // the thread schedule.
            let mut rng = Pcg64Mcg::seed_from_u64(
                seed.wrapping_add(row as u64)
                    .wrapping_mul(0xd134_2543_de82_ef95),
            );
            match full_well {
                None => read_noise_row(transfer, options, &mut rng, rad, px, scratch, avx2),
                Some(electrons) => shot_noise_row(transfer, options, electrons, &mut rng, rad, px),
            }
        });
    out
}

/// A row's buffers for [`read_noise_row`], kept across the rows a thread
/// renders.
#[derive(Default)]
struct RowScratch {
    /// The row's standard normal draws, one per value, in the stream's order.
    noise: Vec<f32>,
    /// The values whose table digital number may be wrong, by index.
    doubtful: Vec<u32>,
}

/// One row without shot noise: its values' normal draws first (one per
/// value in pixel and channel order),
/// then every digital number by the table in one pass without a branch per
/// value (eight at a time with AVX2), then the few doubtful values again by
/// [`Transfer::quantise`].
fn read_noise_row(
    transfer: &Transfer,
    options: &RenderOptions,
    rng: &mut Pcg64Mcg,
    rad: &[[f32; 3]],
    px: &mut [u8],
    scratch: &mut RowScratch,
    avx2: bool,
) {
    let rad = rad.as_flattened();
    let n = rad.len();
    let RowScratch { noise, doubtful } = scratch;
    // Every row is as long: the buffer (one per frame's worker) is sized, in
    // zeros, once and each row's draws overwrite the last row's; without
    // noise nothing draws and the zeros stay.
    noise.resize(n, 0.0);
    if options.noise_sigma_dn > 0.0 {
        Normals::new(rng).fill(noise);
    }
    doubtful.clear();
    let (exposure, sigma) = (options.exposure, options.noise_sigma_dn);
    transfer.quantise_row(rad, noise, (exposure, sigma), px, doubtful, avx2);
    for &k in doubtful.iter() {
        let k = k as usize;
        let linear = (rad[k] * exposure).clamp(0.0, 1.0);
        px[k] = transfer.quantise(linear, noise[k] * sigma);
    }
}

/// One row with shot noise of a full well of `electrons`: per value, its
/// Poisson draw, then its read noise draw, then its digital number.
fn shot_noise_row(
    transfer: &Transfer,
    options: &RenderOptions,
    electrons: f32,
    rng: &mut Pcg64Mcg,
    rad: &[[f32; 3]],
    px: &mut [u8],
) {
    let mut normals = Normals::new(rng);
    for (dst, r) in px.chunks_exact_mut(3).zip(rad) {
        for ch in 0..3 {
            let mut linear = (r[ch] * options.exposure).clamp(0.0, 1.0);
            // Poisson in the electron count, by its normal limit.
            let z = normals.next();
            linear = (linear + z * (linear / electrons).sqrt()).clamp(0.0, 1.0);
            let noise: f32 = if options.noise_sigma_dn > 0.0 {
                normals.next()
            } else {
                0.0
            };
            dst[ch] = transfer.quantise(linear, noise * options.noise_sigma_dn);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_transfer_table_stays_within_its_margin_of_powf() {
        let transfer = Transfer::new();
        let mut worst = 0.0f32;
        // Every 61st `f32` from 2⁻²⁴ to 1, and 1 itself.
        let end = 1.0f32.to_bits();
        for bits in (Transfer::BASE_BITS..=end).step_by(61).chain([end]) {
            let x = f32::from_bits(bits);
            let approx = transfer.approx(x).expect("in the table's range");
            worst = worst.max((approx - Transfer::exact(x)).abs());
        }
        assert!(worst <= Transfer::MARGIN_DN / 4.0, "worst {worst} DN");
        for outside in [0.0, -0.0, -0.3, 1e-9, f32::NAN, 1.5] {
            assert_eq!(transfer.approx(outside), None, "{outside}");
        }
    }

    #[test]
    fn quantisation_is_exactly_rounding_powf() {
        let transfer = Transfer::new();
        let reference = |x: f32, n: f32| (Transfer::exact(x) + n).round().clamp(0.0, 255.0) as u8;
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let mut near = 0;
        for i in 0..2_000_000u32 {
            let x: f32 = match i % 4 {
                0 => rand::RngExt::random(&mut rng),
                // Dark values, where the curve is steepest.
                1 => rand::RngExt::random::<f32>(&mut rng).powi(6),
                // Values whose curve lands on a rounding boundary.
                _ => {
                    let dn = rand::RngExt::random_range(&mut rng, 0..255) as f32 + 0.5;
                    (dn / 255.0).powf(2.2) * (1.0 + (i % 7) as f32 * 1e-7)
                }
            };
            let noise = if i % 3 == 0 {
                0.0
            } else {
                StandardNormal.sample(&mut rng)
            };
            let dn = transfer.quantise(x, noise);
            near += ((Transfer::exact(x) + noise).fract() - 0.5).abs().lt(&1e-3) as u32;
            assert_eq!(dn, reference(x, noise), "x {x}, noise {noise}");
        }
        assert!(near > 10_000, "{near} cases near a boundary");
        for (x, n) in [
            (0.0, 0.0),
            (-0.0, 0.7),
            (0.0, -3.0),
            (1.0, 3.0),
            (f32::NAN, 0.0),
            (1e-12, 0.4),
        ] {
            assert_eq!(transfer.quantise(x, n), reference(x, n), "{x}, {n}");
        }
        for k in -2000..=2800 {
            let x = k as f32 * 0.125 - 0.0625 * (k % 3) as f32;
            assert_eq!(
                round_half_away(x).0,
                x.round().clamp(0.0, 255.0) as u8,
                "{x}"
            );
        }
    }

    #[test]
    fn a_row_pass_gives_quantise_digital_numbers_with_and_without_avx2() {
        let transfer = Transfer::new();
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        // Radiance of every kind: in the table, dark, black, beyond 1,
        // negative, NaN, −0.0, and values that land on a rounding boundary.
        let n = 40_003;
        let radiance: Vec<f32> = (0..n)
            .map(|i| match i % 9 {
                0 => rand::RngExt::random::<f32>(&mut rng).powi(8),
                1 => [0.0, -0.0, f32::NAN, 1.0, 1.7, -0.2, 1e-9, f32::INFINITY][i / 9 % 8],
                2..=4 => {
                    let dn = rand::RngExt::random_range(&mut rng, 0..255) as f32 + 0.5;
                    (dn / 255.0).powf(2.2)
                }
                _ => rand::RngExt::random::<f32>(&mut rng) * 1.2,
            })
            .collect();
        let noise: Vec<f32> = (0..n)
            .map(|i| {
                if i % 4 == 0 {
                    0.0
                } else {
                    StandardNormal.sample(&mut rng)
                }
            })
            .collect();
        for (exposure, sigma) in [(1.0, 2.0), (0.7, 0.0), (1.3, 5.5)] {
            let expected: Vec<u8> = radiance
                .iter()
                .zip(&noise)
                .map(|(r, z)| transfer.quantise((r * exposure).clamp(0.0, 1.0), z * sigma))
                .collect();
            for avx2 in [false, seadock_core::cpu::has_avx2()] {
                let (mut out, mut doubtful) = (vec![0u8; n], Vec::new());
                transfer.quantise_row(
                    &radiance,
                    &noise,
                    (exposure, sigma),
                    &mut out,
                    &mut doubtful,
                    avx2,
                );
                assert!(
                    doubtful.windows(2).all(|p| p[0] < p[1]),
                    "in order, once each"
                );
                // Where not doubtful the pass's number is the answer.
                let mut fixed = out.clone();
                for &k in &doubtful {
                    let k = k as usize;
                    fixed[k] = transfer
                        .quantise((radiance[k] * exposure).clamp(0.0, 1.0), noise[k] * sigma);
                }
                assert_eq!(
                    fixed, expected,
                    "exposure {exposure}, σ {sigma}, avx2 {avx2}"
                );
                // The doubtful are the few: the outside values and those
                // near a boundary, not the bulk.
                assert!(doubtful.len() < n / 4, "{} doubtful of {n}", doubtful.len());
            }
        }
    }

    #[test]
    fn a_flat_field_gets_noise_of_its_sigma_with_gaussian_tails() {
        // σ puts ±3σ at ±15.5 DN around a field at 128 DN: a pixel is beyond
        // 3σ exactly when its digital number is 16 or more from 128.
        let sigma = 15.5 / 3.0;
        let (w, h) = (640u32, 480u32);
        let linear = (128.0f32 / 255.0).powf(2.2);
        let flat = RadianceImage {
            width: w,
            height: h,
            radiance: vec![[linear; 3]; (w * h) as usize],
            distance_mm: vec![1000.0; (w * h) as usize],
        };
        let options = RenderOptions {
            noise_sigma_dn: sigma,
            ..RenderOptions::default()
        };
        let image = sensor(&flat, &Transfer::new(), &options, None, 17);
        let dn: Vec<f64> = image.as_raw().iter().map(|&v| v as f64 - 128.0).collect();
        let n = dn.len() as f64;
        let mean = dn.iter().sum::<f64>() / n;
        let sd = (dn.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        // Rounding adds the variance 1/12 of a uniform step (Sheppard).
        let expected = (sigma as f64 * sigma as f64 + 1.0 / 12.0).sqrt();
        assert!(mean.abs() < 0.05, "mean {mean} DN");
        assert!(
            (sd / expected - 1.0).abs() < 0.01,
            "σ {sd}, expected {expected}"
        );
        // The normal's share beyond 3σ (Abramowitz & Stegun, table 26.1),
        // within four standard errors.
        let beyond = dn.iter().filter(|d| d.abs() >= 16.0).count() as f64 / n;
        let (share, tolerance) = (0.002_699_8, 4.0 * (0.002_699_8 / n).sqrt());
        assert!(
            (beyond - share).abs() < tolerance,
            "beyond 3σ: {beyond}, a normal's {share} ± {tolerance}"
        );
        let widest = dn.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        assert!(
            widest >= 22.0,
            "the widest deviation {widest} DN is under 4.3σ"
        );
    }
}
