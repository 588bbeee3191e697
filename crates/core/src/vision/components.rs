//! Connected components of one class of a hue-class map: the blobs that
//! seeding and the blob baseline start from.

use super::HueClassMap;

/// 8-connected labelling of a class map, with its scratch kept between
/// calls (of any map size): a pixel is marked with the stamp of the search
/// that visited it, so a new search needs no clearing.
#[derive(Debug, Clone, Default)]
pub struct Labeller {
    visited: Vec<u32>,
    stamp: u32,
    stack: Vec<u32>,
    pixels: Vec<u32>,
}

impl Labeller {
    /// Calls `each` with the pixel indices (row-major) of every 8-connected
    /// component of ball `bit` in `map` that has at least `min_area` pixels,
    /// components in the scan order of their first pixel.
    ///
    /// ```
    /// use seadock_core::vision::{HueClassMap, Labeller};
    /// let mut data = vec![0u8; 6 * 4];
    /// for i in [0, 1, 7, 4, 5, 11, 23] {
    ///     data[i] = 0b1;
    /// }
    /// let map = HueClassMap::from_data(6, 4, data).unwrap();
    /// let mut areas = Vec::new();
    /// Labeller::default().for_each(&map, 0, 2, |pixels| areas.push(pixels.len()));
    /// assert_eq!(areas, [3, 3], "two L-shapes; the lone pixel is too small");
    /// ```
    pub fn for_each(
        &mut self,
        map: &HueClassMap,
        bit: u32,
        min_area: usize,
        mut each: impl FnMut(&[u32]),
    ) {
        let (w, h) = (map.width() as usize, map.height() as usize);
        let data = map.data();
        // Marks of earlier searches are older stamps, whatever map they
        // were on: a smaller map (a tracking window) reuses the marks' head.
        if self.stamp == u32::MAX {
            self.visited.clear();
            self.stamp = 0;
        }
        if self.visited.len() < data.len() {
            self.visited.resize(data.len(), 0);
        }
        self.stamp += 1;
        let stamp = self.stamp;
        // Sixty-four pixels at a time (an OR that vectorises), or eight,
        // where none is of the class: most of a map.
        let mask = u64::from_ne_bytes([1u8 << bit; 8]);
        let mut next = 0;
        while next < data.len() {
            let start = next;
            next += 1;
            if start % 64 == 0
                && let Some(block) = data.get(start..start + 64)
                && block.iter().fold(0, |a, &c| a | c) >> bit & 1 == 0
            {
                next = start + 64;
                continue;
            }
            if start % 8 == 0
                && let Some(chunk) = data.get(start..start + 8)
                && u64::from_ne_bytes(chunk.try_into().expect("8 bytes")) & mask == 0
            {
                next = start + 8;
                continue;
            }
            if data[start] >> bit & 1 == 0 || self.visited[start] == stamp {
                continue;
            }
            self.visited[start] = stamp;
            self.stack.clear();
            self.stack.push(start as u32);
            self.pixels.clear();
            while let Some(i) = self.stack.pop() {
                self.pixels.push(i);
                let (x, y) = (i as usize % w, i as usize / w);
                for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        let j = ny * w + nx;
                        if data[j] >> bit & 1 == 1 && self.visited[j] != stamp {
                            self.visited[j] = stamp;
                            self.stack.push(j as u32);
                        }
                    }
                }
            }
            if self.pixels.len() >= min_area {
                each(&self.pixels);
            }
        }
    }
}
