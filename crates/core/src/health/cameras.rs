//! Faults of the cameras themselves, seen in their images: a camera that
//! delivers the same image again (frozen: a stuck driver or a repeated
//! buffer) or one with no picture at all (black: a cap, a dead sensor;
//! saturated: a blinded one).
//!
//! Eq. (1) does not see these: with one image gone it keeps the other
//! camera's half of the samples and can still count as a detection, and a
//! frozen pair scores as well as it did. A stereo pose needs both cameras
//! and new images, so a frame with a camera fault is no detection for the
//! pose's [`Health`](super::Health).

use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::camera::Side;

/// What is wrong with one camera's image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraFault {
    /// The same image as the camera's previous one, byte for byte (a live
    /// sensor's noise makes two real frames differ).
    Frozen,
    /// Almost every pixel black.
    Black,
    /// Almost every pixel saturated.
    Saturated,
}

impl CameraFault {
    /// The fault's name as logs write it.
    pub fn name(self) -> &'static str {
        match self {
            CameraFault::Frozen => "frozen",
            CameraFault::Black => "black",
            CameraFault::Saturated => "saturated",
        }
    }
}

impl std::fmt::Display for CameraFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The faults of a stereo pair's two cameras (`None`: no fault seen).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraFaults {
    /// The left camera's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<CameraFault>,
    /// The right camera's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<CameraFault>,
}

impl CameraFaults {
    /// Whether neither camera has a fault.
    pub fn is_none(&self) -> bool {
        self.left.is_none() && self.right.is_none()
    }

    /// The fault of the camera on `side`.
    pub fn side(&self, side: Side) -> Option<CameraFault> {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }
}

/// The share of sampled pixels that must be black (or saturated) for the
/// image to be: a dark scene still has its lit parts, murky water is grey.
const DEAD_SHARE: f64 = 0.98;
/// A pixel whose brightest channel is at most this is black.
const BLACK_MAX: u8 = 12;
/// A pixel whose darkest channel is at least this is saturated.
const SATURATED_MIN: u8 = 243;
/// Every how many pixels the black/saturated test samples.
const SAMPLE_STRIDE: usize = 7;

/// Watches both cameras' images frame by frame for [`CameraFault`]s.
///
/// ```
/// use image::{Rgb, RgbImage};
/// use seadock_core::health::{CameraFault, CameraWatch};
/// let mut watch = CameraWatch::new();
/// let lit = RgbImage::from_fn(64, 48, |x, y| Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
/// let black = RgbImage::new(64, 48);
/// assert!(watch.check(&lit, &lit.clone()).is_none());
/// let faults = watch.check(&lit, &black);
/// assert_eq!((faults.left, faults.right), (Some(CameraFault::Frozen), Some(CameraFault::Black)));
/// ```
#[derive(Debug, Clone, Default)]
pub struct CameraWatch {
    /// Fingerprints of each camera's previous image.
    previous: [Option<u64>; 2],
}

impl CameraWatch {
    /// A watch that has seen no image.
    pub fn new() -> Self {
        Self::default()
    }

    /// The faults of the pair `left`, `right`, which follows the pair last
    /// checked.
    pub fn check(&mut self, left: &RgbImage, right: &RgbImage) -> CameraFaults {
        let mut fault = |k: usize, image: &RgbImage| {
            let print = fingerprint(image);
            let frozen = self.previous[k] == Some(print);
            self.previous[k] = Some(print);
            // A dead camera repeats its black image: say what it is.
            dead(image).or(frozen.then_some(CameraFault::Frozen))
        };
        CameraFaults {
            left: fault(0, left),
            right: fault(1, right),
        }
    }
}

/// A 64-bit fingerprint of every byte of `image` and its size (FxHash's
/// multiply-rotate over 8-byte words, in four interleaved chains so that
/// the multiplications overlap: a few hundredths of a millisecond for a
/// 640 × 480 image).
fn fingerprint(image: &RgbImage) -> u64 {
    const K: u64 = 0x51_7c_c1_b7_27_22_0a_95;
    let mix = |h: u64, w: u64| (h.rotate_left(5) ^ w).wrapping_mul(K);
    let word = |b: &[u8]| u64::from_le_bytes(b.try_into().expect("8 bytes"));
    let bytes = image.as_raw();
    let size = mix(u64::from(image.width()), u64::from(image.height()));
    let mut chains = [size, size ^ 1, size ^ 2, size ^ 3];
    let mut blocks = bytes.chunks_exact(32);
    for block in &mut blocks {
        for (h, w) in chains.iter_mut().zip(block.chunks_exact(8)) {
            *h = mix(*h, word(w));
        }
    }
    let mut tail = [0u8; 32];
    tail[..blocks.remainder().len()].copy_from_slice(blocks.remainder());
    for (h, w) in chains.iter_mut().zip(tail.chunks_exact(8)) {
        *h = mix(*h, word(w));
    }
    chains.into_iter().fold(0, mix)
}

/// Whether `image` is black or saturated almost everywhere.
fn dead(image: &RgbImage) -> Option<CameraFault> {
    let (mut black, mut saturated, mut n) = (0usize, 0usize, 0usize);
    for p in image.as_raw().chunks_exact(3).step_by(SAMPLE_STRIDE) {
        n += 1;
        black += usize::from(p.iter().all(|&c| c <= BLACK_MAX));
        saturated += usize::from(p.iter().all(|&c| c >= SATURATED_MIN));
    }
    let share = |k: usize| k as f64 >= DEAD_SHARE * n.max(1) as f64;
    if n == 0 {
        None
    } else if share(black) {
        Some(CameraFault::Black)
    } else if share(saturated) {
        Some(CameraFault::Saturated)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn dim_murky_and_half_dark_images_are_not_dead() {
        let murky = RgbImage::from_pixel(80, 60, Rgb([60, 80, 70]));
        let night = RgbImage::from_fn(80, 60, |x, _| {
            if x < 70 {
                Rgb([0, 0, 0])
            } else {
                Rgb([200, 200, 180])
            }
        });
        let glare = RgbImage::from_fn(80, 60, |x, _| {
            if x < 76 {
                Rgb([255, 255, 255])
            } else {
                Rgb([20, 40, 30])
            }
        });
        for image in [&murky, &night, &glare] {
            assert_eq!(dead(image), None);
        }
        assert_eq!(dead(&RgbImage::new(80, 60)), Some(CameraFault::Black));
    }

    #[test]
    fn one_changed_pixel_is_a_new_image() {
        let mut watch = CameraWatch::new();
        let a = RgbImage::from_fn(31, 17, |x, y| Rgb([x as u8, y as u8, 7]));
        let mut b = a.clone();
        b.put_pixel(30, 16, Rgb([30, 16, 8]));
        assert!(watch.check(&a, &b).is_none());
        let faults = watch.check(&b, &b);
        assert_eq!(
            (faults.left, faults.right),
            (None, Some(CameraFault::Frozen))
        );
        assert_eq!(faults.side(Side::Right), Some(CameraFault::Frozen));
    }
}
