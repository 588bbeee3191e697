//! Tracking windows: the part of an image where the marker can be in this
//! frame, given where it was in the last.
//!
//! Between two 33 ms frames the marker moves a few pixels; classifying the
//! whole image to find it again spends most of the work on water and panel
//! far from it. A [`PixelWindow`] round the balls' images at the last pose,
//! widened by a margin of a few ball radii, holds every pixel the search
//! near that pose reads (the fitness's outer samples lie 1.5 radii from a
//! ball's centre) and the frame-to-frame motion of a vehicle in waves.

use std::ops::Range;

use crate::camera::Camera;
use crate::geometry::{Optical, Point};

/// A rectangle of an image's pixels: columns `columns`, rows `rows`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PixelWindow {
    /// The columns inside, pixels.
    pub columns: Range<u32>,
    /// The rows inside, pixels.
    pub rows: Range<u32>,
}

impl PixelWindow {
    /// The whole of a `width` × `height` image.
    pub fn full(width: u32, height: u32) -> Self {
        PixelWindow {
            columns: 0..width,
            rows: 0..height,
        }
    }

    /// The window round balls of radius `radius_mm` centred at `centres` (in
    /// `camera`'s optical frame) as `camera` images them, widened on every
    /// side by `margin_radii` times the largest ball's image radius and
    /// `margin_px`, and cut to the image; `None` when a ball is behind the
    /// camera or no ball's image overlaps the image.
    ///
    /// ```
    /// use seadock_core::camera::Camera;
    /// use seadock_core::geometry::{Optical, Point};
    /// use seadock_core::vision::PixelWindow;
    /// let camera = Camera::paper(); // 640 × 480, f = 600 px
    /// let centre = Point::<Optical>::new(0.0, 0.0, 600.0);
    /// let w = PixelWindow::around(&camera, &[centre], 20.0, 2.0, 10.0).unwrap();
    /// // The ball's image radius is 20 px: 20 + 2 × 20 + 10 = 70 px each way
    /// // of the principal point (319.5, 239.5), to whole pixels.
    /// assert_eq!((w.columns, w.rows), (249..391, 169..311));
    /// ```
    pub fn around(
        camera: &Camera,
        centres: &[Point<Optical>],
        radius_mm: f64,
        margin_radii: f64,
        margin_px: f64,
    ) -> Option<Self> {
        let k = camera.intrinsics();
        let f = k.fx.max(k.fy);
        let mut extent = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut largest = 0.0f64;
        for c in centres {
            let px = camera.project(c)?;
            let r = f * radius_mm / c.mm().z;
            if !(px.u.is_finite() && px.v.is_finite() && r.is_finite()) {
                return None;
            }
            largest = largest.max(r);
            extent = [
                extent[0].min(px.u - r),
                extent[1].max(px.u + r),
                extent[2].min(px.v - r),
                extent[3].max(px.v + r),
            ];
        }
        let grow = margin_radii * largest + margin_px;
        let cut = |lo: f64, hi: f64, size: u32| {
            let lo = (lo - grow).floor().max(0.0);
            let hi = (hi + grow).ceil().min(size as f64 - 1.0);
            (lo <= hi).then(|| lo as u32..hi as u32 + 1)
        };
        Some(PixelWindow {
            columns: cut(extent[0], extent[1], camera.width())?,
            rows: cut(extent[2], extent[3], camera.height())?,
        })
    }

    /// Its share of a `width` × `height` image's pixels.
    pub fn share_of(&self, width: u32, height: u32) -> f64 {
        (self.columns.len() * self.rows.len()) as f64 / (width as f64 * height as f64)
    }
}
