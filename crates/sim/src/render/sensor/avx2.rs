//! The AVX2 build of [`super::Transfer::quantise_row`]: eight values per
//! step, the table's (value, slope) pairs fetched with two gathers of four.
//! The same `f32` operations in the same order as the scalar loop (no fused
//! multiply-add), so the same digital numbers.

use std::arch::x86_64::*;

use super::Transfer;

/// [`Transfer::quantise_row`] for the whole 8-value blocks of `radiance`:
/// writes their digital numbers into `out` and pushes the indices of the
/// doubtful ones onto `doubtful`; returns how many values it did (the
/// rest, under 8, are the caller's).
///
/// # Safety
/// The CPU must have AVX2; `noise` and `out` must be at least as long as
/// `radiance`.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn quantise_blocks(
    transfer: &Transfer,
    radiance: &[f32],
    noise: &[f32],
    exposure: f32,
    sigma_dn: f32,
    out: &mut [u8],
    doubtful: &mut Vec<u32>,
) -> usize {
    let n = radiance.len() / 8 * 8;
    assert!(noise.len() >= n && out.len() >= n);
    // The gathers read the table at indices of at most SPAN_BITS >> SHIFT.
    assert!(transfer.table.len() > (Transfer::SPAN_BITS >> Transfer::SHIFT) as usize);
    let pairs = transfer.table.as_ptr() as *const i64;
    let (exposure, sigma) = (_mm256_set1_ps(exposure), _mm256_set1_ps(sigma_dn));
    let (zero, one, top) = (
        _mm256_setzero_ps(),
        _mm256_set1_ps(1.0),
        _mm256_set1_ps(255.0),
    );
    let base = _mm256_set1_epi32(Transfer::BASE_BITS as i32);
    let span = _mm256_set1_epi32(Transfer::SPAN_BITS as i32);
    let low = _mm256_set1_epi32((1 << Transfer::SHIFT) - 1);
    let step = _mm256_set1_ps(1.0 / (1 << Transfer::SHIFT) as f32);
    let rounder = _mm256_set1_ps(Transfer::ROUNDER);
    let magnitude = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
    let margin = _mm256_set1_ps(0.5 - Transfer::MARGIN_DN);
    // Room for every value's index up front, so that the loop has no call
    // (a `push` that may grow): around a call every vector register is
    // spilled and every constant loaded again, each block.
    doubtful.reserve(n);
    let (indices, mut len) = (doubtful.as_mut_ptr(), doubtful.len());
    let mut k = 0;
    while k < n {
        // SAFETY (loads and stores): k + 8 <= n <= every slice's length.
        let r = unsafe { _mm256_loadu_ps(radiance.as_ptr().add(k)) };
        let z = unsafe { _mm256_loadu_ps(noise.as_ptr().add(k)) };
        // `(r · exposure).clamp(0, 1)`: max and min with the bound first
        // keep a NaN, as `clamp` does.
        let linear = _mm256_min_ps(one, _mm256_max_ps(zero, _mm256_mul_ps(r, exposure)));
        let offset = _mm256_sub_epi32(_mm256_castps_si256(linear), base);
        let clamped = _mm256_min_epu32(offset, span);
        let outside = _mm256_xor_si256(_mm256_cmpeq_epi32(clamped, offset), _mm256_set1_epi32(-1));
        let i = _mm256_srli_epi32::<{ Transfer::SHIFT as i32 }>(clamped);
        let frac = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_and_si256(clamped, low)), step);
        // Each pair (value, slope) as one 64-bit element: two gathers of
        // four elements, not two of eight. The indices go in as
        // (0, 1, 4, 5) and (2, 3, 6, 7) so that the shuffles, which work
        // within 128-bit halves, leave the values and slopes in order.
        let quads = _mm256_permute4x64_epi64::<0b11_01_10_00>(i);
        // SAFETY: `i` is at most SPAN_BITS >> SHIFT, inside the table
        // (asserted above); a pair is 8 bytes, its value then its slope.
        let (low, high) = unsafe {
            (
                _mm256_castsi256_ps(_mm256_i32gather_epi64::<8>(
                    pairs,
                    _mm256_castsi256_si128(quads),
                )),
                _mm256_castsi256_ps(_mm256_i32gather_epi64::<8>(
                    pairs,
                    _mm256_extracti128_si256::<1>(quads),
                )),
            )
        };
        let a = _mm256_shuffle_ps::<0b10_00_10_00>(low, high);
        let slope = _mm256_shuffle_ps::<0b11_01_11_01>(low, high);
        let dn = _mm256_add_ps(a, _mm256_mul_ps(slope, frac));
        let value = _mm256_add_ps(dn, _mm256_mul_ps(z, sigma));
        let nearest = _mm256_sub_ps(_mm256_add_ps(value, rounder), rounder);
        let off = _mm256_and_ps(_mm256_sub_ps(value, nearest), magnitude);
        // Not below the margin, NaN included.
        let near_boundary = _mm256_cmp_ps::<_CMP_NLT_UQ>(off, margin);
        let bad = _mm256_or_ps(near_boundary, _mm256_castsi256_ps(outside));
        let mut mask = _mm256_movemask_ps(bad) as u32;
        while mask != 0 {
            // SAFETY: at most one index per value, n in all, was reserved.
            unsafe {
                indices
                    .add(len)
                    .write((k + mask.trailing_zeros() as usize) as u32)
            };
            len += 1;
            mask &= mask - 1;
        }
        let whole = _mm256_cvttps_epi32(_mm256_min_ps(top, _mm256_max_ps(zero, nearest)));
        // Eight 32-bit integers in 0..=255 to eight bytes: each 128-bit
        // half packs its four into its low four bytes, which one permute
        // brings together.
        let words = _mm256_packus_epi32(whole, whole);
        let bytes = _mm256_packus_epi16(words, words);
        let eight = _mm256_permutevar8x32_epi32(bytes, _mm256_setr_epi32(0, 4, 0, 4, 0, 4, 0, 4));
        // SAFETY: k + 8 <= n <= out.len().
        unsafe {
            _mm_storel_epi64(
                out.as_mut_ptr().add(k) as *mut __m128i,
                _mm256_castsi256_si128(eight),
            )
        };
        k += 8;
    }
    // SAFETY: the first `len` indices are written, within the capacity.
    unsafe { doubtful.set_len(len) };
    n
}
