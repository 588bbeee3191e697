//! [`Px`]: a pixel's three channels and a fourth, unused lane, in one SSE
//! register on x86-64 (part of its baseline), so that the blur's passes do
//! the three channels' arithmetic in one instruction. Each lane gets
//! exactly the `f32` operation a channel alone would (IEEE 754 packed
//! arithmetic rounds each lane as the scalar one does; no fused
//! multiply-add), so a channel's numbers do not depend on its neighbours.

use std::ops::{Add, Mul, Sub};

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{__m128, _mm_add_ps, _mm_mul_ps, _mm_set1_ps, _mm_setr_ps, _mm_sub_ps};

/// Four `f32` lanes: red, green, blue and an unused one.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(super) struct Px(__m128);

// The AVX passes (`wide.rs`) read and write two `Px` as one 32-byte register.
#[cfg(target_arch = "x86_64")]
const _: () = assert!(std::mem::size_of::<Px>() == 16);

/// Four `f32` lanes: red, green, blue and an unused one.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy)]
pub(super) struct Px([f32; 4]);

impl Px {
    /// The lanes `v`.
    #[inline(always)]
    pub(super) fn new(v: [f32; 4]) -> Px {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE is part of every x86-64 CPU.
            Px(unsafe { _mm_setr_ps(v[0], v[1], v[2], v[3]) })
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Px(v)
        }
    }

    /// `v` in every lane.
    #[inline(always)]
    pub(super) fn splat(v: f32) -> Px {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE is part of every x86-64 CPU.
            Px(unsafe { _mm_set1_ps(v) })
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Px([v; 4])
        }
    }

    /// A pixel's channels, the fourth lane 0.
    #[inline(always)]
    pub(super) fn rgb(rgb: [f32; 3]) -> Px {
        Px::new([rgb[0], rgb[1], rgb[2], 0.0])
    }

    /// Pixel `i` of `plane` as [`Px`], the fourth lane 0: on x86-64 by one
    /// 16-byte load (its three and the next pixel's first) and a mask, but
    /// for the last pixel.
    #[inline(always)]
    pub(super) fn rgb_at(plane: &[[f32; 3]], i: usize) -> Px {
        #[cfg(target_arch = "x86_64")]
        if i + 1 < plane.len() {
            use std::arch::x86_64::{_mm_and_ps, _mm_castsi128_ps, _mm_loadu_ps, _mm_setr_epi32};
            // SAFETY: SSE is part of every x86-64 CPU; the 16 bytes from
            // pixel `i` are its three `f32` and pixel `i + 1`'s first, both
            // in `plane`.
            return unsafe {
                let four = _mm_loadu_ps(plane.as_ptr().add(i).cast::<f32>());
                Px(_mm_and_ps(
                    four,
                    _mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0)),
                ))
            };
        }
        Px::rgb(plane[i])
    }

    /// A plane of pixels' channels as [`Px`], fourth lanes 0, each as
    /// [`Px::rgb_at`] reads it.
    pub(super) fn rgb_plane(plane: &[[f32; 3]]) -> impl Iterator<Item = Px> + '_ {
        (0..plane.len()).map(move |i| Px::rgb_at(plane, i))
    }

    /// The lanes.
    #[inline(always)]
    pub(super) fn lanes(self) -> [f32; 4] {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: `__m128` is four `f32`, any bits valid.
            unsafe { std::mem::transmute::<__m128, [f32; 4]>(self.0) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self.0
        }
    }

    /// Each lane's sum of `items` in order, as `f32`'s `Sum` adds them.
    pub(super) fn sum(items: impl Iterator<Item = Px> + Clone) -> Px {
        Px::new(std::array::from_fn(|c| {
            items.clone().map(|p| p.lanes()[c]).sum()
        }))
    }
}

impl Default for Px {
    fn default() -> Px {
        Px::splat(0.0)
    }
}

impl std::fmt::Debug for Px {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.lanes().fmt(f)
    }
}

/// A lane-wise operation: the packed instruction on x86-64, else per lane.
macro_rules! lane_wise {
    ($trait:ident, $method:ident, $packed:ident, $op:tt) => {
        impl $trait for Px {
            type Output = Px;
            #[inline(always)]
            fn $method(self, o: Px) -> Px {
                #[cfg(target_arch = "x86_64")]
                {
                    // SAFETY: SSE is part of every x86-64 CPU.
                    Px(unsafe { $packed(self.0, o.0) })
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    Px(std::array::from_fn(|c| self.0[c] $op o.0[c]))
                }
            }
        }
    };
}

lane_wise!(Add, add, _mm_add_ps, +);
lane_wise!(Sub, sub, _mm_sub_ps, -);
lane_wise!(Mul, mul, _mm_mul_ps, *);

impl Mul<Px> for f32 {
    type Output = Px;
    #[inline(always)]
    fn mul(self, o: Px) -> Px {
        Px::splat(self) * o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_lane_gets_the_scalar_operation() {
        let (a, b) = ([0.1f32, -3.7, 1e-30, 7.0e30], [0.3f32, 2.9, 3e-9, -1.5e9]);
        let (pa, pb) = (Px::new(a), Px::new(b));
        for c in 0..4 {
            assert_eq!((pa + pb).lanes()[c].to_bits(), (a[c] + b[c]).to_bits());
            assert_eq!((pa - pb).lanes()[c].to_bits(), (a[c] - b[c]).to_bits());
            assert_eq!((pa * pb).lanes()[c].to_bits(), (a[c] * b[c]).to_bits());
            assert_eq!((0.7 * pb).lanes()[c].to_bits(), (0.7 * b[c]).to_bits());
        }
        let items = [pa, pb, pa];
        let sum = Px::sum(items.iter().copied()).lanes();
        for c in 0..4 {
            assert_eq!(sum[c], [a[c], b[c], a[c]].iter().sum::<f32>());
        }
        assert_eq!(Px::rgb([1.0, 2.0, 3.0]).lanes(), [1.0, 2.0, 3.0, 0.0]);
        let plane = [[1.0, 2.0, 3.0], [4.0, -0.0, f32::NAN], [7.0, 8.0, 9.0]];
        for (i, p) in plane.iter().enumerate() {
            assert_eq!(
                Px::rgb_at(&plane, i).lanes().map(f32::to_bits),
                [p[0], p[1], p[2], 0.0].map(f32::to_bits)
            );
        }
        let lanes: Vec<[f32; 4]> = Px::rgb_plane(&plane).map(Px::lanes).collect();
        assert_eq!(lanes.len(), 3);
        for (l, p) in lanes.iter().zip(&plane) {
            assert_eq!(
                l.map(f32::to_bits),
                [p[0], p[1], p[2], 0.0].map(f32::to_bits)
            );
        }
    }
}
