//! Hue-class maps, one byte per pixel with a bit per ball, and the stereo
//! frame of both cameras' maps: what the fitness reads.

use crate::camera::{Side, StereoRig};

/// Zero bytes after a map's pixels.
pub(super) const PADDING: usize = 4;

/// One byte per pixel; bit `b` is set where the pixel matches ball `b`'s hue.
///
/// The bytes are followed by four zero bytes
/// so that the fitness can read four bytes at any pixel without a check.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HueClassMap {
    pub(super) width: u32,
    pub(super) height: u32,
    /// The pixels row by row, then [`PADDING`] zero bytes.
    pub(super) data: Vec<u8>,
}

impl HueClassMap {
    /// A map with no pixel matching any ball.
    pub fn new(width: u32, height: u32) -> Self {
        HueClassMap {
            width,
            height,
            data: vec![0; width as usize * height as usize + PADDING],
        }
    }

    /// A map from its bytes, row by row; `None` unless there are
    /// `width × height` of them.
    pub fn from_data(width: u32, height: u32, mut data: Vec<u8>) -> Option<Self> {
        (data.len() == width as usize * height as usize).then(|| {
            data.resize(data.len() + PADDING, 0);
            HueClassMap {
                width,
                height,
                data,
            }
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The classes row by row.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.data.len() - PADDING]
    }

    /// The bytes followed by at least four zero bytes: the sentinel at index
    /// `width · height` and the slack that a 4-byte gather at the last pixel reads.
    pub(crate) fn padded_data(&self) -> &[u8] {
        &self.data
    }

    /// The classes of pixel `(u, v)`; 0 outside the image.
    pub fn get(&self, u: i64, v: i64) -> u8 {
        if u < 0 || v < 0 || u >= self.width as i64 || v >= self.height as i64 {
            0
        } else {
            self.data[v as usize * self.width as usize + u as usize]
        }
    }

    /// How many pixels match ball `bit`.
    pub fn count(&self, bit: usize) -> usize {
        self.data().iter().filter(|&&c| c >> bit & 1 == 1).count()
    }

    /// The largest share of the image that any one class covers, in [0, 1].
    pub fn largest_class_share(&self) -> f64 {
        // A histogram of the class bytes: one increment per pixel, into four
        // interleaved histograms, since most pixels share one byte (0) and
        // each increment would otherwise wait on the one before.
        let mut four = [[0usize; 256]; 4];
        let mut chunks = self.data().chunks_exact(4);
        for c in &mut chunks {
            for (h, &c) in four.iter_mut().zip(c) {
                h[c as usize] += 1;
            }
        }
        for &c in chunks.remainder() {
            four[0][c as usize] += 1;
        }
        let bytes: [usize; 256] = std::array::from_fn(|c| four.iter().map(|h| h[c]).sum());
        let mut counts = [0usize; 8];
        for (c, &n) in bytes.iter().enumerate() {
            for (bit, count) in counts.iter_mut().enumerate() {
                *count += n * (c >> bit & 1);
            }
        }
        let pixels = (self.width as usize * self.height as usize).max(1);
        counts.into_iter().max().unwrap_or(0) as f64 / pixels as f64
    }
}

/// Both cameras' hue-class maps of one stereo frame, in ideal pinhole geometry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StereoFrame {
    /// The left camera's map.
    pub left: HueClassMap,
    /// The right camera's map.
    pub right: HueClassMap,
}

impl StereoFrame {
    /// Empty maps sized for a rig.
    pub fn for_rig(rig: &StereoRig) -> Self {
        let map = |s| HueClassMap::new(rig.camera(s).width(), rig.camera(s).height());
        StereoFrame {
            left: map(Side::Left),
            right: map(Side::Right),
        }
    }

    /// Both maps dilated by `radius` (see [`HueClassMap::dilated`]).
    pub fn dilated(&self, radius: u32) -> StereoFrame {
        StereoFrame {
            left: self.left.dilated(radius),
            right: self.right.dilated(radius),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_class_share_counts_every_pixel_of_an_odd_sized_map() {
        // 7 × 3 = 21 pixels, not a multiple of four: the last one counts.
        let mut data = vec![0u8; 21];
        data[..9].fill(0b010);
        data[20] = 0b011;
        let map = HueClassMap::from_data(7, 3, data).expect("21 pixels");
        assert_eq!(map.largest_class_share(), 10.0 / 21.0);
        data = vec![0b100; 21];
        let map = HueClassMap::from_data(7, 3, data).expect("21 pixels");
        assert_eq!(map.largest_class_share(), 1.0);
    }
}
