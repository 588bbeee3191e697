//! The blur's blend of two rows of [`Px`]: each output value by the same
//! operations in the same order whether two pixels share a 256-bit AVX
//! register ([`super::wide`], where the processor has it) or each has its
//! own 128-bit one, so the image does not depend on the processor.

use super::px::Px;
#[cfg(target_arch = "x86_64")]
use super::wide;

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
