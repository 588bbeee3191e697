//! The blur's passes along whole rows of [`Px`]: each output value by the
//! same operations in the same order whether two pixels share a 256-bit AVX
//! register ([`super::wide`], where the processor has it) or each has its
//! own 128-bit one, so the image does not depend on the processor.

use super::px::Px;
#[cfg(target_arch = "x86_64")]
use super::wide;

/// `sums[i] + v[i]` into `sums[i]`; `wide`: the processor has AVX.
#[inline]
pub(super) fn accumulate(sums: &mut [Px], v: &[Px], wide: bool) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` says the processor has AVX.
        unsafe { wide::accumulate(sums, v) };
        return;
    }
    let _ = wide;
    for (s, v) in sums.iter_mut().zip(v) {
        *s = *s + *v;
    }
}

/// A box pass's step down the columns: `norm · sums[i]` into `out[i]`, then
/// `sums[i] + (add[i] − sub[i])` into `sums[i]`; `wide`: the processor has
/// AVX.
#[inline]
pub(super) fn column_step(
    out: &mut [Px],
    sums: &mut [Px],
    (add, sub): (&[Px], &[Px]),
    norm: f32,
    wide: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` says the processor has AVX.
        unsafe { wide::column_step(out, sums, (add, sub), norm) };
        return;
    }
    let _ = wide;
    for (((o, s), p), m) in out.iter_mut().zip(sums.iter_mut()).zip(add).zip(sub) {
        *o = norm * *s;
        *s = *s + (*p - *m);
    }
}

/// `a[i] + f · (b[i] − a[i])` into `out[i]`; `wide`: the processor has AVX.
#[inline]
pub(super) fn lerp(out: &mut [Px], (a, b): (&[Px], &[Px]), f: f32, wide: bool) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` says the processor has AVX.
        unsafe { wide::lerp(out, (a, b), f) };
        return;
    }
    let _ = wide;
    for (o, (&a, &b)) in out.iter_mut().zip(a.iter().zip(b)) {
        *o = a + f * (b - a);
    }
}
