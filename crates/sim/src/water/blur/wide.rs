//! The blur's per-pixel passes two pixels at a time in the 256-bit
//! registers of processors with AVX ([`Run::blend`]'s row blend and
//! [`super::lanes`]' row passes): each 128-bit half holds one pixel's
//! [`Px`] and gets exactly the operations, in the same order, that the
//! 128-bit code gives it (IEEE 754 rounds each lane alike; no fused
//! multiply-add), so the image is the same.

use std::arch::x86_64::{
    __m256, _mm_castps_si128, _mm_loadu_ps, _mm_movehl_ps, _mm_store_ss, _mm_storeu_ps,
    _mm_storeu_si64, _mm256_add_ps, _mm256_blend_ps, _mm256_castps256_ps128, _mm256_extractf128_ps,
    _mm256_loadu_ps, _mm256_mul_ps, _mm256_permute2f128_ps, _mm256_set_m128, _mm256_set1_ps,
    _mm256_setzero_ps, _mm256_storeu_ps, _mm256_sub_ps,
};

use super::px::Px;
use super::{Mixes, PairColumn, Run};

/// Two pixels' bilinear reads of a level: `line` at the columns `cols`
/// (a read's second sample the next one), each pixel's two samples by one
/// 32-byte load.
///
/// # Safety
/// Each column's sample and the next lie in `line`.
#[inline]
#[target_feature(enable = "avx")]
unsafe fn read(line: &[Px], cols: &PairColumn) -> __m256 {
    let [i0, i1] = cols.at.map(|i| i as usize);
    let at = line.as_ptr().cast::<f32>();
    // SAFETY: the caller's; a `Px` is four `f32`.
    let (l0, l1) = unsafe {
        (
            _mm256_loadu_ps(at.add(4 * i0)),
            _mm256_loadu_ps(at.add(4 * i1)),
        )
    };
    let a = _mm256_permute2f128_ps::<0x20>(l0, l1);
    let b = _mm256_permute2f128_ps::<0x31>(l0, l1);
    // SAFETY: `fx` is two `Px`, eight `f32`.
    let fx = unsafe { _mm256_loadu_ps(cols.fx.as_ptr().cast::<f32>()) };
    _mm256_add_ps(a, _mm256_mul_ps(fx, _mm256_sub_ps(b, a)))
}

/// Two pixels' blurred shares and upper weights, `[share₀ | share₁]` and
/// `[frac₀ | frac₁]`, by one 32-byte load each.
#[inline]
#[target_feature(enable = "avx")]
fn shares(m0: &Mixes, m1: &Mixes) -> (__m256, __m256) {
    // SAFETY: `Mixes` is `repr(C)` with `share` and `frac`, eight `f32`,
    // first.
    let (q0, q1) = unsafe {
        (
            _mm256_loadu_ps(std::ptr::from_ref(m0).cast::<f32>()),
            _mm256_loadu_ps(std::ptr::from_ref(m1).cast::<f32>()),
        )
    };
    (
        _mm256_permute2f128_ps::<0x20>(q0, q1),
        _mm256_permute2f128_ps::<0x31>(q0, q1),
    )
}

/// Blends the pixels of `out` from its start, two at a time, while both lie
/// in `run` and a third follows them (each pixel is loaded as 16 bytes, its
/// three channels and the next pixel's first; the first of a pair is stored
/// so too, that first channel put back as it was read, the second as its
/// 12, so that no load of the next pair straddles a store); `slots` and the
/// pair reads `pairs` (lower and upper level) start at the same pixel.
/// Returns the number blended, even; [`Run::blend`] goes on from there.
/// The complements `1 − share` and `1 − frac` are taken here as
/// [`Mixes::keep`] and [`Mixes::rest`] take them.
///
/// # Safety
/// The processor has AVX, and each column read's sample and the next lie in
/// the run's lines.
#[target_feature(enable = "avx")]
pub(super) unsafe fn blend_pairs(
    run: &Run,
    slots: &[u32],
    out: &mut [[f32; 3]],
    (lo_pairs, hi_pairs): (&[PairColumn], &[PairColumn]),
) -> usize {
    let n = out
        .len()
        .min(slots.len())
        .min(lo_pairs.len())
        .min(hi_pairs.len());
    let one = _mm256_set1_ps(1.0);
    let mut x = 0;
    while x + 2 < n {
        let (Some(m0), Some(m1)) = (run.member(slots[x]), run.member(slots[x + 1])) else {
            break;
        };
        // SAFETY: the caller's.
        let (lo, hi) = unsafe { (read(run.lo.0, &lo_pairs[x]), read(run.hi.0, &hi_pairs[x])) };
        let (share, frac) = shares(m0, m1);
        let (keep, rest) = (_mm256_sub_ps(one, share), _mm256_sub_ps(one, frac));
        let blurred = _mm256_add_ps(_mm256_mul_ps(rest, lo), _mm256_mul_ps(frac, hi));
        let at = out[x..x + 3].as_mut_ptr().cast::<f32>();
        // SAFETY: the 16 bytes from pixel x are its channels and pixel
        // x + 1's first; from pixel x + 1, its channels and pixel x + 2's
        // first: all in `out[x..x + 3]`.
        let sharp = unsafe { _mm256_set_m128(_mm_loadu_ps(at.add(3)), _mm_loadu_ps(at)) };
        let value = _mm256_add_ps(_mm256_mul_ps(keep, sharp), _mm256_mul_ps(share, blurred));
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

/// Two pixels of `v` from pixel `i` (both in `v`).
///
/// # Safety
/// Pixels `i` and `i + 1` lie in `v`; the processor has AVX.
#[inline]
#[target_feature(enable = "avx")]
unsafe fn load2(v: &[Px], i: usize) -> __m256 {
    debug_assert!(i + 1 < v.len());
    // SAFETY: the caller's; a `Px` is four `f32`.
    unsafe { _mm256_loadu_ps(v.as_ptr().add(i).cast::<f32>()) }
}

/// Two pixels into `v` from pixel `i`.
///
/// # Safety
/// As [`load2`].
#[inline]
#[target_feature(enable = "avx")]
unsafe fn store2(v: &mut [Px], i: usize, value: __m256) {
    debug_assert!(i + 1 < v.len());
    // SAFETY: the caller's.
    unsafe { _mm256_storeu_ps(v.as_mut_ptr().add(i).cast::<f32>(), value) }
}

/// [`super::lanes::lerp`] two pixels at a time.
///
/// # Safety
/// The processor has AVX.
#[target_feature(enable = "avx")]
pub(super) unsafe fn lerp(out: &mut [Px], (a, b): (&[Px], &[Px]), f: f32) {
    let n = out.len().min(a.len()).min(b.len());
    let k = _mm256_set1_ps(f);
    let mut i = 0;
    while i + 1 < n {
        // SAFETY: `i + 1 < n`.
        unsafe {
            let (a, b) = (load2(a, i), load2(b, i));
            store2(
                out,
                i,
                _mm256_add_ps(a, _mm256_mul_ps(k, _mm256_sub_ps(b, a))),
            );
        }
        i += 2;
    }
    if i < n {
        out[i] = a[i] + f * (b[i] - a[i]);
    }
}

/// A box pass of radius `r` down the columns of the `w`×`h` plane `b`
/// (rows clamped at its edges) into `out`, `norm` times each running sum,
/// for strips of sixteen columns from the left, their sums held in
/// registers: each column gets the operations of `box3`'s scalar column
/// loop in the same order. Returns the number of columns done; the rest
/// are left to that loop.
///
/// # Safety
/// The processor has AVX; `b` and `out` hold `w`×`h` pixels.
#[target_feature(enable = "avx")]
pub(super) unsafe fn box_columns(
    out: &mut [Px],
    b: &[Px],
    (w, h): (usize, usize),
    r: usize,
    norm: f32,
) -> usize {
    /// Registers per strip, two pixels each.
    const S: usize = 8;
    assert!(out.len() >= w * h && b.len() >= w * h && h > 0);
    let k = _mm256_set1_ps(norm);
    let row = |y: isize| y.clamp(0, h as isize - 1) as usize * w;
    let ri = r as isize;
    let mut x = 0;
    while x + 2 * S <= w {
        let mut sums = [_mm256_setzero_ps(); S];
        for y in -ri..=ri {
            let at = row(y) + x;
            for (j, s) in sums.iter_mut().enumerate() {
                // SAFETY: `at + 2 j + 1` lies in row `y`'s strip.
                *s = _mm256_add_ps(*s, unsafe { load2(b, at + 2 * j) });
            }
        }
        for y in 0..h as isize {
            let (add, sub, to) = (row(y + ri + 1) + x, row(y - ri) + x, y as usize * w + x);
            for (j, s) in sums.iter_mut().enumerate() {
                // SAFETY: as above, in rows `y + r + 1`, `y − r` and `y`.
                unsafe {
                    store2(out, to + 2 * j, _mm256_mul_ps(k, *s));
                    let step = _mm256_sub_ps(load2(b, add + 2 * j), load2(b, sub + 2 * j));
                    *s = _mm256_add_ps(*s, step);
                }
            }
        }
        x += 2 * S;
    }
    x
}
