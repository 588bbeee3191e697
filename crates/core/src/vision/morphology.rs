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
        if radius == 0 {
            return out;
        }
        let mut window = OrWindow::new(w.max(h), radius as usize);
        let pixels = &mut out.data[..w * h];
        for row in pixels.chunks_exact_mut(w) {
            window.apply(row);
        }
        let mut column = vec![0u8; h];
        for x in 0..w {
            for (y, c) in column.iter_mut().enumerate() {
                *c = pixels[y * w + x];
            }
            window.apply(&mut column);
            for (y, c) in column.iter().enumerate() {
                pixels[y * w + x] = *c;
            }
        }
        out
    }
}

/// A sliding-window OR of width `2r + 1` along a line, in constant time per
/// element (van Herk and Gil–Werman: prefix and suffix ORs within blocks of
/// the window's width).
struct OrWindow {
    r: usize,
    padded: Vec<u8>,
    prefix: Vec<u8>,
    suffix: Vec<u8>,
}

impl OrWindow {
    fn new(max_len: usize, r: usize) -> Self {
        let n = max_len + 4 * r + 1;
        OrWindow {
            r,
            padded: vec![0; n],
            prefix: vec![0; n],
            suffix: vec![0; n],
        }
    }

    fn apply(&mut self, line: &mut [u8]) {
        let (r, k) = (self.r, 2 * self.r + 1);
        // Pad by r zeros each side and round up to whole blocks of k.
        let m = (line.len() + 2 * r).div_ceil(k) * k;
        let p = &mut self.padded[..m];
        p.fill(0);
        p[r..r + line.len()].copy_from_slice(line);
        let (g, h) = (&mut self.prefix[..m], &mut self.suffix[..m]);
        for b in (0..m).step_by(k) {
            g[b] = p[b];
            for i in b + 1..b + k {
                g[i] = g[i - 1] | p[i];
            }
            h[b + k - 1] = p[b + k - 1];
            for i in (b..b + k - 1).rev() {
                h[i] = h[i + 1] | p[i];
            }
        }
        // The window [j, j + 2r] of the padded line straddles at most two
        // blocks: the suffix of one and the prefix of the next.
        for (j, out) in line.iter_mut().enumerate() {
            *out = h[j] | g[j + k - 1];
        }
    }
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
