//! The AVX2 kernel of the fitness: eight sample points per step, their pixel
//! bytes fetched with one gather.

use std::arch::x86_64::*;
use std::ops::Range;

use crate::fitness::pattern::SamplePattern;
use crate::fitness::silhouette::Silhouette;
use crate::vision::HueClassMap;

/// How many points of `range` (whole 8-point blocks), relative radii scaled
/// by `grow`, land on pixels of ball `bit`: the same count as
/// [`super::hits_scalar`]. Unless `CHECKED`, every
/// point must lie on the image; if `CHECKED`, points off it read the map's
/// empty sentinel.
///
/// # Safety
/// The CPU must have AVX2, FMA and POPCNT; `range` must start and end on
/// multiples of 8 within the pattern; unless `CHECKED`, every point must lie
/// on the image.
#[target_feature(enable = "avx2,fma,popcnt")]
pub(super) unsafe fn hits<const CHECKED: bool>(
    map: &HueClassMap,
    pattern: &SamplePattern,
    s: &Silhouette,
    inv_rho: f32,
    grow: f32,
    range: Range<usize>,
    bit: u32,
) -> u32 {
    let data = map.padded_data().as_ptr() as *const i32;
    let (cu, cv) = (_mm256_set1_ps(s.u + 0.5), _mm256_set1_ps(s.v + 0.5));
    let [a, b, c, d] = s.axes;
    let (m11, m12, m21, m22) = (
        _mm256_set1_ps(a),
        _mm256_set1_ps(b),
        _mm256_set1_ps(c),
        _mm256_set1_ps(d),
    );
    let inv = _mm256_set1_ps(inv_rho);
    let grow = _mm256_set1_ps(grow);
    let zero = _mm256_setzero_ps();
    let width = _mm256_set1_epi32(map.width() as i32);
    let (w, h) = (
        _mm256_set1_ps(map.width() as f32),
        _mm256_set1_ps(map.height() as f32),
    );
    let sentinel = _mm256_set1_epi32((map.width() * map.height()) as i32);
    let mask = _mm256_set1_epi32(1 << bit);
    let mut misses = 0u32;
    let mut j = range.start;
    while j < range.end {
        // SAFETY (all loads): j + 8 <= range.end <= the pattern's length.
        let c = unsafe { _mm256_loadu_ps(pattern.cos.as_ptr().add(j)) };
        let sn = unsafe { _mm256_loadu_ps(pattern.sin.as_ptr().add(j)) };
        let rel = unsafe { _mm256_loadu_ps(pattern.relative.as_ptr().add(j)) };
        let px = unsafe { _mm256_loadu_ps(pattern.pixels.as_ptr().add(j)) };
        let r = _mm256_max_ps(_mm256_fmadd_ps(px, inv, _mm256_mul_ps(rel, grow)), zero);
        let du = _mm256_fmadd_ps(m11, c, _mm256_mul_ps(m12, sn));
        let dv = _mm256_fmadd_ps(m21, c, _mm256_mul_ps(m22, sn));
        let uf = _mm256_fmadd_ps(r, du, cu);
        let vf = _mm256_fmadd_ps(r, dv, cv);
        let (u, v) = (_mm256_cvttps_epi32(uf), _mm256_cvttps_epi32(vf));
        let mut index = _mm256_add_epi32(_mm256_mullo_epi32(v, width), u);
        if CHECKED {
            let on_image = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(uf, zero),
                    _mm256_cmp_ps::<_CMP_GE_OQ>(vf, zero),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(uf, w),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(vf, h),
                ),
            );
            index = _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(sentinel),
                _mm256_castsi256_ps(index),
                on_image,
            ));
        }
        // SAFETY: every index is a pixel of the map or its sentinel, and the
        // map's padding makes the four bytes read there readable.
        let bytes = unsafe { _mm256_i32gather_epi32::<1>(data, index) };
        let unmatched = _mm256_cmpeq_epi32(_mm256_and_si256(bytes, mask), _mm256_setzero_si256());
        misses += (_mm256_movemask_ps(_mm256_castsi256_ps(unmatched)) as u32).count_ones();
        j += 8;
    }
    (range.end - range.start) as u32 - misses
}
