//! Undistortion tables: for each pixel of a camera's ideal pinhole image, the
//! raw pixel it comes from, so that a distorted camera's class map is
//! resampled once per frame and the fitness projects with a plain pinhole.

use super::HueClassMap;
use crate::camera::{Camera, Pixel};

/// For each pixel of a camera's ideal (undistorted) image, the raw-image pixel
/// it comes from, or `u32::MAX` where it falls outside the raw image.
#[derive(Debug, Clone)]
pub(super) struct UndistortMap {
    source: Vec<u32>,
}

impl UndistortMap {
    pub(super) fn new(camera: &Camera) -> Self {
        let k = camera.intrinsics();
        let (w, h) = (camera.width(), camera.height());
        let mut source = Vec::with_capacity(w as usize * h as usize);
        for v in 0..h {
            for u in 0..w {
                let (x, y) = k.to_normalized(Pixel {
                    u: u as f64,
                    v: v as f64,
                });
                let (xd, yd) = camera.distortion().distort(x, y);
                let raw = k.to_pixel(xd, yd);
                source.push(if camera.contains(raw) {
                    let (ru, rv) = ((raw.u + 0.5).floor() as u32, (raw.v + 0.5).floor() as u32);
                    rv * w + ru
                } else {
                    u32::MAX
                });
            }
        }
        UndistortMap { source }
    }

    pub(super) fn apply(&self, raw: &HueClassMap, out: &mut HueClassMap) {
        for (dst, &src) in out.data.iter_mut().zip(&self.source) {
            *dst = if src == u32::MAX {
                0
            } else {
                raw.data[src as usize]
            };
        }
    }
}
