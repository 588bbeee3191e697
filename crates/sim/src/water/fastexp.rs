//! `e^x` in `f32` without a library call: the water's attenuation asks for
//! a dozen exponentials per pixel, and `expf` through the C library was an
//! eighth of a turbid frame (a call each, nothing vectorised).
//!
//! `e^x = 2^n · 2^f` with `n = round(x log₂e)` and `|f| ≤ ½`; `2^f` by its
//! Taylor series to degree 6, whose truncation error, `(½ ln 2)^7 / 7!`, is
//! 1.2·10⁻⁷: the result is within a few `f32` rounding errors (a relative
//! 3·10⁻⁷, which a test checks) of the exact value.

/// The arguments' range: e^−87.3 ≈ 10⁻³⁸ stands for 0.
const LOWEST: f32 = -87.3;
const HIGHEST: f32 = 88.0;
/// Adding 1.5·2²³ rounds to the nearest integer in the low mantissa bits
/// (no `roundf` call, which the baseline x86-64 lacks).
const SHIFTER: f32 = 12_582_912.0;
/// ln 2 in two parts (Cody & Waite), so that `x − n ln 2` keeps its accuracy.
const LN2_HIGH: f32 = 0.693_145_75;
const LN2_LOW: f32 = 1.428_606_8e-6;
/// The bits of [`SHIFTER`]: what `n` sits above in `x log₂e + SHIFTER`.
const SHIFTER_BITS: i32 = SHIFTER.to_bits() as i32;
/// The Taylor coefficients of `2^f = e^r`, highest degree first, for
/// Horner's rule: 1 + r (1 + r (½ + r (⅙ + r (1/24 + r (1/120 + r/720))))).
const TAYLOR: [f32; 7] = [
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// `e^x` to a relative 3·10⁻⁷ over [−87.3, 88]; outside, the arguments
/// are clamped to that range; NaN stays NaN.
/// Branch-free, so that the three channels' calls overlap.
#[inline]
pub(crate) fn exp(x: f32) -> f32 {
    let x = x.clamp(LOWEST, HIGHEST);
    let t = x * std::f32::consts::LOG2_E + SHIFTER;
    let n = t - SHIFTER;
    let r = (x - n * LN2_HIGH) - n * LN2_LOW;
    let p = TAYLOR[1..].iter().fold(TAYLOR[0], |p, &c| c + r * p);
    let scale = f32::from_bits(((t.to_bits() as i32 - SHIFTER_BITS + 127) << 23) as u32);
    p * scale
}

/// [`exp`] of each of three values, in one SSE register's lanes on x86-64
/// (part of its baseline): the same `f32` operations lane by lane (packed
/// IEEE 754 arithmetic rounds each lane as the scalar one does; no fused
/// multiply-add), so exactly `x.map(exp)`, at about a third of the cost.
/// The water asks for its attenuations per channel in threes.
#[inline]
pub(crate) fn exp3(x: [f32; 3]) -> [f32; 3] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE and SSE2 are part of every x86-64 CPU.
        unsafe {
            let splat = _mm_set1_ps;
            let v = _mm_setr_ps(x[0], x[1], x[2], 0.0);
            // `clamp`: max and min with the bound first keep a NaN.
            let v = _mm_min_ps(splat(HIGHEST), _mm_max_ps(splat(LOWEST), v));
            let shifter = splat(SHIFTER);
            let t = _mm_add_ps(_mm_mul_ps(v, splat(std::f32::consts::LOG2_E)), shifter);
            let n = _mm_sub_ps(t, shifter);
            let r = _mm_sub_ps(
                _mm_sub_ps(v, _mm_mul_ps(n, splat(LN2_HIGH))),
                _mm_mul_ps(n, splat(LN2_LOW)),
            );
            let mut p = splat(TAYLOR[0]);
            for &c in &TAYLOR[1..] {
                p = _mm_add_ps(splat(c), _mm_mul_ps(r, p));
            }
            let exponent = _mm_slli_epi32::<23>(_mm_add_epi32(
                _mm_sub_epi32(_mm_castps_si128(t), _mm_set1_epi32(SHIFTER_BITS)),
                _mm_set1_epi32(127),
            ));
            let out =
                std::mem::transmute::<__m128, [f32; 4]>(_mm_mul_ps(p, _mm_castsi128_ps(exponent)));
            [out[0], out[1], out[2]]
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.map(exp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_is_the_exponential_to_a_few_roundings() {
        let mut worst = 0.0f64;
        for i in -873_000..=880_000 {
            let x = i as f32 * 1e-4;
            let exact = (x as f64).exp();
            worst = worst.max(((exp(x) as f64 - exact) / exact).abs());
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-100.0) < 1e-37 && exp(f32::NEG_INFINITY) < 1e-37);
        assert_eq!(exp(100.0), exp(88.0));
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn three_at_once_are_each_one_alone_bit_for_bit() {
        let specials = [
            0.0,
            -0.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -87.3,
            88.0,
            -100.0,
            1e-30,
        ];
        let mut values: Vec<f32> = (-900_000..=900_000)
            .map(|i| i as f32 * 1e-4 + 0.37e-4)
            .collect();
        values.extend(specials);
        for three in values.chunks(3) {
            let x = [three[0], three[three.len() / 2], three[three.len() - 1]];
            let (a, b) = (exp3(x), x.map(exp));
            for c in 0..3 {
                assert_eq!(a[c].to_bits(), b[c].to_bits(), "{}", x[c]);
            }
        }
    }
}
