//! [`Run::blend`]'s pixels two at a time in the 256-bit registers of
//! processors with AVX: each 128-bit half holds one pixel's [`Px`] and gets
//! exactly the operations, in the same order, that [`Run::blend`] gives it
//! in SSE (IEEE 754 rounds each lane alike; no fused multiply-add), so the
//! image is the same.

use std::arch::x86_64::{
    __m256, _mm_castps_si128, _mm_loadu_ps, _mm_movehl_ps, _mm_store_ss, _mm_storeu_ps,
    _mm_storeu_si64, _mm256_add_ps, _mm256_blend_ps, _mm256_castps256_ps128, _mm256_extractf128_ps,
    _mm256_mul_ps, _mm256_set_m128, _mm256_sub_ps,
};

use super::px::Px;
use super::{Column, Run};

/// Two pixels' [`Px`] side by side, `a` in the low half.
#[inline]
#[target_feature(enable = "avx")]
fn pair(a: Px, b: Px) -> __m256 {
    _mm256_set_m128(b.raw(), a.raw())
}

/// Two pixels' bilinear reads of a level: `line` at the columns `cols`
/// (a read's second sample the next one).
#[inline]
#[target_feature(enable = "avx")]
fn read(line: &[Px], cols: [Column; 2]) -> __m256 {
    let [(i0, f0), (i1, f1)] = cols.map(|(i, f)| (i as usize, f));
    let a = pair(line[i0], line[i1]);
    let b = pair(line[i0 + 1], line[i1 + 1]);
    _mm256_add_ps(a, _mm256_mul_ps(pair(f0, f1), _mm256_sub_ps(b, a)))
}

/// Blends the pixels of `out` from its start, two at a time, while both lie
/// in `run` and a third follows them (each pixel is loaded as 16 bytes, its
/// three channels and the next pixel's first; the first of a pair is stored
/// so too, that first channel put back as it was read, the second as its
/// 12, so that no load of the next pair straddles a store); `slots` and the
/// column reads `lo_cols`, `hi_cols` start at the same pixel. Returns the
/// number blended, even; [`Run::blend`] goes on from there.
///
/// # Safety
/// The processor has AVX.
#[target_feature(enable = "avx")]
pub(super) unsafe fn blend_pairs(
    run: &Run,
    slots: &[u32],
    out: &mut [[f32; 3]],
    lo_cols: &[Column],
    hi_cols: &[Column],
) -> usize {
    let n = out
        .len()
        .min(slots.len())
        .min(lo_cols.len())
        .min(hi_cols.len());
    let mut x = 0;
    while x + 2 < n {
        let (Some(m0), Some(m1)) = (run.member(slots[x]), run.member(slots[x + 1])) else {
            break;
        };
        let lo = read(run.lo.0, [lo_cols[x], lo_cols[x + 1]]);
        let hi = read(run.hi.0, [hi_cols[x], hi_cols[x + 1]]);
        let blurred = _mm256_add_ps(
            _mm256_mul_ps(pair(m0.rest, m1.rest), lo),
            _mm256_mul_ps(pair(m0.frac, m1.frac), hi),
        );
        let at = out[x..x + 3].as_mut_ptr().cast::<f32>();
        // SAFETY: the 16 bytes from pixel x are its channels and pixel
        // x + 1's first; from pixel x + 1, its channels and pixel x + 2's
        // first: all in `out[x..x + 3]`.
        let sharp = unsafe { _mm256_set_m128(_mm_loadu_ps(at.add(3)), _mm_loadu_ps(at)) };
        let value = _mm256_add_ps(
            _mm256_mul_ps(pair(m0.keep, m1.keep), sharp),
            _mm256_mul_ps(pair(m0.share, m1.share), blurred),
        );
        // The low half's fourth lane: pixel x + 1's first channel as read.
        let value = _mm256_blend_ps::<0b0000_1000>(value, sharp);
        let second = _mm256_extractf128_ps::<1>(value);
        // SAFETY: as the loads; pixel x's store puts back pixel x + 1's
        // first channel before pixel x + 1's store writes it.
        unsafe {
            _mm_storeu_ps(at, _mm256_castps256_ps128(value));
            _mm_storeu_si64(at.add(3).cast::<u8>(), _mm_castps_si128(second));
            _mm_store_ss(at.add(5), _mm_movehl_ps(second, second));
        }
        x += 2;
    }
    x
}
