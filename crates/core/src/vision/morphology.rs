//! Morphology on hue-class maps: the dilation that makes the coarse scales
//! of the coarse-to-fine acquisition.

use super::HueClassMap;

impl HueClassMap {
    /// The map dilated by a square of half-width `radius`: each pixel gets
    /// every class found within `radius` pixels along both axes. This is the
    /// coarse scale of [`crate::fitness::FitnessModel::evaluate_dilated`].
    ///
    /// ```
    /// use seadock_core::vision::HueClassMap;
    ///
    /// let mut data = vec![0u8; 7 * 5];
    /// data[2 * 7 + 3] = 0b010; // one pixel of ball 1 at (3, 2)
    /// let map = HueClassMap::from_data(7, 5, data).unwrap();
    /// let grown = map.dilated(1);
    /// assert_eq!(grown.count(1), 9); // the 3×3 square around it
    /// assert_eq!((grown.get(2, 1), grown.get(4, 3), grown.get(5, 2)), (0b010, 0b010, 0));
    /// ```
    pub fn dilated(&self, radius: u32) -> HueClassMap {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut out = self.clone();
        if radius > 0 && w > 0 && h > 0 {
            square_dilation(&mut out.data[..w * h], w, radius as usize);
        }
        out
    }
}

/// Dilates `pixels` (rows of `width` bytes) in place by a square of
/// half-width `r`: the OR over the window `[−r, r]` along each row, then
/// along each column, with nothing beyond the edges.
///
/// A window of `2r + 1` is the OR of two windows of the largest power of two
/// `p` that fits, and a window of `2m` the OR of two of `m`: so `log2 p`
/// doubling passes and one combining pass, each an OR of two shifted copies
/// of a line, and the column pass ORs whole rows at a time. Every pass is a
/// straight loop over contiguous bytes that the compiler vectorises.
fn square_dilation(pixels: &mut [u8], width: usize, r: usize) {
    // Each line is padded with r zeros on either side. The two buffers are
    // the thread's, kept between calls: a frame's three scales would
    // otherwise fault in a megabyte of fresh pages each.
    thread_local! {
        static SCRATCH: std::cell::RefCell<(Vec<u8>, Vec<u8>)> = const {
            std::cell::RefCell::new((Vec::new(), Vec::new()))
        };
    }
    SCRATCH.with_borrow_mut(|(a, b)| {
        let len = (width.max(pixels.len() / width) + 2 * r) * width;
        if a.len() < len {
            a.resize(len, 0);
            b.resize(len, 0);
        }
        dilate_with(pixels, width, r, a, b);
    });
}

/// [`square_dilation`] with its scratch buffers.
fn dilate_with(pixels: &mut [u8], width: usize, r: usize, a: &mut [u8], b: &mut [u8]) {
    let height = pixels.len() / width;
    let window = 2 * r + 1;
    let p = 1usize << window.ilog2();
    for row in pixels.chunks_exact_mut(width) {
        let n = width + 2 * r;
        let (line, other) = (&mut a[..n], &mut b[..n]);
        line.fill(0);
        line[r..r + width].copy_from_slice(row);
        let spread = doubling(line, other, p, 1);
        for (j, out) in row.iter_mut().enumerate() {
            *out = spread[j] | spread[j + window - p];
        }
    }
    // Columns: the same on rows as elements, `width` bytes each.
    let n = (height + 2 * r) * width;
    let (plane, other) = (&mut a[..n], &mut b[..n]);
    plane.fill(0);
    plane[r * width..(r + height) * width].copy_from_slice(pixels);
    let spread = doubling(plane, other, p, width);
    let shift = (window - p) * width;
    for (j, out) in pixels.iter_mut().enumerate() {
        *out = spread[j] | spread[j + shift];
    }
}

/// Turns `line` (elements of `stride` bytes) into the ORs over windows of `p`
/// elements starting at each element (zeros past the end), doubling the
/// window between `line` and `scratch`; returns the buffer holding the result.
fn doubling<'a>(line: &'a mut [u8], scratch: &'a mut [u8], p: usize, stride: usize) -> &'a [u8] {
    let (mut src, mut dst) = (line, scratch);
    let mut m = 1;
    while m < p {
        let shift = m * stride;
        let n = src.len();
        for ((d, &x), &y) in dst[..n - shift]
            .iter_mut()
            .zip(&src[..n - shift])
            .zip(&src[shift..])
        {
            *d = x | y;
        }
        dst[n - shift..].copy_from_slice(&src[n - shift..]);
        std::mem::swap(&mut src, &mut dst);
        m *= 2;
    }
    src
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::map::PADDING;

    #[test]
    fn dilation_matches_brute_force() {
        let (w, h) = (37u32, 23u32);
        let data: Vec<u8> = (0..w * h)
            .map(|i| {
                if (i * 7919) % 53 == 0 {
                    1 << (i % 3)
                } else {
                    0
                }
            })
            .collect();
        let map = HueClassMap::from_data(w, h, data).unwrap();
        for r in [0u32, 1, 2, 5, 30] {
            let d = map.dilated(r);
            for y in 0..h as i64 {
                for x in 0..w as i64 {
                    let mut want = 0u8;
                    for dy in -(r as i64)..=r as i64 {
                        for dx in -(r as i64)..=r as i64 {
                            want |= map.get(x + dx, y + dy);
                        }
                    }
                    assert_eq!(d.get(x, y), want, "r {r} at ({x}, {y})");
                }
            }
            assert_eq!(
                &d.padded_data()[(w * h) as usize..],
                &[0; PADDING],
                "padding stays zero"
            );
        }
    }
}
