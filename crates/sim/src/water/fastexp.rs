//! `e^x` in `f32` without a library call: the water's attenuation asks for
//! a dozen exponentials per pixel, and `expf` through the C library was an
//! eighth of a turbid frame (a call each, nothing vectorised).
//!
//! `e^x = 2^n · 2^f` with `n = round(x log₂e)` and `|f| ≤ ½`; `2^f` by its
//! Taylor series to degree 6, whose truncation error, `(½ ln 2)^7 / 7!`, is
//! 1.2·10⁻⁷: the result is within a few `f32` rounding errors (a relative
//! 3·10⁻⁷, which a test checks) of the exact value.

/// `e^x` to a relative 3·10⁻⁷ over [−87.3, 88]; outside, the arguments
/// are clamped to that range (e^−87.3 ≈ 10⁻³⁸ stands for 0); NaN stays NaN.
/// Branch-free, so that the three channels' calls overlap.
#[inline]
pub(crate) fn exp(x: f32) -> f32 {
    // Adding 1.5·2²³ rounds to the nearest integer in the low mantissa bits
    // (no `roundf` call, which the baseline x86-64 lacks).
    const SHIFTER: f32 = 12_582_912.0;
    let x = x.clamp(-87.3, 88.0);
    let t = x * std::f32::consts::LOG2_E + SHIFTER;
    let n = t - SHIFTER;
    // r = x − n ln 2, with ln 2 in two parts (Cody & Waite) for accuracy.
    let r = (x - n * 0.693_145_75) - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let scale = f32::from_bits(((t.to_bits() as i32 - 0x4B40_0000 + 127) << 23) as u32);
    p * scale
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
}
