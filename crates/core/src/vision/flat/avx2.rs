//! The AVX2 build of [`FlatMeans`]' sums: eight columns per step, in 32-bit
//! integers (exact: see [`super::MAX_AVX2_SIDE`]), so the same means and the
//! same flat boxes as the scalar sums. Also the unpacking of eight RGB
//! pixels into channel lanes, which the adaptive classifier's kernel reads
//! too.

use std::arch::x86_64::*;

use super::FlatMeans;

/// Eight pixels' channels from their RGB bytes at pixel `i`: the red, green
/// and blue levels, one a lane.
///
/// # Safety
/// `bytes` must hold pixels `i .. i + 8`.
#[inline]
#[target_feature(enable = "avx2")]
pub(in crate::vision) unsafe fn rgb_words(bytes: &[u8], i: usize) -> [__m256i; 3] {
    debug_assert!(bytes.len() >= 3 * (i + 8));
    // SAFETY: bytes 3i .. 3i + 24 lie in `bytes`: 16 of them, then 8.
    let (lo, hi) = unsafe {
        let p = bytes.as_ptr().add(3 * i);
        (
            _mm_loadu_si128(p as *const __m128i),
            _mm_loadl_epi64(p.add(16) as *const __m128i),
        )
    };
    let channel = |from_lo: __m128i, from_hi: __m128i| {
        let bytes = _mm_or_si128(_mm_shuffle_epi8(lo, from_lo), _mm_shuffle_epi8(hi, from_hi));
        _mm256_cvtepu8_epi32(bytes)
    };
    // Byte k of channel c is byte 3k + c of the 24: the first 16 from `lo`,
    // the rest from `hi` (−1 selects a zero).
    [
        channel(
            _mm_setr_epi8(0, 3, 6, 9, 12, 15, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
            _mm_setr_epi8(-1, -1, -1, -1, -1, -1, 2, 5, -1, -1, -1, -1, -1, -1, -1, -1),
        ),
        channel(
            _mm_setr_epi8(1, 4, 7, 10, 13, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
            _mm_setr_epi8(-1, -1, -1, -1, -1, 0, 3, 6, -1, -1, -1, -1, -1, -1, -1, -1),
        ),
        channel(
            _mm_setr_epi8(2, 5, 8, 11, 14, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
            _mm_setr_epi8(-1, -1, -1, -1, -1, 1, 4, 7, -1, -1, -1, -1, -1, -1, -1, -1),
        ),
    ]
}

/// [`FlatMeans`]' update of the column sums for the whole 8-pixel blocks of
/// the line `new` (its pixels those of columns `x0 ..`): takes the line
/// `old` (if any, as long) out and adds `new`; returns how many pixels it
/// did (the rest, under 8, are the caller's).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn update(
    columns: &mut [Vec<u32>; 6],
    x0: usize,
    old: Option<&[u8]>,
    new: &[u8],
) -> usize {
    let len = new.len() / 3;
    let n = len / 8 * 8;
    assert!(old.is_none_or(|old| old.len() == new.len()));
    assert!(columns.iter().all(|c| c.len() >= x0 + len));
    let mut i = 0;
    while i < n {
        // SAFETY (loads and stores): i + 8 <= n <= both lines' pixels, and
        // x0 + i + 8 <= every column vector's length (asserted).
        let add = unsafe { rgb_words(new, i) };
        let take = old.map(|old| unsafe { rgb_words(old, i) });
        for k in 0..3 {
            let (sum, squares) = (
                unsafe { columns[k].as_mut_ptr().add(x0 + i) } as *mut __m256i,
                unsafe { columns[k + 3].as_mut_ptr().add(x0 + i) } as *mut __m256i,
            );
            // The sums hold what is taken out already: the true sums never
            // wrap, so neither do these (32-bit wrapping adds, as exact).
            let (mut s, mut q) = unsafe { (_mm256_loadu_si256(sum), _mm256_loadu_si256(squares)) };
            s = _mm256_add_epi32(s, add[k]);
            q = _mm256_add_epi32(q, _mm256_mullo_epi32(add[k], add[k]));
            if let Some(take) = take {
                s = _mm256_sub_epi32(s, take[k]);
                q = _mm256_sub_epi32(q, _mm256_mullo_epi32(take[k], take[k]));
            }
            unsafe {
                _mm256_storeu_si256(sum, s);
                _mm256_storeu_si256(squares, q);
            }
        }
        i += 8;
    }
    n
}

/// [`FlatMeans::box_means`] for the whole 8-column blocks of the wanted
/// columns, from their first; returns how many columns it did (the rest,
/// under 8, are the caller's).
///
/// # Safety
/// The CPU must have AVX2, and the box must have at most
/// [`super::MAX_AVX2_SIDE`] pixels a side.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn box_means(flat: &mut FlatMeans, n: u32, limit: u64, inverse_n: f32) -> usize {
    let (side, half) = (flat.side, flat.side / 2);
    assert!(side <= super::MAX_AVX2_SIDE && (side * side) as u32 == n);
    let wanted = flat.wanted.clone();
    let count = wanted.len() / 8 * 8;
    // Every box of a wanted column lies in the summed ones, inside the image.
    assert!(wanted.start >= half && wanted.end + half <= flat.width);
    assert!(flat.columns.iter().all(|c| c.len() >= flat.width));
    assert!(flat.means.iter().all(|m| m.len() >= flat.width) && flat.flat.len() >= flat.width);
    // The spread never reaches 2³² (MAX_AVX2_SIDE): a larger limit is none.
    let limit = _mm256_set1_epi32(limit.min(u64::from(u32::MAX)) as u32 as i32);
    let (pixels, inverse_n) = (_mm256_set1_epi32(n as i32), _mm256_set1_ps(inverse_n));
    let mut x = wanted.start;
    while x < wanted.start + count {
        let mut sums = [_mm256_setzero_si256(); 6];
        for d in 0..side {
            for (sum, column) in sums.iter_mut().zip(&flat.columns) {
                // SAFETY: columns x − half .. x + 8 + half lie in the image.
                let v = unsafe {
                    _mm256_loadu_si256(column.as_ptr().add(x - half + d) as *const __m256i)
                };
                *sum = _mm256_add_epi32(*sum, v);
            }
        }
        // n² · variance, summed over the channels (each term ≥ 0).
        let spread = (0..3).fold(_mm256_setzero_si256(), |spread, k| {
            let term = _mm256_sub_epi32(
                _mm256_mullo_epi32(pixels, sums[k + 3]),
                _mm256_mullo_epi32(sums[k], sums[k]),
            );
            _mm256_add_epi32(spread, term)
        });
        // Unsigned `spread <= limit`.
        let within = _mm256_cmpeq_epi32(_mm256_min_epu32(spread, limit), spread);
        for (k, mean) in flat.means.iter_mut().enumerate() {
            let m = _mm256_mul_ps(_mm256_cvtepi32_ps(sums[k]), inverse_n);
            // SAFETY: x + 8 <= wanted.end <= the width.
            unsafe { _mm256_storeu_ps(mean.as_mut_ptr().add(x), m) };
        }
        // Eight 0-or-1 words to eight bytes, each a bool: each 128-bit half
        // packs its four into its low four bytes.
        let ones = _mm256_and_si256(within, _mm256_set1_epi32(1));
        let bytes = _mm256_packus_epi16(_mm256_packus_epi32(ones, ones), _mm256_setzero_si256());
        let lo = _mm_cvtsi128_si32(_mm256_castsi256_si128(bytes)) as u32;
        let hi = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(bytes)) as u32;
        // SAFETY: x + 8 <= the width <= flat.len(); bytes of 0 or 1 are bools.
        unsafe {
            std::ptr::write_unaligned(
                flat.flat.as_mut_ptr().add(x) as *mut u64,
                u64::from(lo) | u64::from(hi) << 32,
            )
        };
        x += 8;
    }
    count
}
