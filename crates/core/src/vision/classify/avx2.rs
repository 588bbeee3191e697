//! [`HueClassifier::classify_rgb`] and its HSV steps eight colours at a
//! time with AVX2, for the adaptive classifier's AVX2 passes (the hue
//! classifier's own pass stays scalar): the same `f32` operations in the
//! same order as the scalar code, so the same class bytes.

use std::arch::x86_64::*;

use super::HueClassifier;

/// The largest and the smallest channel of eight colours, as
/// `r.max(g).max(b)` and `r.min(g).min(b)` (no NaN occurs).
#[inline]
#[target_feature(enable = "avx2")]
pub(in crate::vision) fn extremes([r, g, b]: [__m256; 3]) -> (__m256, __m256) {
    (
        _mm256_max_ps(_mm256_max_ps(r, g), b),
        _mm256_min_ps(_mm256_min_ps(r, g), b),
    )
}

/// [`super::hue_deg`] of eight colours; lanes with `delta` 0 hold garbage.
#[inline]
#[target_feature(enable = "avx2")]
pub(in crate::vision) fn hue_deg([r, g, b]: [__m256; 3], max: __m256, delta: __m256) -> __m256 {
    let is_r = _mm256_cmp_ps::<_CMP_EQ_OQ>(max, r);
    let is_g = _mm256_andnot_ps(is_r, _mm256_cmp_ps::<_CMP_EQ_OQ>(max, g));
    let numerator = _mm256_blendv_ps(
        _mm256_blendv_ps(_mm256_sub_ps(r, g), _mm256_sub_ps(b, r), is_g),
        _mm256_sub_ps(g, b),
        is_r,
    );
    let q = _mm256_div_ps(numerator, delta);
    let sector = _mm256_blendv_ps(
        _mm256_blendv_ps(
            _mm256_add_ps(q, _mm256_set1_ps(4.0)),
            _mm256_add_ps(q, _mm256_set1_ps(2.0)),
            is_g,
        ),
        q,
        is_r,
    );
    let hue = _mm256_mul_ps(_mm256_set1_ps(60.0), sector);
    let negative = _mm256_cmp_ps::<_CMP_LT_OQ>(hue, _mm256_setzero_ps());
    _mm256_blendv_ps(hue, _mm256_add_ps(hue, _mm256_set1_ps(360.0)), negative)
}

/// `|a − b|`.
#[inline]
#[target_feature(enable = "avx2")]
pub(in crate::vision) fn abs_difference(a: __m256, b: __m256) -> __m256 {
    _mm256_andnot_ps(_mm256_set1_ps(-0.0), _mm256_sub_ps(a, b))
}

/// [`HueClassifier::classify_rgb`] of eight colours, one class byte a lane.
#[inline]
#[target_feature(enable = "avx2")]
pub(in crate::vision) fn classify_rgb(classifier: &HueClassifier, c: [__m256; 3]) -> __m256i {
    let (max, min) = extremes(c);
    let delta = _mm256_sub_ps(max, min);
    let gate = _mm256_and_ps(
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(max, _mm256_set1_ps(classifier.gate_value)),
            _mm256_cmp_ps::<_CMP_GT_OQ>(delta, _mm256_setzero_ps()),
        ),
        _mm256_cmp_ps::<_CMP_GE_OQ>(
            delta,
            _mm256_mul_ps(_mm256_set1_ps(classifier.gate_saturation), max),
        ),
    );
    if _mm256_movemask_ps(gate) == 0 {
        return _mm256_setzero_si256();
    }
    let saturation = _mm256_div_ps(delta, max);
    let hue = hue_deg(c, max, delta);
    let mut classes = _mm256_setzero_ps();
    for (bit, w) in classifier.windows.iter().enumerate() {
        let d = abs_difference(hue, _mm256_set1_ps(w.hue_deg));
        let around = _mm256_min_ps(d, _mm256_sub_ps(_mm256_set1_ps(360.0), d));
        let matched = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(around, _mm256_set1_ps(w.tolerance_deg)),
                _mm256_cmp_ps::<_CMP_GE_OQ>(saturation, _mm256_set1_ps(w.min_saturation)),
            ),
            _mm256_cmp_ps::<_CMP_GE_OQ>(max, _mm256_set1_ps(w.min_value)),
        );
        classes = _mm256_or_ps(
            classes,
            _mm256_and_ps(matched, _mm256_castsi256_ps(_mm256_set1_epi32(1 << bit))),
        );
    }
    _mm256_castps_si256(_mm256_and_ps(classes, gate))
}

#[cfg(test)]
pub(in crate::vision) mod tests {
    use super::*;
    use crate::marker::MarkerModel;

    /// The eight lanes of a vector.
    pub(in crate::vision) fn lanes(v: __m256i) -> [i32; 8] {
        // SAFETY: both are 32 bytes of plain integers.
        unsafe { std::mem::transmute(v) }
    }

    /// Eight lanes from eight values.
    #[target_feature(enable = "avx2")]
    pub(in crate::vision) fn vector(v: [f32; 8]) -> __m256 {
        // SAFETY: `v` holds eight f32.
        unsafe { _mm256_loadu_ps(v.as_ptr()) }
    }

    /// Every 8-bit colour, eight blues at a time, against the scalar
    /// classifier.
    #[target_feature(enable = "avx2")]
    fn every_colour(classifier: &HueClassifier) {
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b0 in (0..256).step_by(8) {
                    let blues: [u8; 8] = std::array::from_fn(|l| (b0 + l) as u8);
                    let c = [
                        vector([f32::from(r); 8]),
                        vector([f32::from(g); 8]),
                        vector(blues.map(f32::from)),
                    ];
                    let got = lanes(classify_rgb(classifier, c));
                    for (l, &b) in blues.iter().enumerate() {
                        let want = classifier.classify_rgb(r, g, b);
                        assert_eq!(got[l], i32::from(want), "rgb {r} {g} {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn eight_lanes_classify_every_colour_as_the_scalar_classifier() {
        if !crate::cpu::has_avx2() {
            eprintln!("no AVX2 on this CPU");
            return;
        }
        // SAFETY: the CPU has AVX2.
        unsafe { every_colour(&HueClassifier::new(&MarkerModel::default())) }
    }
}
