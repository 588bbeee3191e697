//! Classification relative to the water: each pixel's colour divided, channel
//! by channel, by the local background's, before its hue is read.
//!
//! Fixed hue windows assume clear water. Through turbid or coloured water a
//! ball's light is attenuated per channel and veiled by the water's own
//! light, so its hue drifts toward the water's and its saturation falls (a
//! red ball in coastal water keeps a saturation of about 0.1). What survives
//! is its contrast to what surrounds it: the red ball is *redder than the
//! water around it*, the blue ball bluer. Dividing by the local background
//! (a white balance to the water's colour) turns that contrast back into a
//! hue and a saturation, and the marker's hue windows apply again: the
//! water, and a grey panel under any light, become grey.
//!
//! The background is the per-channel median of coarse cells (a quarter of
//! the image's longer side), large enough that a ball at the closest range
//! fills a small part of one, interpolated bilinearly between cell centres;
//! at the edge between two surfaces (the panel and the open water) a pixel
//! near one cell's colour takes that cell's instead (see `Background`).
//! A pixel then matches ball `b` when its corrected colour lies in `b`'s hue
//! window, when it differs from the background by more than sensor noise,
//! and when its corrected saturation stands out from the frame's: above
//! [`NOISE_FACTOR`] times the median corrected saturation of the frame
//! (mostly background, so a measure of its noise), and at least
//! [`MIN_RELATIVE_SATURATION`], but never asking more than `b`'s own
//! minimum saturation. Through murky water a ball keeps a corrected
//! saturation of 0.2–0.3 where the clear-water windows ask 0.35.
//!
//! Dividing by a background that is not the water's colour but a coloured
//! surface's (a yellow panel) makes what is merely darker than it look like
//! its complement: the black hole in a yellow panel turns blue. A pixel that
//! is dark and grey in its own colour ([`DARK_VALUE`], [`DARK_SATURATION`])
//! therefore counts as no colour at all.
//!
//! The same division bends a ball's hue on a coloured panel: green paint
//! divided by a yellow panel reads cyan, red reads magenta, and both fall
//! out of their windows where clear water leaves their own colours intact.
//! So a pixel also takes the classes of the marker's own hue windows (the
//! clear-water prior, at their full saturation) read on its own colour,
//! where it differs from its background by more than noise
//! ([`MIN_DIFFERENCE_LEVELS`]) and its own hue lies [`HUE_APART_DEG`] or
//! more from the background's: the panel's stains and the water's own
//! gradients share their background's hue and stay out. Through murky water
//! own colours fall below the windows' saturation and only the relative
//! colour speaks. In cluttered clear to coastal scenes (`seadock
//! robustness`) this found the marker in 207 of 210 frames against 200, and
//! made one marker-absent scene of a yellow panel, green growth and a grey
//! pole a false detection in four waters.
//!
//! Through turbid water a ball's contrast is a few times the sensor noise:
//! where a pixel's box is flat ([`super::flat`]), the box's mean is
//! classified instead of the pixel, at thresholds scaled to its lower
//! noise, and the halo that forward scatter spreads round a blurred ball is
//! trimmed back to its half-contrast edge. (A veto by the pixel's own hue was
//! measured too and dropped: through harbour water the blue ball's own hue
//! lies 80° from blue, and a window wide enough for that vetoes nothing the
//! relative colour gets wrong.)
//!
//! Through water so turbid that the whole frame spans a few tens of levels,
//! a ball's corrected saturation falls under [`MIN_FLAT_SATURATION`] too,
//! the floor that keeps a panel's stains out in clear water. The stains
//! lose their colour through the same water, so
//! [`BackgroundClassifier::faint`] scales that floor by the frame's
//! contrast, and fills the holes of its blobs (a near ball's centre may
//! show no more than the water before it, its rim more). Where the frame's
//! contrast is under half a clear frame's it also completes each blob with
//! its ball's shaded side, darker than the veiling light and too faintly
//! coloured for any floor ([`complete_shaded`]). And where a flat box's
//! mean differs from its background by twice the box's noise, it also
//! takes the marker's own hue windows read on its colour *stretched to the
//! frame's range* ([`FrameStretch`]): the water's transmission and veiling
//! light are nearly one affine map per channel over a frame, and undoing
//! it gives the paint back its clear-water hue where the ratio to a
//! coloured panel bends it (green on yellow reads cyan). Over `seadock
//! robustness` this found the marker in 87 % of the cluttered 10 FTU
//! frames against 77 %, 97 % against 93 % in 9C and 90 % against 83 % at
//! 5 FTU, without a false detection; on nine turbid sets of the second
//! renderer (108 pairs, README) 96 against 93, at a median worst-ball
//! error of 4.5 mm against 5.4 mm. Read on the usual maps too it found
//! more of our own cluttered frames but lost three of the second
//! renderer's turbid pairs (partial maps detected before the faint ones
//! were searched), so only the faint maps read it.
//! The estimator
//! reads these maps only in a veiled frame where the usual ones showed no
//! marker ([`crate::estimator::EstimatorConfig::faint_retry`]).
//!
//! The per-pixel work (the background at surfaces' edges, both passes) runs
//! eight pixels at a time with AVX2 where the CPU has it (`avx2.rs`, with
//! the same `f32` operations in the same order), the pixel-by-pixel code
//! here being the fallback and the reference: the same class maps either way.

use std::ops::Range;

use image::RgbImage;

use super::classify::{hue_deg, within};
use super::flat::{FlatMeans, box_side, noise_levels};
use super::{HueClassMap, Labeller, PixelWindow};
use crate::marker::MarkerModel;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// The smallest difference from the background, in 8-bit levels of the
/// channel that differs most, that is not sensor noise.
const MIN_DIFFERENCE_LEVELS: f32 = 8.0;
/// Added to both colours before dividing, in 8-bit levels, so that dark
/// pixels (the hole, shadows) do not turn noise into hue.
const DARK_OFFSET_LEVELS: f32 = 6.0;
/// How far above the frame's median corrected saturation a ball's must lie.
pub const NOISE_FACTOR: f32 = 4.0;
/// The lowest corrected saturation that counts as a colour at all.
pub const MIN_RELATIVE_SATURATION: f32 = 0.12;
/// A pixel darker than this (HSV value) and nearly grey has no colour of
/// its own: a hole, a shadow. Divided by a coloured background it would
/// take the background's complement.
const DARK_VALUE: f32 = 0.2;
/// The saturation below which a dark pixel counts as grey.
const DARK_SATURATION: f32 = 0.15;
/// How far a pixel's own hue must lie from its background's for the
/// marker's own hue windows to read it.
const HUE_APART_DEG: f32 = 25.0;
/// [`MIN_DIFFERENCE_LEVELS`] in every channel: the test of a single pixel.
const PIXEL: [f32; 3] = [MIN_DIFFERENCE_LEVELS; 3];
/// How many standard deviations of a flat box's mean its difference from
/// the background must reach in some channel.
const FLAT_DIFFERENCE_SIGMAS: f32 = 4.0;
/// How many standard deviations of a flat box's corrected saturation (from
/// the sensor noise) a ball's must reach.
const FLAT_SATURATION_SIGMAS: f32 = 5.0;
/// The lowest corrected saturation of a flat box that counts as a colour:
/// below it, a panel's stain or the background's own gradient.
const MIN_FLAT_SATURATION: f32 = 0.07;
/// The least of [`BackgroundClassifier::faint_floor`]: about the flat
/// boxes' own noise floor through turbid water (0.011–0.015 at 2 levels of
/// noise), which the frame's noise sets anyway.
const FAINT_FLAT_SATURATION: f32 = 0.015;
/// The contrast (see [`BackgroundClassifier::faint_floor`]) at which
/// [`MIN_FLAT_SATURATION`] holds: a frame through clear water.
const FULL_CONTRAST_LEVELS: f32 = 100.0;
/// How many times a flat box's least difference from the background
/// (`FLAT_DIFFERENCE_SIGMAS` of its noise) its stretched colour must differ
/// by for the faint classifier to read it ([`FrameStretch`]): the stretch
/// magnifies the noise as much as the colour.
const STRETCHED_DIFFERENCE_SHARE: f32 = 2.0;
/// The share of a blurred blob's peak saturation at which its outline lies.
const HALO_SHARE: f32 = 0.5;
/// The frame contrast (see [`BackgroundClassifier::faint_floor`]) below
/// which the faint classifier completes shaded balls ([`complete_shaded`]):
/// half a clear frame's. Above it the water veils too little for a ball's
/// shaded side to lose its colour, and a panel's edges and stains of a
/// ball's hue lie closer to its blobs.
const SHADED_CONTRAST_LEVELS: f32 = 50.0;
/// How much longer a completed blob's bounding box may be than the blob's
/// own: room for the shaded half of a ball whose lit half is the blob, none
/// for the halo round a ball seen whole.
const SHADED_EXTENT: f32 = 1.25;

/// Classifies pixels by their colour relative to the local background.
///
/// ```
/// use image::{Rgb, RgbImage};
/// use seadock_core::marker::MarkerModel;
/// use seadock_core::vision::{BackgroundClassifier, HueClassMap, HueClassifier};
///
/// // Green-brown harbour water, and a red ball seen through it: its pixels
/// // are only a little redder than the water.
/// let mut image = RgbImage::from_pixel(160, 120, Rgb([70, 110, 80]));
/// for y in 50..70 {
///     for x in 70..90 {
///         image.put_pixel(x, y, Rgb([110, 105, 78]));
///     }
/// }
/// let marker = MarkerModel::default();
/// let mut fixed = HueClassMap::new(160, 120);
/// HueClassifier::new(&marker).classify(&image, &mut fixed);
/// assert_eq!(fixed.count(0), 0, "no red by the clear-water windows");
/// let mut relative = HueClassMap::new(160, 120);
/// BackgroundClassifier::new(&marker).classify(&image, &mut relative);
/// assert_eq!(relative.count(0), 400, "red against the water");
/// assert_eq!(relative.get(10, 10), 0, "the water itself is no ball");
/// ```
#[derive(Debug, Clone)]
pub struct BackgroundClassifier {
    windows: Vec<Window>,
    /// Per hue bin of a [`Relative`] (2° steps), the balls whose hue
    /// window holds it: the windows tested once, not at every pixel.
    hue_bits: [u8; 180],
    /// The marker's own hue windows, read on a pixel's own colour.
    absolute: super::HueClassifier,
    /// Whether this is [`BackgroundClassifier::faint`].
    faint: bool,
}

/// A ball's hue window in corrected-colour terms.
#[derive(Debug, Clone, Copy)]
struct Window {
    hue_deg: f32,
    tolerance_deg: f32,
    min_saturation: f32,
}

impl BackgroundClassifier {
    /// The classifier for a marker: bit `b` is ball `b`'s hue window, read
    /// on the colour relative to the background.
    pub fn new(marker: &MarkerModel) -> Self {
        let windows: Vec<Window> = marker
            .balls()
            .iter()
            .map(|b| Window {
                hue_deg: b.hue.hue_deg as f32,
                tolerance_deg: b.hue.tolerance_deg as f32,
                min_saturation: b.hue.min_saturation as f32,
            })
            .collect();
        let hue_bits = std::array::from_fn(|bin| {
            let hue = Relative::bin_hue(bin as u8);
            windows.iter().enumerate().fold(0, |bits, (bit, w)| {
                bits | ((within(hue, w.hue_deg, w.tolerance_deg) as u8) << bit)
            })
        });
        BackgroundClassifier {
            windows,
            hue_bits,
            absolute: super::HueClassifier::new(marker),
            faint: false,
        }
    }

    /// The classifier for a veiled frame in which [`BackgroundClassifier::new`]'s
    /// maps showed no marker: the lowest saturation of a flat box that
    /// counts as a colour falls with the frame's contrast
    /// ([`BackgroundClassifier::faint_floor`]), each blob's holes are
    /// filled, and in a frame of under half a clear frame's contrast each
    /// blob is completed with its ball's shaded side.
    pub fn faint(marker: &MarkerModel) -> Self {
        BackgroundClassifier {
            faint: true,
            ..Self::new(marker)
        }
    }

    /// The lowest corrected saturation of a flat box that the faint
    /// classifier counts as a colour in `image`, or `None` where that is
    /// [`BackgroundClassifier::new`]'s own (a frame of full contrast).
    ///
    /// A panel's stains and the water's gradients, which the usual floor
    /// keeps out, reach the camera through the same water as the balls:
    /// the veiling light that washes out a ball's colour washes out theirs
    /// as much. So the floor is scaled by the frame's contrast (the widest
    /// spread of a channel between its 2nd and 98th percentiles, 8-bit
    /// levels) over [`FULL_CONTRAST_LEVELS`], down to
    /// [`FAINT_FLAT_SATURATION`]. Over the project's own renders the spread
    /// is 84–131 levels in clear and Jerlov I water, 31–68 in 3C, 18–43 at
    /// 10 FTU, 12–23 at 20 FTU, and 5–13 through the second renderer's
    /// turbid water.
    pub fn faint_floor(image: &RgbImage) -> Option<f32> {
        faint_floor_at(contrast_levels(image))
    }

    /// Classifies a whole image into `out` (which must have its size).
    pub fn classify(&self, image: &RgbImage, out: &mut HueClassMap) {
        self.classify_within(
            image,
            out,
            &PixelWindow::full(image.width(), image.height()),
        );
    }

    /// Classifies the pixels of `image` inside `window` into `out` (which
    /// must have the image's size); every pixel outside is no ball's. The
    /// background and the noise are the whole image's; the frame's
    /// saturation statistics are the window's.
    pub fn classify_within(&self, image: &RgbImage, out: &mut HueClassMap, window: &PixelWindow) {
        self.classify_within_by(image, out, window, crate::cpu::has_avx2());
    }

    /// [`Self::classify_within`], its per-pixel work eight pixels at a time
    /// with AVX2 if `avx2` (set only where the CPU has it), else pixel by
    /// pixel (the reference): the same map either way.
    fn classify_within_by(
        &self,
        image: &RgbImage,
        out: &mut HueClassMap,
        window: &PixelWindow,
        avx2: bool,
    ) {
        debug_assert_eq!((image.width(), image.height()), (out.width, out.height));
        let (w, h) = (image.width() as usize, image.height() as usize);
        let xs = window.columns.start as usize..(window.columns.end as usize).min(w);
        let ys = window.rows.start as usize..(window.rows.end as usize).min(h);
        if xs.is_empty() || ys.is_empty() {
            out.data.fill(0);
            return;
        }
        let (ww, wh) = (xs.len(), ys.len());
        let FirstPassOut {
            corrected,
            flat_box,
            own_hue,
            stretched,
            histograms,
            flat_floor,
            shading,
        } = self.first_pass(image, xs.clone(), ys.clone(), avx2);
        let thresholds = |histogram: &[u32; 256], least: f32| -> [u8; 256] {
            let median = median_level(histogram) as f32 / 254.0;
            let floor = (NOISE_FACTOR * median).max(least);
            let minima: Vec<u8> = self
                .windows
                .iter()
                .map(|w| (floor.min(w.min_saturation) * 254.0).round() as u8)
                .collect();
            // Per saturation, the balls it is enough for; none at 255, no colour.
            std::array::from_fn(|s| {
                minima.iter().enumerate().fold(0, |bits, (bit, &min)| {
                    bits | (((s as u8) >= min && s < 255) as u8) << bit
                })
            })
        };
        let minima = [
            thresholds(&histograms[0], MIN_RELATIVE_SATURATION),
            thresholds(&histograms[1], flat_floor),
        ];
        // Second pass: the hue windows, on the box's mean where the box is
        // flat (what the pixel alone shows there is the noise), else on the
        // pixel's own colour; a class the pixel alone would not have had is
        // marked as added, for the halo trimming.
        let mut added = vec![false; ww * wh];
        let mut classes = HueClassMap::new(ww as u32, wh as u32);
        let second = SecondPass {
            classifier: self,
            minima: &minima,
            least: minima.map(|m| m.iter().position(|&b| b != 0).unwrap_or(255) as u8),
            corrected: &corrected,
            flat_box: &flat_box,
            own_hue: &own_hue,
            stretched: &stretched,
        };
        #[cfg(target_arch = "x86_64")]
        let done = if avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2.
            unsafe { avx2::second_pass(&second, &mut classes.data, &mut added) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        for (i, (d, add)) in classes.data[..ww * wh]
            .iter_mut()
            .zip(&mut added)
            .enumerate()
            .skip(done)
        {
            (*d, *add) = second.pixel(i);
        }
        // Outside the window every pixel is 0, so no blob reaches past it:
        // the window's map alone holds every blob whole.
        trim_halos(&mut classes, &corrected, &added, self.windows.len());
        if let Some(shading) = &shading {
            // A class's hue at any saturation the first pass read a hue at.
            let hue_of = |i: usize, bit: usize| {
                let c = settled(corrected[i]);
                c.saturation != 255 && self.hue_bits[c.hue2 as usize] & (1 << bit) != 0
            };
            complete_shaded(&mut classes, shading, hue_of, self.windows.len());
        }
        if self.faint {
            fill_holes(&mut classes, self.windows.len());
        }
        if ww * wh < w * h {
            out.data.fill(0);
        }
        for (y, row) in ys.zip(classes.data.chunks_exact(ww)) {
            out.data[y * w + xs.start..y * w + xs.end].copy_from_slice(row);
        }
    }

    /// The first pass over the pixels of `image` in columns `xs` and rows
    /// `ys` (both non-empty, inside the image): every pixel's own corrected
    /// colour and, where its box is flat, its box's; the frame's histograms
    /// of both saturations. Eight pixels at a time with AVX2 if `avx2` (set
    /// only where the CPU has it), else pixel by pixel: the same either way.
    fn first_pass(
        &self,
        image: &RgbImage,
        xs: Range<usize>,
        ys: Range<usize>,
        avx2: bool,
    ) -> FirstPassOut {
        let background = Background::of(image);
        let w = image.width() as usize;
        let pixels = image.as_raw();
        let noise = noise_levels(image);
        let side = box_side(image.width(), image.height());
        let mut flat = FlatMeans::new(image, side, noise, xs.clone(), avx2);
        // A box's mean is `side` times less noisy than a pixel: so much less
        // contrast and saturation stand out from the noise there.
        let flat_difference: [f32; 3] =
            std::array::from_fn(|k| (FLAT_DIFFERENCE_SIGMAS * noise[k] / side as f32).max(1.0));
        let darkest = background.darkest();
        let flat_floor = (0..3)
            .map(|k| noise[k] / side as f32 / (darkest[k] + DARK_OFFSET_LEVELS))
            .fold(0.0, f32::max)
            * FLAT_SATURATION_SIGMAS
            * std::f32::consts::SQRT_2;
        // The frame's contrast, read once: the faint floor and whether shaded
        // balls are completed both follow it.
        let histograms = self.faint.then(|| channel_histograms(image));
        let contrast = histograms.as_ref().map(spread_levels);
        let least_flat = contrast
            .and_then(faint_floor_at)
            .unwrap_or(MIN_FLAT_SATURATION);
        let flat_floor = flat_floor.max(least_flat);
        let shaded = contrast.is_some_and(|c| c < SHADED_CONTRAST_LEVELS);
        // No threshold below falls under these: a colour less saturated has
        // no class whatever the frame's statistics, and its hue is not read.
        let least = |floor: f32| {
            self.windows
                .iter()
                .map(|w| floor.min(w.min_saturation))
                .fold(f32::INFINITY, f32::min)
        };
        let pass = FirstPass {
            classifier: self,
            stretch: histograms.as_ref().map(FrameStretch::of),
            stretched_difference: flat_difference.map(|d| d * STRETCHED_DIFFERENCE_SHARE),
            flat_difference,
            pixel: Cutoff::new(least(MIN_RELATIVE_SATURATION)),
            boxed: Cutoff::new(least(flat_floor)),
        };
        // Scratch the window's size, indexed from its corner: a tracking
        // window is a small part of the image.
        let (ww, wh) = (xs.len(), ys.len());
        let mut corrected = vec![[Relative::NONE; 2]; ww * wh];
        let mut flat_box = vec![false; ww * wh];
        let mut own_hue = vec![0u8; ww * wh];
        // Only the faint classifier stretches: the usual one, every frame's,
        // neither fills nor reads this.
        let mut stretched = vec![0u8; if self.faint { ww * wh } else { 0 }];
        let mut histograms = [[0u32; 256]; 2];
        let mut shading = shaded.then(|| Shading {
            contrast: vec![0.0; ww * wh],
            darkness: vec![0.0; ww * wh],
        });
        let mut row_background = BackgroundRow::new(ww);
        let columns = background.columns(w);
        for y in ys.clone() {
            let own = &pixels[(y * w + xs.start) * 3..(y * w + xs.end) * 3];
            background.row(y, &columns[xs.clone()], own, &mut row_background, avx2);
            let means = flat.row(y);
            let local = (y - ys.start) * ww..(y - ys.start + 1) * ww;
            let row = Row {
                y,
                x0: xs.start,
                own,
                background: row_background.colours(),
                means: means.means.map(|m| &m[xs.clone()]),
                flat: &means.flat[xs.clone()],
            };
            let mut row_out = RowOut {
                corrected: &mut corrected[local.clone()],
                flat_box: &mut flat_box[local.clone()],
                own_hue: &mut own_hue[local.clone()],
                stretched: stretched.get_mut(local).unwrap_or_default(),
                histograms: &mut histograms,
            };
            pass.row(&row, &mut row_out, avx2);
            if let Some(shading) = &mut shading {
                shading.row(&row, (y - ys.start) * ww);
            }
        }
        FirstPassOut {
            corrected,
            flat_box,
            own_hue,
            stretched,
            histograms,
            flat_floor,
            shading,
        }
    }

    /// Whether a corrected colour lies in some ball's hue window at a
    /// saturation `cutoff` lets through.
    #[inline]
    fn could_match(&self, c: Relative, cutoff: Cutoff) -> bool {
        c.saturation != 255
            && f32::from(c.saturation) >= cutoff.0
            && self.hue_bits[c.hue2 as usize] != 0
    }

    /// The class bits of a corrected colour, `enough` being per saturation
    /// the balls whose minimum it reaches (none at 255, no colour).
    #[inline]
    fn bits(&self, c: Relative, enough: &[u8; 256]) -> u8 {
        self.hue_bits[c.hue2 as usize] & enough[c.saturation as usize]
    }
}

/// What the first pass finds, indexed from the window's corner.
struct FirstPassOut {
    /// Per pixel, its own corrected colour (where it counts) and its box's
    /// (where the box is flat).
    corrected: Vec<[Relative; 2]>,
    /// Whether each pixel's box is flat.
    flat_box: Vec<bool>,
    /// The marker's own windows' classes of each pixel's own colour.
    own_hue: Vec<u8>,
    /// The faint classifier's: the marker's own windows' classes of each
    /// flat box's stretched colour ([`FrameStretch`]); 0 elsewhere, and
    /// empty for the usual classifier.
    stretched: Vec<u8>,
    /// The frame's saturation histograms, of the own colours and of the
    /// flat boxes'.
    histograms: [[u32; 256]; 2],
    /// The lowest corrected saturation of a flat box that is a colour.
    flat_floor: f32,
    /// Each pixel's difference from the background, where the faint
    /// classifier completes shaded balls.
    shading: Option<Shading>,
}

/// Each pixel's difference from its background (its box's mean where the
/// box is flat, else its own colour), indexed from the window's corner, in
/// 8-bit levels: the largest in any channel either way (`contrast`), and by
/// how much it is darker in its darkest channel (`darkness`).
struct Shading {
    contrast: Vec<f32>,
    darkness: Vec<f32>,
}

impl Shading {
    /// Fills in `row`'s pixels, the first of which is pixel `start`.
    fn row(&mut self, row: &Row, start: usize) {
        for i in 0..row.flat.len() {
            let colour: [f32; 3] = match row.flat[i] {
                true => row.means.map(|m| m[i]),
                false => std::array::from_fn(|k| f32::from(row.own[3 * i + k])),
            };
            let below = std::array::from_fn::<f32, 3, _>(|k| row.background[k][i] - colour[k]);
            self.contrast[start + i] = below.iter().fold(0.0, |m, d| m.max(d.abs()));
            self.darkness[start + i] = below.iter().fold(0.0, |m, &d| m.max(d));
        }
    }
}

/// The first pass's thresholds, the same for every row of a frame.
struct FirstPass<'a> {
    classifier: &'a BackgroundClassifier,
    /// The faint classifier's frame stretch; `None` for the usual one.
    stretch: Option<FrameStretch>,
    /// The least difference from the background of a flat box's mean, per
    /// channel, 8-bit levels, for its stretched colour to be read.
    stretched_difference: [f32; 3],
    /// The least difference from the background of a flat box's mean, per
    /// channel, 8-bit levels.
    flat_difference: [f32; 3],
    /// Below these saturations a pixel's own and a box's hue are not read
    /// (and a box's mean matches no ball).
    pixel: Cutoff,
    boxed: Cutoff,
}

/// One row of the first pass's inputs, the window's columns of image row
/// `y`, indexed from the window's first column.
struct Row<'a> {
    y: usize,
    /// The image column of the window's first.
    x0: usize,
    /// The pixels' own colours, RGB.
    own: &'a [u8],
    /// Their background, channel by channel.
    background: [&'a [f32]; 3],
    /// Their boxes' means, channel by channel, where `flat`.
    means: [&'a [f32]; 3],
    flat: &'a [bool],
}

/// Where the first pass writes a [`Row`]'s results, indexed as it.
struct RowOut<'a> {
    corrected: &'a mut [[Relative; 2]],
    flat_box: &'a mut [bool],
    own_hue: &'a mut [u8],
    stretched: &'a mut [u8],
    /// The frame's saturation histograms, of the pixels' own corrected
    /// colours and of the flat boxes'.
    histograms: &'a mut [[u32; 256]; 2],
}

impl FirstPass<'_> {
    /// The first pass over one row: its whole 8-pixel blocks with AVX2 if
    /// `avx2` (set only where the CPU has it), the rest pixel by pixel.
    fn row(&self, row: &Row, out: &mut RowOut, avx2: bool) {
        out.flat_box[..row.flat.len()].copy_from_slice(row.flat);
        #[cfg(target_arch = "x86_64")]
        let done = if avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2.
            unsafe { avx2::first_pass(self, row, out) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = {
            let _ = avx2;
            0
        };
        for i in done..row.flat.len() {
            self.pixel(row, out, i);
        }
    }

    /// The first pass at pixel `i` of a row: the reference the AVX2 blocks
    /// reproduce.
    fn pixel(&self, row: &Row, out: &mut RowOut, i: usize) {
        let px = &row.own[3 * i..3 * i + 3];
        let c = [px[0], px[1], px[2]].map(f32::from);
        let bg = row.background.map(|b| b[i]);
        let classes = self.classifier.absolute.classify_rgb(px[0], px[1], px[2]);
        out.own_hue[i] = own_classes(classes, c, bg);
        let own = || Relative::of(c, bg, PIXEL, self.pixel);
        let d = &mut out.corrected[i];
        if !row.flat[i] {
            d[0] = own();
            out.histograms[0][d[0].histogram_bin()] += 1;
        } else {
            // In a flat box the pixel's own colour matters only where the
            // box's could be a ball's (for the halo trimming), and for the
            // frame's histogram, which one pixel in four fills as well as
            // all.
            let mean = row.means.map(|m| m[i]);
            if let Some(stretch) = &self.stretch {
                out.stretched[i] = self.stretched_classes(stretch, mean, bg);
            }
            d[1] = Relative::of(mean, bg, self.flat_difference, self.boxed);
            out.histograms[1][d[1].histogram_bin()] += 1;
            let sampled = (row.x0 + i).is_multiple_of(2) && row.y.is_multiple_of(2);
            if sampled || self.classifier.could_match(d[1], self.boxed) {
                d[0] = own();
            }
            if sampled {
                out.histograms[0][d[0].histogram_bin()] += 4;
            }
        }
    }

    /// The marker's own windows' classes of a flat box's `mean` in
    /// `stretch`, kept where it stands out from its background `bg` beyond
    /// the stretched noise, is no dark grey, and its stretched hue lies
    /// apart from the stretched background's (as [`own_classes`] keeps a
    /// pixel's own colour).
    #[inline]
    fn stretched_classes(&self, stretch: &FrameStretch, mean: [f32; 3], bg: [f32; 3]) -> u8 {
        let differs = (0..3).any(|k| (mean[k] - bg[k]).abs() >= self.stretched_difference[k]);
        if !differs || dark_grey(mean) {
            return 0;
        }
        let c = stretch.apply(mean);
        let classes = self.classifier.absolute.classify_levels(c);
        if classes != 0 && hue_apart(c, stretch.apply(bg)) {
            classes
        } else {
            0
        }
    }
}

/// The second pass's inputs: the first pass's results and the frame's
/// thresholds.
struct SecondPass<'a> {
    classifier: &'a BackgroundClassifier,
    /// Per saturation, the balls it is enough for: of a pixel's own colour,
    /// of a flat box's.
    minima: &'a [[u8; 256]; 2],
    /// The least saturation in each of `minima` that is enough for some
    /// ball (255, no colour, if none is).
    least: [u8; 2],
    corrected: &'a [[Relative; 2]],
    flat_box: &'a [bool],
    own_hue: &'a [u8],
    stretched: &'a [u8],
}

impl SecondPass<'_> {
    /// Pixel `i`'s classes, and whether its box's colour gave it one that
    /// its own would not have: the reference the AVX2 blocks reproduce.
    #[inline]
    fn pixel(&self, i: usize) -> (u8, bool) {
        let (c, absolute) = (self.corrected[i], self.own_hue[i]);
        let own = self.classifier.bits(c[0], &self.minima[0]) | absolute;
        if self.flat_box[i] {
            let stretched = self.stretched.get(i).copied().unwrap_or(0);
            let d = self.classifier.bits(c[1], &self.minima[1]) | absolute | stretched;
            (d, d & !own != 0)
        } else {
            (own, false)
        }
    }
}

/// The marker's own windows' `classes` of a pixel's own colour `c`, kept
/// where it stands out from its background `bg` in brightness and in hue.
#[inline]
fn own_classes(classes: u8, c: [f32; 3], bg: [f32; 3]) -> u8 {
    if classes == 0 {
        return 0;
    }
    let differs = (0..3).any(|k| (c[k] - bg[k]).abs() >= MIN_DIFFERENCE_LEVELS);
    if differs && hue_apart(c, bg) {
        classes
    } else {
        0
    }
}

/// A pixel's least noisy corrected colour: its box's where that has a
/// colour, else its own.
#[inline]
fn settled([own, flat]: [Relative; 2]) -> Relative {
    if flat.saturation != 255 { flat } else { own }
}

/// Cuts each blurred blob back to its outline. Forward scatter spreads a
/// ball's colour beyond its edge, fading outward, and a threshold at the
/// noise keeps all of that halo: a blob then ends where the halo sinks into
/// the noise, outside the ball. A blurred step is at its edge where it has
/// half its contrast, so within each blob the pixels that only their box's
/// mean classified (`added`) with less than [`HALO_SHARE`] of the blob's
/// peak saturation are dropped; what the pixels' own colours show stays as
/// it is. The peak is read on the boxes' means where the boxes are flat (a
/// single pixel's saturation there is mostly noise).
fn trim_halos(out: &mut HueClassMap, corrected: &[[Relative; 2]], added: &[bool], balls: usize) {
    // The labeller's marks are a word per pixel: kept per thread across
    // frames, not cleared again for every image.
    thread_local! {
        static LABELLER: std::cell::RefCell<Labeller> = std::cell::RefCell::default();
    }
    LABELLER
        .with(|labeller| trim_halos_with(&mut labeller.borrow_mut(), out, corrected, added, balls));
}

/// [`trim_halos`] with `labeller`'s scratch.
fn trim_halos_with(
    labeller: &mut Labeller,
    out: &mut HueClassMap,
    corrected: &[[Relative; 2]],
    added: &[bool],
    balls: usize,
) {
    let mut cut = Vec::new();
    // A pixel's saturation as classified: its own, or its box's if added.
    let saturation = |i: usize| corrected[i][added[i] as usize].saturation;
    // Its least noisy saturation: its box's where that has a colour.
    let least_noisy = |i: usize| settled(corrected[i]).saturation;
    for bit in 0..balls {
        cut.clear();
        labeller.for_each(out, bit as u32, 1, |pixels| {
            let peak = pixels
                .iter()
                .map(|&i| least_noisy(i as usize))
                .max()
                .unwrap_or(0);
            let least = (f32::from(peak) * HALO_SHARE) as u8;
            cut.extend(pixels.iter().copied().filter(|&i| {
                let i = i as usize;
                added[i] && saturation(i) < least
            }));
        });
        for &i in &cut {
            out.data[i as usize] &= !(1 << bit);
        }
    }
}

/// [`BackgroundClassifier::faint_floor`] of a frame of `contrast` levels.
fn faint_floor_at(contrast: f32) -> Option<f32> {
    let floor = MIN_FLAT_SATURATION * contrast / FULL_CONTRAST_LEVELS;
    (floor < MIN_FLAT_SATURATION).then(|| floor.max(FAINT_FLAT_SATURATION))
}

/// The widest spread of a channel of `image` between its 2nd and 98th
/// percentiles, 8-bit levels.
fn contrast_levels(image: &RgbImage) -> f32 {
    spread_levels(&channel_histograms(image))
}

/// The histogram of each channel of `image` over every fourth pixel of
/// every fourth row.
fn channel_histograms(image: &RgbImage) -> [[u32; 256]; 3] {
    let w = image.width() as usize;
    let mut histograms = [[0u32; 256]; 3];
    for row in image.as_raw().chunks_exact(w * 3).step_by(4) {
        for px in row.chunks_exact(3).step_by(4) {
            for k in 0..3 {
                histograms[k][px[k] as usize] += 1;
            }
        }
    }
    histograms
}

/// The share of a channel's histogram below [`FrameStretch`]'s black and
/// above its white, and the spread [`contrast_levels`] reads between them.
const SPREAD_TAIL: f64 = 0.02;

/// The widest spread of a channel between the [`SPREAD_TAIL`] percentiles
/// of its histogram, 8-bit levels.
fn spread_levels(histograms: &[[u32; 256]; 3]) -> f32 {
    histograms
        .iter()
        .map(|h| (level_at(h, 1.0 - SPREAD_TAIL) - level_at(h, SPREAD_TAIL)) as f32)
        .fold(0.0, f32::max)
}

/// How many times the least stretched channel's gain another channel's
/// [`FrameStretch`] gain may reach: a channel the frame hardly spans (the
/// blue of a yellow panel through green water) would otherwise turn its
/// few levels and its noise into hue (the green ball of
/// `through_turbid_water_the_stretch_finds_balls_on_a_yellow_panel` reads
/// cyan so). Unbounded gains gave the same cluttered rows of `seadock
/// robustness` and the same results on the second renderer's turbid sets;
/// one gain for all three channels lost a pair of those sets and raised the
/// cluttered set's median error from 4.9 to 8.2 mm.
const MAX_GAIN_RATIO: f32 = 2.0;

/// A frame's contrast stretch: each channel mapped affinely from its 2nd
/// percentile (to 0) to its 98th (to 255), clamped, no channel's gain
/// above [`MAX_GAIN_RATIO`] times the least one's.
///
/// Through turbid water every colour reaching the camera is the scene's
/// times the water's transmission, plus its veiling light, channel by
/// channel: nearly one affine map for all of a frame at the marker's range.
/// The frame's own tails estimate it (the darkest and brightest things in
/// view, mostly the panel, the hole, the water), and undoing it brings the
/// paint's hue and saturation back to where the marker's clear-water hue
/// windows read them. The relative colour cannot do that on a coloured
/// panel: divided by a yellow panel a green ball reads cyan and a red one
/// magenta, while stretched they are green and red again.
#[derive(Debug, Clone, Copy)]
struct FrameStretch {
    black: [f32; 3],
    gain: [f32; 3],
}

impl FrameStretch {
    /// The stretch of the frame whose channel histograms are `histograms`.
    fn of(histograms: &[[u32; 256]; 3]) -> Self {
        let black = histograms.map(|h| level_at(&h, SPREAD_TAIL) as f32);
        let white = histograms.map(|h| level_at(&h, 1.0 - SPREAD_TAIL) as f32);
        let gain: [f32; 3] = std::array::from_fn(|k| 255.0 / (white[k] - black[k]).max(1.0));
        let least = gain.iter().copied().fold(f32::INFINITY, f32::min);
        FrameStretch {
            black,
            gain: gain.map(|g| g.min(MAX_GAIN_RATIO * least)),
        }
    }

    /// A colour (0–255 levels) stretched.
    #[inline]
    fn apply(&self, c: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|k| ((c[k] - self.black[k]) * self.gain[k]).clamp(0.0, 255.0))
    }
}

/// Completes each blob of each class with the ball's shaded side. Lit from
/// one side through turbid water, a ball's lit half stands out from the
/// veiling light in its own colour; its shaded half is darker than the
/// veiling light in the other channels by about as much, and keeps its
/// ball's hue relative to the background only at a saturation under the
/// classifier's floors (through the second renderer's turbid water: lit
/// red +19 levels in red, shaded −9 in green and blue: a corrected
/// saturation of 0.05, under half the lit half's peak, which the halo
/// trimming drops). The class maps then hold half discs, which Eq. (1)
/// scores at the threshold.
///
/// So each blob grows into the unclassified pixels next to it (4-connected,
/// within its bounding box widened by half its longer side) that are darker
/// than the background by at least [`HALO_SHARE`] of the blob's median
/// contrast (the outline at half contrast, as in [`trim_halos`]) and whose
/// relative hue, at any saturation, lies in the blob's window. The halo of
/// a lit ball is brighter than the water, not darker, and stays out. A
/// growth whose bounding box would be longer than [`SHADED_EXTENT`] times
/// the blob's, or cover more than three times the square of its longer
/// side, is not a ball's other half but the dark halo round a ball seen
/// whole, or a shadow: it is undone, and the blob is left as it was.
fn complete_shaded(
    map: &mut HueClassMap,
    shading: &Shading,
    hue_of: impl Fn(usize, usize) -> bool,
    balls: usize,
) {
    let (w, h) = (map.width as usize, map.height as usize);
    let mut labeller = Labeller::default();
    let (mut added, mut stack, mut contrasts) = (Vec::new(), Vec::new(), Vec::new());
    for bit in 0..balls {
        let mask = 1u8 << bit;
        let mut blobs = Vec::new();
        labeller.for_each(map, bit as u32, 1, |pixels| blobs.push(pixels.to_vec()));
        for pixels in blobs {
            let blob = PixelBox::of(pixels.iter().map(|&i| i as usize), w);
            let side = blob.side();
            contrasts.clear();
            contrasts.extend(pixels.iter().map(|&i| shading.contrast[i as usize]));
            contrasts.sort_unstable_by(f32::total_cmp);
            let least = HALO_SHARE * contrasts[contrasts.len() / 2];
            let reach = side / 2;
            let region = PixelBox {
                x0: blob.x0.saturating_sub(reach),
                y0: blob.y0.saturating_sub(reach),
                x1: (blob.x1 + reach).min(w - 1),
                y1: (blob.y1 + reach).min(h - 1),
            };
            let most = 3 * side * side;
            added.clear();
            stack.clear();
            stack.extend(pixels.iter().map(|&i| i as usize));
            while let Some(i) = stack.pop() {
                if added.len() > most {
                    break;
                }
                for (nx, ny) in four_neighbours(i % w, i / w) {
                    if !region.holds(nx, ny) {
                        continue;
                    }
                    let j = ny * w + nx;
                    if map.data[j] == 0 && shading.darkness[j] >= least && hue_of(j, bit) {
                        map.data[j] = mask;
                        added.push(j);
                        stack.push(j);
                    }
                }
            }
            let grown = PixelBox::of(
                pixels
                    .iter()
                    .map(|&i| i as usize)
                    .chain(added.iter().copied()),
                w,
            );
            if added.len() > most || grown.side() as f32 > SHADED_EXTENT * side as f32 {
                for &j in &added {
                    map.data[j] = 0;
                }
            }
        }
    }
}

/// The pixels left, right, above and below `(x, y)`; one left of or above
/// the image's first column or row is at `usize::MAX`, outside any box.
fn four_neighbours(x: usize, y: usize) -> [(usize, usize); 4] {
    [
        (x.wrapping_sub(1), y),
        (x + 1, y),
        (x, y.wrapping_sub(1)),
        (x, y + 1),
    ]
}

/// The bounding box of some pixels, inclusive.
#[derive(Debug, Clone, Copy)]
struct PixelBox {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl PixelBox {
    /// The box of the pixels at indices `pixels` of an image `width` wide
    /// (at least one).
    fn of(pixels: impl Iterator<Item = usize>, width: usize) -> Self {
        pixels.fold(
            PixelBox {
                x0: usize::MAX,
                y0: usize::MAX,
                x1: 0,
                y1: 0,
            },
            |b, i| {
                let (x, y) = (i % width, i / width);
                PixelBox {
                    x0: b.x0.min(x),
                    y0: b.y0.min(y),
                    x1: b.x1.max(x),
                    y1: b.y1.max(y),
                }
            },
        )
    }

    /// Its longer side, pixels.
    fn side(&self) -> usize {
        (self.x1 - self.x0).max(self.y1 - self.y0) + 1
    }

    /// Whether it holds pixel `(x, y)`.
    fn holds(&self, x: usize, y: usize) -> bool {
        (self.x0..=self.x1).contains(&x) && (self.y0..=self.y1).contains(&y)
    }
}

/// Fills the holes of each blob of each class: the pixels of a blob's
/// bounding box that lack its class and that no path of such pixels joins
/// to the box's border. A ball's image is a disc; through turbid water only
/// the rim of a near ball may stand out from the veiling light (its centre
/// faces the camera, lit no more than the water before it), and a blob with
/// a hole is a disc all the same.
fn fill_holes(map: &mut HueClassMap, balls: usize) {
    let w = map.width as usize;
    let mut labeller = Labeller::default();
    let (mut outside, mut stack) = (Vec::new(), Vec::new());
    for bit in 0..balls {
        let mask = 1u8 << bit;
        let mut boxes = Vec::new();
        labeller.for_each(map, bit as u32, 1, |pixels| {
            let b = PixelBox::of(pixels.iter().map(|&i| i as usize), w);
            boxes.push((b.x0, b.y0, b.x1 + 1, b.y1 + 1));
        });
        for (x0, y0, x1, y1) in boxes {
            let (bw, bh) = (x1 - x0, y1 - y0);
            let lacks = |x: usize, y: usize| map.data[(y0 + y) * w + x0 + x] & mask == 0;
            // Flood from the border over the pixels without the class.
            outside.clear();
            outside.resize(bw * bh, false);
            stack.clear();
            for y in 0..bh {
                for x in 0..bw {
                    if (x == 0 || y == 0 || x + 1 == bw || y + 1 == bh) && lacks(x, y) {
                        outside[y * bw + x] = true;
                        stack.push((x, y));
                    }
                }
            }
            while let Some((x, y)) = stack.pop() {
                for (nx, ny) in four_neighbours(x, y) {
                    if nx < bw && ny < bh && !outside[ny * bw + nx] && lacks(nx, ny) {
                        outside[ny * bw + nx] = true;
                        stack.push((nx, ny));
                    }
                }
            }
            for y in 0..bh {
                let row = &mut map.data[(y0 + y) * w + x0..][..bw];
                for (c, &out) in row.iter_mut().zip(&outside[y * bw..]) {
                    if !out {
                        *c |= mask;
                    }
                }
            }
        }
    }
}

/// A colour relative to the background, quantised. `repr(C)`: the AVX2
/// first pass writes a pixel's pair as the four bytes `[hue2, saturation]`
/// twice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C)]
struct Relative {
    /// Hue in 2° steps.
    hue2: u8,
    /// Saturation in 1/254; 255 when the colour is within noise of the
    /// background, grey, or dark and grey in itself.
    saturation: u8,
}

impl Relative {
    const NONE: Relative = Relative {
        hue2: 0,
        saturation: 255,
    };

    /// Colour `c` relative to background `bg` ([`relative_ratio`]); its
    /// hue is left 0 below `cutoff`, where no class can take it.
    #[inline]
    fn of(c: [f32; 3], bg: [f32; 3], min_difference: [f32; 3], cutoff: Cutoff) -> Self {
        // Most pixels are background: the cheapest test first.
        if (0..3).all(|k| (c[k] - bg[k]).abs() < min_difference[k]) || dark_grey(c) {
            return Relative::NONE;
        }
        let Some(ratio) = relative_ratio(c, bg) else {
            return Relative::NONE;
        };
        let saturation = round_unit(ratio.delta / ratio.max * 254.0);
        if f32::from(saturation) < cutoff.0 {
            return Relative {
                hue2: 0,
                saturation,
            };
        }
        let hue = hue_deg(ratio.rgb, ratio.max, ratio.delta);
        Relative {
            // `hue` is in [0, 360]: 360 is 0 again.
            hue2: match (hue * 0.5) as u8 {
                180 => 0,
                bin => bin,
            },
            saturation,
        }
    }

    /// The hue a bin stands for, degrees: its centre.
    fn bin_hue(hue2: u8) -> f32 {
        hue2 as f32 * 2.0 + 1.0
    }

    /// The bin of the frame's saturation histogram: no colour counts as 0.
    fn histogram_bin(self) -> usize {
        if self.saturation == 255 {
            0
        } else {
            self.saturation as usize
        }
    }
}

/// The quantised saturation (in 1/254) below which a [`Relative`]'s hue is
/// not read: `least · 254 − ½`, the test of
/// [`BackgroundClassifier::could_match`], for the least threshold `least`
/// the frame can set (a quantised threshold `round(t · 254)` with `t ≥
/// least` is never below it).
#[derive(Debug, Clone, Copy)]
struct Cutoff(f32);

impl Cutoff {
    fn new(least: f32) -> Self {
        Cutoff(least * 254.0 - 0.5)
    }
}

/// `x.round() as u8` for `x` in `[0, 255]`, without the libm call that
/// baseline x86-64 makes of `round`: `x − ⌊x⌋` is exact there, and
/// `round` takes halves away from zero.
#[inline]
fn round_unit(x: f32) -> u8 {
    let whole = x as u8;
    whole + u8::from(x - f32::from(whole) >= 0.5)
}

/// The level below which half of the histogram's counts lie.
fn median_level(histogram: &[u32; 256]) -> usize {
    level_at(histogram, 0.5)
}

/// The first level at or below which `share` of the histogram's counts lie.
fn level_at(histogram: &[u32; 256], share: f64) -> usize {
    let total = f64::from(histogram.iter().sum::<u32>());
    let mut seen = 0;
    histogram
        .iter()
        .position(|&n| {
            seen += n;
            f64::from(seen) >= share * total
        })
        .unwrap_or(0)
}

/// The hue (degrees) and saturation of colour `c` divided by the
/// background colour `bg`, channel by channel; `None` when the ratio is
/// grey.
#[cfg(test)]
fn relative_colour(c: [f32; 3], bg: [f32; 3]) -> Option<(f32, f32)> {
    let ratio = relative_ratio(c, bg)?;
    Some((
        hue_deg(ratio.rgb, ratio.max, ratio.delta),
        ratio.delta / ratio.max,
    ))
}

/// Colour `c` divided by the background `bg`, channel by channel, with its
/// largest channel and its spread.
struct Ratio {
    rgb: [f32; 3],
    max: f32,
    delta: f32,
}

/// [`Ratio`] of `c` to `bg`; `None` when it is grey.
#[inline]
fn relative_ratio(c: [f32; 3], bg: [f32; 3]) -> Option<Ratio> {
    let [r, g, b]: [f32; 3] =
        std::array::from_fn(|k| (c[k] + DARK_OFFSET_LEVELS) / (bg[k] + DARK_OFFSET_LEVELS));
    let max = r.max(g).max(b);
    let delta = max - r.min(g).min(b);
    (delta > 0.0).then_some(Ratio {
        rgb: [r, g, b],
        max,
        delta,
    })
}

/// Whether a colour's own hue lies apart from its background's (or the
/// background has none): a ball's paint against a coloured panel, not the
/// panel's or the water's own gradient.
#[inline]
fn hue_apart(c: [f32; 3], bg: [f32; 3]) -> bool {
    let hue = |c: [f32; 3]| {
        let max = c[0].max(c[1]).max(c[2]);
        let delta = max - c[0].min(c[1]).min(c[2]);
        (delta > DARK_SATURATION * max).then(|| hue_deg(c, max, delta))
    };
    match (hue(c), hue(bg)) {
        (Some(a), Some(b)) => !within(a, b, HUE_APART_DEG),
        _ => true,
    }
}

/// Whether a pixel is dark and grey in its own colour: no hue to read,
/// whatever the background.
#[inline]
fn dark_grey(c: [f32; 3]) -> bool {
    let max = c[0].max(c[1]).max(c[2]);
    let min = c[0].min(c[1]).min(c[2]);
    max / 255.0 < DARK_VALUE && max - min < DARK_SATURATION * max
}

/// The background: the per-channel median colour of coarse cells, and for
/// each pixel either the cells' medians interpolated between their centres
/// or, at an edge between two surfaces, the one nearest its own colour.
///
/// A cell of a quarter of the image's longer side ([`CELL_SHARE`]) is large enough
/// that a ball at the closest range fills a small part of it, so a cell's
/// median is never a ball's colour. Where two surfaces meet (the panel and
/// the open water round it, a rusty panel and a white one) a median of both
/// is neither's colour, and dividing by it makes each look like the other's
/// complement: a grey panel beside teal water turns red, a rusty one floods
/// the red ball's class. Where the four cells round a pixel differ by more
/// than [`EDGE_LEVELS`] they hold both surfaces' colours, and a pixel within
/// [`EDGE_LEVELS`] of one of them is divided by that one: the panel by the
/// panel, the water by the water. A ball, unlike every surface, keeps the
/// interpolated background, as does everything in water whose veiling light
/// changes smoothly.
struct Background {
    /// Cells across and down.
    cells: (usize, usize),
    /// Cell size, pixels.
    cell_px: f32,
    /// Median colour per cell, row by row.
    medians: Vec<[f32; 3]>,
    /// Per cell, whether it and the cells after it across and down (the four
    /// round the pixels between their centres) differ by more than
    /// [`EDGE_LEVELS`].
    edges: Vec<bool>,
}

/// Cells along the image's longer side.
const CELL_SHARE: u32 = 4;
/// How far apart (summed over the channels, 8-bit levels) the four cells
/// round a pixel may be and still be one surface's gradient (the veiling
/// light's across a cell changes by a few levels, a panel's edge against the
/// water by tens), and how near a pixel must be to one cell's colour to be
/// that surface.
const EDGE_LEVELS: f32 = 30.0;
/// The samples of a cell along each side, at most: its median is as good
/// from a thousand pixels as from all.
const CELL_SAMPLES: usize = 32;

/// The L1 distance of two colours.
fn unlike(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    (a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs()
}

impl Background {
    fn of(image: &RgbImage) -> Self {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let cell = (w.max(h) as u32).div_ceil(CELL_SHARE).max(1) as usize;
        let (nx, ny) = (w.div_ceil(cell), h.div_ceil(cell));
        let stride = cell.div_ceil(CELL_SAMPLES);
        let pixels = image.as_raw();
        let mut medians = Vec::with_capacity(nx * ny);
        let mut hist = [[0u32; 256]; 3];
        for j in 0..ny {
            for i in 0..nx {
                hist.iter_mut().for_each(|c| c.fill(0));
                for y in (j * cell..((j + 1) * cell).min(h)).step_by(stride) {
                    for x in (i * cell..((i + 1) * cell).min(w)).step_by(stride) {
                        let px = &pixels[(y * w + x) * 3..][..3];
                        for k in 0..3 {
                            hist[k][px[k] as usize] += 1;
                        }
                    }
                }
                medians.push(std::array::from_fn(|k| median_level(&hist[k]) as f32));
            }
        }
        let edges = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| {
                let at = |i: usize, j: usize| &medians[j.min(ny - 1) * nx + i.min(nx - 1)];
                let four = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
                (0..4).any(|p| (p + 1..4).any(|q| unlike(four[p], four[q]) > EDGE_LEVELS))
            })
            .collect();
        Background {
            cells: (nx, ny),
            cell_px: cell as f32,
            medians,
            edges,
        }
    }

    /// The darkest of the cells' medians, per channel.
    fn darkest(&self) -> [f32; 3] {
        std::array::from_fn(|k| {
            self.medians
                .iter()
                .map(|m| m[k])
                .fold(f32::INFINITY, f32::min)
        })
    }

    /// Where pixel `p` of a line falls between the centres of the `n` cells
    /// along it: the cell before it and the fraction of the way to the next.
    fn grid(&self, p: usize, n: usize) -> (usize, f32) {
        let t = ((p as f32 + 0.5) / self.cell_px - 0.5).clamp(0.0, (n - 1) as f32);
        let i = (t as usize).min(n.saturating_sub(2));
        (i, t - i as f32)
    }

    /// [`Background::grid`] for every column of the image, once per image.
    fn columns(&self, width: usize) -> Vec<(usize, f32)> {
        (0..width).map(|x| self.grid(x, self.cells.0)).collect()
    }

    /// The background colour of every pixel of row `y` (its colours
    /// `pixels`, RGB) into `out`, the columns' grid positions being
    /// `columns`. Between cell centres the medians are interpolated across
    /// first, once per band of rows between the same two centres, then down;
    /// the pixels between cells of two surfaces then take the nearest
    /// cell's, eight at a time with AVX2 if `avx2` (set only where the CPU
    /// has it).
    fn row(
        &self,
        y: usize,
        columns: &[(usize, f32)],
        pixels: &[u8],
        out: &mut BackgroundRow,
        avx2: bool,
    ) {
        let (cx, cy) = self.cells;
        let (j, fy) = self.grid(y, cy);
        if out.band != Some(j) {
            let j1 = (j + 1).min(cy - 1);
            let at = |i: usize, j: usize| self.medians[j * cx + i];
            for (x, &(i, fx)) in columns.iter().enumerate() {
                let i1 = (i + 1).min(cx - 1);
                let (a, b, c, d) = (at(i, j), at(i1, j), at(i, j1), at(i1, j1));
                for k in 0..3 {
                    out.top[k][x] = a[k] + (b[k] - a[k]) * fx;
                    out.bottom[k][x] = c[k] + (d[k] - c[k]) * fx;
                    for (corner, m) in out.corners.iter_mut().zip([a, b, c, d]) {
                        corner[k][x] = m[k];
                    }
                }
                out.edge[x] = self.edges[j * cx + i];
            }
            out.band = Some(j);
            out.any_edge = out.edge.contains(&true);
        }
        for k in 0..3 {
            for ((bg, &top), &bottom) in out.colour[k]
                .iter_mut()
                .zip(&out.top[k])
                .zip(&out.bottom[k])
            {
                *bg = top + (bottom - top) * fy;
            }
        }
        if !out.any_edge {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        let done = if avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2.
            unsafe { avx2::nearest_cells(out, pixels) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = {
            let _ = avx2;
            0
        };
        for x in done..columns.len() {
            out.nearest_cell(x, &pixels[3 * x..3 * x + 3]);
        }
    }
}

/// One row's background colours, channel by channel, and the medians
/// interpolated across along the band of rows the row lies in, which the
/// band's rows share.
struct BackgroundRow {
    /// The cell row whose centres the band starts at, once interpolated.
    band: Option<usize>,
    /// Per channel and column, the medians interpolated across along the
    /// band's upper centres and along its lower.
    top: [Vec<f32>; 3],
    bottom: [Vec<f32>; 3],
    /// Per corner (the cell before and after across, on the band's upper
    /// centres then its lower), channel and column, the corner cell's median.
    corners: [[Vec<f32>; 3]; 4],
    /// Per column, whether its four cells differ (see [`Background`]), and
    /// whether any column's do.
    edge: Vec<bool>,
    any_edge: bool,
    /// Per channel and column, the row's background.
    colour: [Vec<f32>; 3],
}

impl BackgroundRow {
    /// Room for rows of `width` columns.
    fn new(width: usize) -> Self {
        let row = || std::array::from_fn(|_| vec![0.0; width]);
        BackgroundRow {
            band: None,
            top: row(),
            bottom: row(),
            corners: std::array::from_fn(|_| row()),
            edge: vec![false; width],
            any_edge: false,
            colour: row(),
        }
    }

    /// At column `x`, whose own colour is `px` (RGB), between cells of two
    /// surfaces: the background is the nearest cell's median if the colour
    /// is within [`EDGE_LEVELS`] of it. The reference of the AVX2 build.
    fn nearest_cell(&mut self, x: usize, px: &[u8]) {
        if !self.edge[x] {
            return;
        }
        let own = [px[0], px[1], px[2]].map(f32::from);
        let [a, b, c, d] = self.corners.each_ref().map(|m| m.each_ref().map(|m| m[x]));
        // Each cell's distance once; the first nearest wins ties.
        let (nearest, distance) = [b, c, d]
            .into_iter()
            .fold((a, unlike(&a, &own)), |best, m| {
                let u = unlike(&m, &own);
                if u.total_cmp(&best.1).is_lt() {
                    (m, u)
                } else {
                    best
                }
            });
        if distance <= EDGE_LEVELS {
            for (colour, v) in self.colour.iter_mut().zip(nearest) {
                colour[x] = v;
            }
        }
    }

    /// The row's background, channel by channel.
    fn colours(&self) -> [&[f32]; 3] {
        [&self.colour[0], &self.colour[1], &self.colour[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn the_background_follows_a_gradient_and_ignores_a_small_object() {
        // Water brightening from left to right, with a dark object.
        let mut image = RgbImage::from_fn(320, 240, |x, _| Rgb([20, 60 + (x / 4) as u8, 90]));
        for y in 100..120 {
            for x in 150..170 {
                image.put_pixel(x, y, Rgb([0, 0, 0]));
            }
        }
        let background = Background::of(&image);
        let mut row = BackgroundRow::new(320);
        let pixels = &image.as_raw()[110 * 320 * 3..111 * 320 * 3];
        background.row(110, &background.columns(320), pixels, &mut row, false);
        let [_, g, b] = row.colours();
        for x in [40usize, 160, 280] {
            let want = 60.0 + (x / 4) as f32;
            assert!((g[x] - want).abs() < 6.0, "x {x}: {}", g[x]);
            assert_eq!(b[x], 90.0);
        }
    }

    /// Paints a disc of radius `r` round `(cx, cy)`.
    fn disc(image: &mut RgbImage, (cx, cy): (i64, i64), r: i64, rgb: [u8; 3]) {
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                if (x - cx).pow(2) + (y - cy).pow(2) <= r * r {
                    image.put_pixel(x as u32, y as u32, Rgb(rgb));
                }
            }
        }
    }

    #[test]
    fn the_dark_hole_in_a_yellow_panel_is_no_blue_ball() {
        // A yellow panel filling most of the image, the black hole in it, a
        // strip of teal open water along one side, and a real blue ball.
        let marker = MarkerModel::default();
        let mut image = RgbImage::from_fn(320, 240, |x, _| {
            if x < 60 {
                Rgb([49, 109, 117])
            } else {
                Rgb([117, 116, 51])
            }
        });
        disc(&mut image, (220, 120), 30, [40, 41, 41]);
        disc(&mut image, (120, 60), 12, [25, 29, 121]);
        let mut map = HueClassMap::new(320, 240);
        BackgroundClassifier::new(&marker).classify(&image, &mut map);
        let blue = 2;
        assert_eq!(map.get(220, 120) >> blue & 1, 0, "the hole");
        assert_eq!(map.get(30, 120) >> blue & 1, 0, "the water");
        assert_eq!(map.get(120, 60) >> blue & 1, 1, "the ball");
    }

    #[test]
    fn balls_on_a_yellow_panel_keep_their_own_colours_and_its_stains_stay_out() {
        // Divided by the yellow panel, green paint reads cyan and red reads
        // magenta; their own colours are plainly green and red. A stain of
        // the panel's own hue, darker than it, is no ball's.
        let marker = MarkerModel::default();
        let mut image = RgbImage::from_fn(320, 240, |_, _| Rgb([170, 160, 60]));
        for y in 150..190 {
            for x in 200..260 {
                image.put_pixel(x, y, Rgb([140, 115, 35]));
            }
        }
        disc(&mut image, (80, 80), 14, [40, 150, 50]);
        disc(&mut image, (160, 80), 14, [150, 35, 30]);
        let mut map = HueClassMap::new(320, 240);
        BackgroundClassifier::new(&marker).classify(&image, &mut map);
        let (red, green) = (0, 1);
        assert_eq!(map.get(80, 80) >> green & 1, 1, "the green ball");
        assert_eq!(map.get(160, 80) >> red & 1, 1, "the red ball");
        assert_eq!(map.get(230, 170), 0, "the stain");
        assert_eq!(map.get(20, 200), 0, "the panel");
    }

    #[test]
    fn through_turbid_water_the_stretch_finds_balls_on_a_yellow_panel() {
        // The balls of the test above on its yellow panel, with the panel's
        // hole and open water beside it, seen through turbid water: every
        // colour under a sixth of its own plus the water's veiling light,
        // with noise. The ratio to the panel reads the green ball cyan and
        // the red one magenta; stretched to the frame's range (the hole's
        // black to the panel's yellow) they are green and red again, and the
        // panel stays out.
        let marker = MarkerModel::default();
        let mut scene = RgbImage::from_fn(320, 240, |x, _| {
            if x < 40 {
                Rgb([49, 109, 117])
            } else {
                Rgb([170, 160, 60])
            }
        });
        disc(&mut scene, (80, 80), 16, [40, 150, 50]);
        disc(&mut scene, (160, 80), 16, [150, 35, 30]);
        disc(&mut scene, (240, 170), 30, [20, 20, 22]);
        let veil = [96.0, 104.0, 100.0];
        let image = RgbImage::from_fn(320, 240, |x, y| {
            let p = scene.get_pixel(x, y);
            Rgb(std::array::from_fn(|k| {
                let v = 0.15 * f32::from(p[k]) + veil[k] + hashed_noise(x, y, k as u32);
                v.round().clamp(0.0, 255.0) as u8
            }))
        });
        let (red, green) = (0, 1);
        let faint = BackgroundClassifier::faint(&marker);
        let stretched = faint.first_pass(&image, 0..320, 0..240, false).stretched;

        assert_eq!(
            stretched[80 * 320 + 80],
            1 << green,
            "the green ball, stretched"
        );
        assert_eq!(
            stretched[80 * 320 + 160],
            1 << red,
            "the red ball, stretched"
        );
        for (x, y, what) in [
            (20, 200, "the water"),
            (240, 170, "the hole"),
            (120, 200, "the panel"),
        ] {
            assert_eq!(stretched[y * 320 + x], 0, "{what}, stretched");
        }
        let mut map = HueClassMap::new(320, 240);
        faint.classify(&image, &mut map);
        assert_eq!(map.get(80, 80) >> green & 1, 1, "the green ball");
        assert_eq!(map.get(160, 80) >> red & 1, 1, "the red ball");
        assert_eq!(map.get(120, 200), 0, "the panel");
        // The usual classifier reads the own colours at the windows' full
        // saturation, which such a frame never reaches.
        BackgroundClassifier::new(&marker).classify(&image, &mut map);
        assert_eq!(map.get(80, 80) >> green & 1, 0, "the usual maps miss it");
    }

    /// Noise of about 2 levels from a deterministic hash of (x, y, channel):
    /// the sum of four uniforms on ±1.7.
    fn hashed_noise(x: u32, y: u32, k: u32) -> f32 {
        let h =
            (x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663) ^ k.wrapping_mul(83_492_791))
                .wrapping_mul(2_654_435_761);
        (0..4)
            .map(|i| ((h >> (8 * i)) & 0xff) as f32 / 255.0 * 3.4 - 1.7)
            .sum::<f32>()
    }

    #[test]
    fn a_faint_blurred_ball_in_noise_is_found_and_ends_at_its_edge() {
        // A red disc of radius 20 px only 20 levels redder than grey-green
        // water at its centre, its edge blurred linearly over ±12 px, with a
        // noise of 2 levels (a deterministic hash): a pixel alone cannot
        // tell, and the halo outside r = 20 stays above the noise.
        let image = RgbImage::from_fn(320, 240, |x, y| {
            let r = ((x as f32 - 160.0).powi(2) + (y as f32 - 120.0).powi(2)).sqrt();
            let share = ((32.0 - r) / 24.0).clamp(0.0, 1.0);
            let water = [80.0, 92.0, 86.0];
            Rgb(std::array::from_fn(|k| {
                let v = water[k]
                    + if k == 0 { 20.0 * share } else { 0.0 }
                    + hashed_noise(x, y, k as u32);
                v.round().clamp(0.0, 255.0) as u8
            }))
        });
        let marker = MarkerModel::default();
        let mut map = HueClassMap::new(320, 240);
        BackgroundClassifier::new(&marker).classify(&image, &mut map);
        let disc = std::f64::consts::PI * 20.0 * 20.0;
        let red = map.count(0) as f64;
        assert!(
            (0.8 * disc..1.15 * disc).contains(&red),
            "red {red} px, disc {disc:.0}"
        );
        assert_eq!(map.get(160, 120) & 1, 1, "the centre");
        assert_eq!(map.get(160, 120 + 23) & 1, 0, "the halo");
        assert_eq!(map.count(1) + map.count(2), 0, "no other ball");
    }

    /// Images that reach every branch of the first pass: uniform noise
    /// over all 256 levels, flat water with faint and with pure ball colours
    /// and a few 0 and 255 pixels, a panel beside water (the background's
    /// edges), saturated patches on black and white; at sizes that are no
    /// multiple of 8.
    fn varied_images() -> Vec<RgbImage> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
        let mut images = Vec::new();
        for (w, h) in [(37, 23), (64, 48), (101, 77), (171, 130)] {
            images.push(RgbImage::from_fn(w, h, |_, _| Rgb(rng.random())));
            let water: [u8; 3] = [rng.random_range(20..120), rng.random_range(60..160), 90];
            let sigma: f32 = rng.random_range(0.5..4.0);
            let mut image = RgbImage::from_fn(w, h, |_, _| {
                Rgb(water.map(|v| {
                    let n: f32 = (0..4).map(|_| rng.random_range(-1.0..1.0)).sum::<f32>() * sigma;
                    (f32::from(v) + n).round().clamp(0.0, 255.0) as u8
                }))
            });
            for (k, colour) in [[200, 30, 30], [30, 190, 40], [30, 40, 200]]
                .into_iter()
                .enumerate()
            {
                let (cx, cy) = (rng.random_range(0..w as i64), rng.random_range(0..h as i64));
                let faint: [u8; 3] =
                    std::array::from_fn(|c| water[c].saturating_add(if c == k { 14 } else { 0 }));
                let r = (h as i64 / 6).max(3);
                disc(
                    &mut image,
                    (cx.clamp(r, w as i64 - r - 1), cy.clamp(r, h as i64 - r - 1)),
                    r,
                    faint,
                );
                let (cx, cy) = (rng.random_range(0..w as i64), rng.random_range(0..h as i64));
                let r = (h as i64 / 10).max(2);
                disc(
                    &mut image,
                    (cx.clamp(r, w as i64 - r - 1), cy.clamp(r, h as i64 - r - 1)),
                    r,
                    colour,
                );
            }
            for _ in 0..w * h / 50 {
                let v = if rng.random::<bool>() { 255 } else { 0 };
                image.put_pixel(
                    rng.random_range(0..w),
                    rng.random_range(0..h),
                    Rgb([v, rng.random(), v]),
                );
            }
            images.push(image);
            images.push(RgbImage::from_fn(w, h, |x, y| {
                let base = if x * 3 < w {
                    [49, 109, 117]
                } else {
                    [117, 116, 51]
                };
                let n = rng.random_range(0..6);
                if (x / 5 + y / 7) % 9 == 0 {
                    Rgb([150, 35, 30])
                } else {
                    Rgb(base.map(|v: u8| v + n))
                }
            }));
            images.push(RgbImage::from_fn(w, h, |x, y| {
                let patches = [
                    [255, 0, 0],
                    [0, 255, 0],
                    [0, 0, 255],
                    [0, 0, 0],
                    [255, 255, 255],
                    [255, 255, 0],
                ];
                Rgb(patches[((x / 4 + y / 3) % 6) as usize])
            }));
        }
        images
    }

    #[test]
    fn the_faint_floor_falls_with_the_frames_contrast() {
        // A horizontal ramp over `spread` levels in every channel.
        let ramp = |spread: f32| {
            RgbImage::from_fn(320, 240, |x, _| {
                Rgb([(100.0 + spread * x as f32 / 319.0).round() as u8; 3])
            })
        };
        assert_eq!(BackgroundClassifier::faint_floor(&ramp(120.0)), None);
        let half = BackgroundClassifier::faint_floor(&ramp(50.0)).unwrap();
        // 96 % of the ramp lies between its 2nd and 98th percentiles.
        assert!((half - MIN_FLAT_SATURATION * 0.48).abs() < 0.002, "{half}");
        assert_eq!(
            BackgroundClassifier::faint_floor(&ramp(8.0)),
            Some(FAINT_FLAT_SATURATION)
        );
    }

    #[test]
    fn the_faint_classifier_finds_a_washed_out_ring_and_fills_it() {
        // Turbid water: a near ball's rim only 5 levels redder than the
        // veiling light (a corrected saturation of ≈ 0.035, half the usual
        // floor), its centre no different from the water, in noise of 2
        // levels.
        let water = [175.0, 185.0, 177.0];
        let image = RgbImage::from_fn(320, 240, |x, y| {
            let r = ((x as f32 - 160.0).powi(2) + (y as f32 - 120.0).powi(2)).sqrt();
            let rim = (18.0..25.0).contains(&r);
            Rgb(std::array::from_fn(|k| {
                let tint = match (rim, k) {
                    (false, _) => 0.0,
                    (true, 0) => 5.0,
                    (true, _) => -2.0,
                };
                (water[k] + tint + hashed_noise(x, y, k as u32))
                    .round()
                    .clamp(0.0, 255.0) as u8
            }))
        });
        let marker = MarkerModel::default();
        let mut usual = HueClassMap::new(320, 240);
        BackgroundClassifier::new(&marker).classify(&image, &mut usual);
        assert!(usual.count(0) < 50, "usual floor: {} red", usual.count(0));
        let mut faint = HueClassMap::new(320, 240);
        BackgroundClassifier::faint(&marker).classify(&image, &mut faint);
        let disc = std::f64::consts::PI * 25.0 * 25.0;
        let red = faint.count(0) as f64;
        assert!(
            (0.8 * disc..1.2 * disc).contains(&red),
            "red {red} px, disc {disc:.0}"
        );
        assert_eq!(faint.get(160, 120) & 1, 1, "the centre, filled");
        assert_eq!(faint.count(1) + faint.count(2), 0, "no green or blue");
    }

    /// Turbid water's veiling light with a red ball of radius 25 px at the
    /// image's centre, in noise of 2 levels: `tint` is its difference from
    /// the water per channel at distance `r` from its centre and height
    /// `dy` above it.
    fn turbid_ball(tint: impl Fn(f32, f32) -> [f32; 3]) -> RgbImage {
        let water = [175.0, 185.0, 177.0];
        RgbImage::from_fn(320, 240, |x, y| {
            let (dx, dy) = (x as f32 - 160.0, 120.0 - y as f32);
            let t = tint((dx * dx + dy * dy).sqrt(), dy);
            Rgb(std::array::from_fn(|k| {
                (water[k] + t[k] + hashed_noise(x, y, k as u32))
                    .round()
                    .clamp(0.0, 255.0) as u8
            }))
        })
    }

    fn faint_red(image: &RgbImage) -> HueClassMap {
        let mut map = HueClassMap::new(320, 240);
        BackgroundClassifier::faint(&MarkerModel::default()).classify(image, &mut map);
        let others = map.count(1) + map.count(2);
        assert!(others < 20, "{others} px green or blue: noise only");
        map
    }

    #[test]
    fn the_faint_classifier_completes_a_balls_shaded_half() {
        // Lit from above: the upper half up to 24 levels redder than the
        // veiling light, the lower half as red as it but 9 levels darker in
        // green and blue (the second renderer's turbid balls). The lower
        // half's corrected saturation (0.047) is under half the upper's
        // peak: the halo trimming takes it out of the blob.
        let image = turbid_ball(|r, dy| match (r < 25.0, dy > 0.0) {
            (false, _) => [0.0; 3],
            (true, true) => {
                let lit = dy / 25.0;
                [24.0 * lit, -9.0 + 7.0 * lit, -9.0 + 7.0 * lit]
            }
            (true, false) => [0.0, -9.0, -9.0],
        });
        let map = faint_red(&image);
        let lower = (121..145)
            .flat_map(|y| (135..186).map(move |x| (x, y)))
            .filter(|&(x, y)| (x - 160) * (x - 160) + (y - 120) * (y - 120) < 23 * 23);
        let (inside, red) = lower.fold((0, 0), |(n, red), (x, y)| {
            (n + 1, red + (map.get(x, y) & 1) as usize)
        });
        assert!(red * 4 >= inside * 3, "lower half: {red} of {inside} red");
        let disc = std::f64::consts::PI * 25.0 * 25.0;
        let all = map.count(0) as f64;
        assert!(
            (0.8 * disc..1.2 * disc).contains(&all),
            "red {all} px, disc {disc:.0}"
        );
    }

    #[test]
    fn the_faint_classifier_does_not_grow_a_whole_ball_into_its_dark_halo() {
        // Lit from the front, the ball redder than the water, and a dark
        // ring beyond it of the same relative hue (a halo) that would pass
        // for a shaded side: the ball is all there is.
        let image = turbid_ball(|r, _| match r {
            r if r < 25.0 => {
                let lit = (1.0 - (r / 25.0).powi(2)).sqrt();
                [24.0 * lit, -9.0 + 7.0 * lit, -9.0 + 7.0 * lit]
            }
            r if r < 37.0 => [0.0, -10.0, -10.0],
            _ => [0.0; 3],
        });
        let disc = std::f64::consts::PI * 25.0 * 25.0;
        let red = faint_red(&image).count(0) as f64;
        assert!(
            (0.8 * disc..1.2 * disc).contains(&red),
            "red {red} px, disc {disc:.0}"
        );
    }

    #[test]
    fn filling_holes_closes_a_ring_but_not_a_c() {
        // A ring of red round (10, 10) and a C of green round (30, 10),
        // open to the right.
        let mut data = vec![0u8; 40 * 20];
        for y in 0..20i32 {
            for x in 0..40i32 {
                let ring = (x - 10).pow(2) + (y - 10).pow(2);
                let c = (x - 30).pow(2) + (y - 10).pow(2);
                if (16..=49).contains(&ring) {
                    data[(y * 40 + x) as usize] |= 1;
                }
                if (16..=49).contains(&c) && !(x > 30 && (y - 10).abs() <= 2) {
                    data[(y * 40 + x) as usize] |= 2;
                }
            }
        }
        let mut map = HueClassMap::from_data(40, 20, data).unwrap();
        let (ring, c) = (map.count(0), map.count(1));
        fill_holes(&mut map, 3);
        assert_eq!(map.get(10, 10), 1, "the ring's centre is filled");
        assert_eq!(map.count(0), ring + 45, "the 45 pixels within r < 4");
        assert_eq!(map.count(1), c, "the C is open: nothing to fill");
    }

    #[test]
    fn the_avx2_first_pass_is_the_scalar_one() {
        if !crate::cpu::has_avx2() {
            eprintln!("no AVX2 on this CPU: only the scalar pass runs");
            return;
        }
        let marker = MarkerModel::default();
        let (mut coloured, mut edges, mut stretched) = (0, 0, 0);
        let classifiers = [
            BackgroundClassifier::new(&marker),
            BackgroundClassifier::faint(&marker),
        ];
        for (n, image) in varied_images().iter().enumerate() {
            let (w, h) = (image.width() as usize, image.height() as usize);
            let background = Background::of(image);
            let columns = background.columns(w);
            let (mut scalar, mut simd) = (BackgroundRow::new(w), BackgroundRow::new(w));
            for (y, pixels) in image.as_raw().chunks_exact(3 * w).enumerate() {
                background.row(y, &columns, pixels, &mut scalar, false);
                background.row(y, &columns, pixels, &mut simd, true);
                assert_eq!(
                    scalar.colour, simd.colour,
                    "image {n}, row {y}'s background"
                );
                edges += scalar.edge.iter().filter(|&&e| e).count();
            }
            for (xs, ys) in [
                (0..w, 0..h),
                (1..w - 1, 2..h),
                (w / 3..w / 3 + 13, h / 4..h / 2),
                (w - 9..w, 0..3),
                // Within half a box of the right edge: no box fits.
                (w - 1..w, 0..h),
                (5..6, 1..h - 1),
            ] {
                for classifier in &classifiers {
                    let scalar = classifier.first_pass(image, xs.clone(), ys.clone(), false);
                    let simd = classifier.first_pass(image, xs.clone(), ys.clone(), true);
                    let at = format!("image {n}, columns {xs:?}, rows {ys:?}");
                    for (i, (a, b)) in scalar.corrected.iter().zip(&simd.corrected).enumerate() {
                        assert_eq!(a, b, "{at}: pixel {i}'s corrected colours");
                    }
                    assert_eq!(scalar.flat_box, simd.flat_box, "{at}: flat boxes");
                    assert_eq!(scalar.own_hue, simd.own_hue, "{at}: own classes");
                    assert_eq!(scalar.stretched, simd.stretched, "{at}: stretched classes");
                    stretched += scalar.stretched.iter().filter(|&&c| c != 0).count();
                    assert_eq!(scalar.histograms, simd.histograms, "{at}: histograms");
                    coloured += scalar
                        .corrected
                        .iter()
                        .filter(|c| c[0].saturation != 255)
                        .count();
                    let window = PixelWindow {
                        columns: xs.start as u32..xs.end as u32,
                        rows: ys.start as u32..ys.end as u32,
                    };
                    let (mut a, mut b) = (
                        HueClassMap::new(w as u32, h as u32),
                        HueClassMap::new(w as u32, h as u32),
                    );
                    classifier.classify_within_by(image, &mut a, &window, false);
                    classifier.classify_within_by(image, &mut b, &window, true);
                    assert_eq!(a.data, b.data, "{at}: class maps");
                }
            }
        }
        assert!(coloured > 10_000, "the images have colours: {coloured}");
        assert!(
            stretched > 100,
            "the faint boxes stretch to colours: {stretched}"
        );
        assert!(edges > 10_000, "the images have surfaces' edges: {edges}");
    }

    /// Images narrower than a vector or a box, and every window of them:
    /// both passes give the same map, and neither reads out of bounds.
    #[test]
    fn tiny_images_in_every_window_classify_alike_in_both_passes() {
        use rand::{RngExt, SeedableRng};
        if !crate::cpu::has_avx2() {
            return;
        }
        let classifier = BackgroundClassifier::new(&MarkerModel::default());
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        for w in [1u32, 2, 3, 7, 8, 9, 15, 16, 17, 25] {
            for h in [1u32, 2, 3, 8, 13] {
                let image = RgbImage::from_fn(w, h, |_, _| Rgb(rng.random()));
                for x0 in 0..w {
                    for x1 in x0 + 1..=w {
                        for rows in [0..h, h / 2..h] {
                            let window = PixelWindow {
                                columns: x0..x1,
                                rows,
                            };
                            let (mut a, mut b) = (HueClassMap::new(w, h), HueClassMap::new(w, h));
                            classifier.classify_within_by(&image, &mut a, &window, false);
                            classifier.classify_within_by(&image, &mut b, &window, true);
                            assert_eq!(a.data, b.data, "{w}x{h}, {window:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn water_and_grey_have_no_relative_colour_and_each_ball_colour_its_own_hue() {
        let water = [40.0, 120.0, 150.0];
        let none = |c: [f32; 3]| Relative::of(c, water, PIXEL, Cutoff::new(0.0)).saturation == 255;
        assert!(none([40.0, 120.0, 150.0]));
        assert!(none([44.0, 118.0, 152.0]), "noise");
        let hue = |rgb: [u8; 3]| relative_colour(rgb.map(f32::from), water).unwrap().0;
        assert!(hue([90, 110, 120]) < 20.0, "redder");
        assert!((hue([30, 170, 130]) - 120.0).abs() < 20.0, "greener");
        assert!((hue([30, 95, 190]) - 240.0).abs() < 20.0, "bluer");
        let grey = [120.0, 120.0, 120.0];
        let (h, s) = relative_colour([200.0, 30.0, 30.0], grey).unwrap();
        assert!(!(20.0..=340.0).contains(&h) && s > 0.8);
        assert_eq!(
            relative_colour([100.0, 100.0, 100.0], grey),
            None,
            "a shadow"
        );
    }
}
