//! HSV classification: each RGB pixel to the bits of the balls whose hue
//! window it falls in.

use image::RgbImage;

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2;

use super::{HueClassMap, PixelWindow};
#[cfg(doc)]
use crate::marker::HueWindow;
use crate::marker::MarkerModel;

/// Classifies RGB pixels by the hue windows of a marker's balls.
#[derive(Debug, Clone)]
pub struct HueClassifier {
    windows: Vec<Window>,
    /// The lowest value and saturation any window accepts: a pixel below
    /// either matches nothing and needs no hue (most background pixels).
    gate_value: f32,
    gate_saturation: f32,
}

/// A [`HueWindow`] in the single-precision, 0–255 terms of the classifier.
#[derive(Debug, Clone, Copy)]
struct Window {
    hue_deg: f32,
    tolerance_deg: f32,
    min_saturation: f32,
    min_value: f32,
}

impl HueClassifier {
    /// The classifier for a marker: bit `b` is ball `b`'s window.
    pub fn new(marker: &MarkerModel) -> Self {
        let windows: Vec<Window> = marker
            .balls()
            .iter()
            .map(|b| Window {
                hue_deg: b.hue.hue_deg as f32,
                tolerance_deg: b.hue.tolerance_deg as f32,
                min_saturation: b.hue.min_saturation as f32,
                min_value: b.hue.min_value as f32 * 255.0,
            })
            .collect();
        HueClassifier {
            gate_value: windows
                .iter()
                .map(|w| w.min_value)
                .fold(f32::INFINITY, f32::min),
            gate_saturation: windows
                .iter()
                .map(|w| w.min_saturation)
                .fold(f32::INFINITY, f32::min),
            windows,
        }
    }

    /// The class byte of one RGB colour: bit `b` set when the colour lies in
    /// ball `b`'s window ([`HueWindow::matches`] on [`rgb_to_hsv`]).
    #[inline]
    pub fn classify_rgb(&self, r: u8, g: u8, b: u8) -> u8 {
        self.classify_levels([r, g, b].map(f32::from))
    }

    /// [`HueClassifier::classify_rgb`] of a colour in 0–255 levels that
    /// need not be whole (a box's mean, a stretched colour).
    #[inline]
    pub(super) fn classify_levels(&self, [rf, gf, bf]: [f32; 3]) -> u8 {
        let max = rf.max(gf).max(bf);
        let delta = max - rf.min(gf).min(bf);
        if max < self.gate_value || delta <= 0.0 || delta < self.gate_saturation * max {
            return 0;
        }
        let saturation = delta / max;
        let hue = hue_deg([rf, gf, bf], max, delta);
        let mut classes = 0u8;
        for (bit, w) in self.windows.iter().enumerate() {
            let matched = within(hue, w.hue_deg, w.tolerance_deg)
                && saturation >= w.min_saturation
                && max >= w.min_value;
            classes |= (matched as u8) << bit;
        }
        classes
    }

    /// Classifies a whole image into `out` (which must have its size).
    pub fn classify(&self, image: &RgbImage, out: &mut HueClassMap) {
        debug_assert_eq!((image.width(), image.height()), (out.width, out.height));
        for (dst, px) in out.data.iter_mut().zip(image.as_raw().chunks_exact(3)) {
            *dst = self.classify_rgb(px[0], px[1], px[2]);
        }
    }

    /// Classifies the pixels of `image` inside `window` into `out` (which
    /// must have the image's size); every pixel outside is no ball's.
    pub fn classify_within(&self, image: &RgbImage, out: &mut HueClassMap, window: &PixelWindow) {
        debug_assert_eq!((image.width(), image.height()), (out.width, out.height));
        let w = image.width() as usize;
        let xs = window.columns.start as usize..(window.columns.end as usize).min(w);
        out.data.fill(0);
        for y in window.rows.start as usize..(window.rows.end as usize).min(image.height() as usize)
        {
            let row = y * w + xs.start..y * w + xs.end;
            let src = &image.as_raw()[row.start * 3..row.end * 3];
            for (dst, px) in out.data[row].iter_mut().zip(src.chunks_exact(3)) {
                *dst = self.classify_rgb(px[0], px[1], px[2]);
            }
        }
    }
}

/// The hue in degrees, [0, 360), of a colour whose largest channel is `max`
/// and whose largest minus smallest is `delta` (> 0), in single precision:
/// the classifiers' hue.
#[inline]
pub(super) fn hue_deg([r, g, b]: [f32; 3], max: f32, delta: f32) -> f32 {
    let sector = if max == r {
        (g - b) / delta
    } else if max == g {
        (b - r) / delta + 2.0
    } else {
        (r - g) / delta + 4.0
    };
    let hue = 60.0 * sector;
    if hue < 0.0 { hue + 360.0 } else { hue }
}

/// Whether `hue` lies within `tolerance` degrees of `centre` around the
/// circle (red wraps at 0°/360°).
#[inline]
pub(super) fn within(hue: f32, centre: f32, tolerance: f32) -> bool {
    let d = (hue - centre).abs();
    d.min(360.0 - d) <= tolerance
}

/// HSV of an 8-bit RGB colour: hue in degrees [0, 360) (0 for greys),
/// saturation and value in [0, 1].
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> (f64, f64, f64) {
    let (r, g, b) = (r as f64, g as f64, b as f64);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    if max <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let s = delta / max;
    let v = max / 255.0;
    if delta <= 0.0 {
        return (0.0, s, v);
    }
    let h = if max == r {
        60.0 * ((g - b) / delta)
    } else if max == g {
        60.0 * ((b - r) / delta + 2.0)
    } else {
        60.0 * ((r - g) / delta + 4.0)
    };
    (h.rem_euclid(360.0), s, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_of_primaries_and_greys() {
        assert_eq!(rgb_to_hsv(255, 0, 0), (0.0, 1.0, 1.0));
        let (h, s, _) = rgb_to_hsv(0, 255, 0);
        assert_eq!((h, s), (120.0, 1.0));
        assert_eq!(rgb_to_hsv(0, 0, 255).0, 240.0);
        assert_eq!(rgb_to_hsv(255, 0, 51).0.round(), 348.0);
        assert_eq!(rgb_to_hsv(128, 128, 128).1, 0.0);
    }

    #[test]
    fn the_fast_classifier_agrees_with_hsv_and_the_windows() {
        let marker = MarkerModel::default();
        let c = HueClassifier::new(&marker);
        let mut disagreements = 0;
        for r in (0..=255u32).step_by(5) {
            for g in (0..=255u32).step_by(5) {
                for b in (0..=255u32).step_by(5) {
                    let (r, g, b) = (r as u8, g as u8, b as u8);
                    let (h, s, v) = rgb_to_hsv(r, g, b);
                    let want = marker
                        .balls()
                        .iter()
                        .enumerate()
                        .fold(0u8, |acc, (i, ball)| {
                            acc | ((ball.hue.matches(h, s, v) as u8) << i)
                        });
                    disagreements += (c.classify_rgb(r, g, b) != want) as u32;
                }
            }
        }
        // Single against double precision may differ exactly on a window's edge.
        assert!(
            disagreements <= 3,
            "{disagreements} colours classified differently"
        );
    }

    #[test]
    fn classifier_sets_one_bit_per_ball() {
        let c = HueClassifier::new(&MarkerModel::default());
        assert_eq!(c.classify_rgb(200, 20, 30), 0b001);
        assert_eq!(c.classify_rgb(20, 180, 40), 0b010);
        assert_eq!(c.classify_rgb(30, 40, 200), 0b100);
        assert_eq!(c.classify_rgb(120, 120, 125), 0, "grey panel");
        assert_eq!(c.classify_rgb(8, 2, 2), 0, "too dark to have a hue");
    }
}
