//! Image input and the once-per-frame preprocessing that the fitness reads: a
//! per-pixel hue-class map of each image, resampled into the ideal pinhole
//! geometry of its camera.
//!
//! The fitness of Eq. (1) asks, for thousands of sample points per generation,
//! "does this pixel show ball b's hue?". Answering from RGB each time would cost
//! an HSV conversion per sample; instead each frame is classified once into a
//! byte per pixel whose bit `b` says "matches ball b", and lens distortion is
//! undone once per frame by a lookup table, so that the hot path projects with
//! a plain pinhole model and reads one byte per sample point.

use std::path::Path;
use std::sync::OnceLock;

use image::{DynamicImage, ImageReader, RgbImage};

use crate::camera::{Camera, Pixel, Side, StereoRig};
use crate::error::{Error, ImageError, ImageProblem, ImageSource, Result};
#[cfg(doc)]
use crate::marker::HueWindow;
use crate::marker::MarkerModel;

/// Zero bytes after a map's pixels.
const PADDING: usize = 4;

/// One byte per pixel; bit `b` is set where the pixel matches ball `b`'s hue.
///
/// The bytes are followed by four zero bytes
/// so that the fitness can read four bytes at any pixel without a check.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HueClassMap {
    width: u32,
    height: u32,
    data: Vec<u8>,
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

    /// The map dilated by a square of half-width `radius`: each pixel gets
    /// every class found within `radius` pixels along both axes. This is the
    /// coarse scale of [`crate::fitness::FitnessModel::evaluate_dilated`].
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

    /// How many pixels match ball `bit`.
    pub fn count(&self, bit: usize) -> usize {
        self.data().iter().filter(|&&c| c >> bit & 1 == 1).count()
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

/// A stereo frame with the coarser scales a coarse-to-fine search may ask
/// for: each is the frame dilated by a radius, made on first use (and shared
/// between threads, so that many searches can replay one prepared frame).
#[derive(Debug)]
pub struct ScaledFrame {
    fine: StereoFrame,
    coarse: Vec<(u32, OnceLock<StereoFrame>)>,
}

impl ScaledFrame {
    /// The frame with room for the given dilation radii.
    pub fn new(fine: StereoFrame, dilations: &[u32]) -> Self {
        ScaledFrame {
            fine,
            coarse: dilations.iter().map(|&d| (d, OnceLock::new())).collect(),
        }
    }

    /// The frame itself.
    pub fn fine(&self) -> &StereoFrame {
        &self.fine
    }

    /// The frame dilated by `radius` (0: the frame itself); radii not given
    /// to [`ScaledFrame::new`] are dilated afresh each call.
    pub fn at(&self, radius: u32) -> std::borrow::Cow<'_, StereoFrame> {
        if radius == 0 {
            return std::borrow::Cow::Borrowed(&self.fine);
        }
        match self.coarse.iter().find(|(d, _)| *d == radius) {
            Some((_, cell)) => {
                std::borrow::Cow::Borrowed(cell.get_or_init(|| self.fine.dilated(radius)))
            }
            None => std::borrow::Cow::Owned(self.fine.dilated(radius)),
        }
    }

    /// Makes every scale now (before sharing the frame between searches).
    pub fn precompute(&self) {
        for (d, _) in &self.coarse {
            let _ = self.at(*d);
        }
    }

    /// Replaces the frame, forgetting its dilations.
    fn reset(&mut self) {
        for (_, cell) in &mut self.coarse {
            cell.take();
        }
    }
}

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
        let (rf, gf, bf) = (r as f32, g as f32, b as f32);
        let max = rf.max(gf).max(bf);
        let delta = max - rf.min(gf).min(bf);
        if max < self.gate_value || delta <= 0.0 || delta < self.gate_saturation * max {
            return 0;
        }
        let saturation = delta / max;
        let sector = if max == rf {
            (gf - bf) / delta
        } else if max == gf {
            (bf - rf) / delta + 2.0
        } else {
            (rf - gf) / delta + 4.0
        };
        let mut hue = 60.0 * sector;
        if hue < 0.0 {
            hue += 360.0;
        }
        let mut classes = 0u8;
        for (bit, w) in self.windows.iter().enumerate() {
            let d = (hue - w.hue_deg).abs();
            let matched = d.min(360.0 - d) <= w.tolerance_deg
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

/// For each pixel of a camera's ideal (undistorted) image, the raw-image pixel
/// it comes from, or `u32::MAX` where it falls outside the raw image.
#[derive(Debug, Clone)]
struct UndistortMap {
    source: Vec<u32>,
}

impl UndistortMap {
    fn new(camera: &Camera) -> Self {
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

    fn apply(&self, raw: &HueClassMap, out: &mut HueClassMap) {
        for (dst, &src) in out.data.iter_mut().zip(&self.source) {
            *dst = if src == u32::MAX {
                0
            } else {
                raw.data[src as usize]
            };
        }
    }
}

/// The per-frame preprocessing of one rig and marker: classify each image by
/// hue and undo its lens distortion.
#[derive(Debug, Clone)]
pub struct Vision {
    classifier: HueClassifier,
    sizes: [(u32, u32); 2],
    undistort: [Option<UndistortMap>; 2],
}

impl Vision {
    /// The preprocessing for `rig` and `marker`; builds the undistortion tables
    /// of distorted cameras once.
    pub fn new(rig: &StereoRig, marker: &MarkerModel) -> Self {
        let table = |s| {
            let cam = rig.camera(s);
            (!cam.distortion().is_none()).then(|| UndistortMap::new(cam))
        };
        let size = |s: Side| (rig.camera(s).width(), rig.camera(s).height());
        Vision {
            classifier: HueClassifier::new(marker),
            sizes: [size(Side::Left), size(Side::Right)],
            undistort: [table(Side::Left), table(Side::Right)],
        }
    }

    /// Fills `frame` from a raw stereo pair, forgetting its old dilations.
    pub fn prepare_scaled(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut ScaledFrame,
    ) -> Result<(), ImageError> {
        frame.reset();
        self.prepare(left, right, &mut frame.fine)
    }

    /// Fills `frame` from a raw stereo pair; the images must have the rig's
    /// sizes (see [`load_image`], which checks them with the file named).
    pub fn prepare(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut StereoFrame,
    ) -> Result<(), ImageError> {
        for (i, (img, side)) in [(left, Side::Left), (right, Side::Right)]
            .into_iter()
            .enumerate()
        {
            let expected = self.sizes[i];
            let found = (img.width(), img.height());
            if found != expected {
                return Err(ImageError {
                    image: ImageSource::Camera(side),
                    problem: ImageProblem::Size { expected, found },
                });
            }
        }
        let (l, r) = (&mut frame.left, &mut frame.right);
        rayon::join(
            || self.prepare_one(0, left, l),
            || self.prepare_one(1, right, r),
        );
        Ok(())
    }

    fn prepare_one(&self, i: usize, image: &RgbImage, out: &mut HueClassMap) {
        match &self.undistort[i] {
            None => self.classifier.classify(image, out),
            Some(table) => {
                let mut raw = HueClassMap::new(image.width(), image.height());
                self.classifier.classify(image, &mut raw);
                table.apply(&raw, out);
            }
        }
    }
}

/// Decodes a PNG or JPEG file into 8-bit RGB, checking it against the camera's
/// size when one is given. Greyscale images are refused: they carry no hue.
pub fn load_image(path: &Path, expected: Option<(u32, u32)>) -> Result<RgbImage> {
    let refuse = |problem| ImageError {
        image: ImageSource::File(path.to_path_buf()),
        problem,
    };
    let reader = ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    let image = reader
        .decode()
        .map_err(|e| refuse(ImageProblem::Decode(e.to_string().replace('\n', " "))))?;
    if !image.color().has_color() {
        return Err(refuse(ImageProblem::Greyscale).into());
    }
    let found = (image.width(), image.height());
    if let Some(expected) = expected
        && found != expected
    {
        return Err(refuse(ImageProblem::Size { expected, found }).into());
    }
    Ok(match image {
        DynamicImage::ImageRgb8(rgb) => rgb,
        other => other.to_rgb8(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics, Mount};
    use crate::geometry::Transform;
    use nalgebra::{UnitQuaternion, Vector3};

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

    #[test]
    fn undistortion_moves_classes_to_their_ideal_pixels() {
        let k =
            Intrinsics::from_matrix([[500.0, 0.0, 159.5], [0.0, 500.0, 119.5], [0.0, 0.0, 1.0]])
                .unwrap();
        let cam = Camera::new(
            320,
            240,
            k,
            Distortion::from_opencv(&[-0.3, 0.1, 0.0, 0.0]).unwrap(),
        )
        .unwrap();
        let rig = StereoRig::new(
            cam.clone(),
            cam.clone(),
            Transform::from_parts(Vector3::new(-100.0, 0.0, 0.0), UnitQuaternion::identity()),
            Mount::Default,
        );
        let marker = MarkerModel::default();
        // A single red raw pixel where the ideal pixel (300, 200) is imaged.
        let ideal = Pixel { u: 300.0, v: 200.0 };
        let (x, y) = k.to_normalized(ideal);
        let (xd, yd) = cam.distortion().distort(x, y);
        let raw = k.to_pixel(xd, yd);
        let mut img = RgbImage::new(320, 240);
        img.put_pixel(
            raw.u.round() as u32,
            raw.v.round() as u32,
            image::Rgb([220, 10, 10]),
        );
        let vision = Vision::new(&rig, &marker);
        let mut frame = StereoFrame::for_rig(&rig);
        vision.prepare(&img, &img, &mut frame).unwrap();
        assert_eq!(frame.left.get(300, 200), 1);
        // Barrel distortion compresses the periphery, so a few ideal pixels may share it.
        assert!((1..=4).contains(&frame.left.count(0)));
        assert!(raw.u < 299.0, "barrel distortion pulls it inwards: {raw:?}");
    }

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

    #[test]
    fn wrong_size_is_refused() {
        let rig = StereoRig::paper();
        let vision = Vision::new(&rig, &MarkerModel::default());
        let mut frame = StereoFrame::for_rig(&rig);
        let small = RgbImage::new(320, 240);
        let err = vision.prepare(&small, &small, &mut frame).unwrap_err();
        assert_eq!(err.image, ImageSource::Camera(Side::Left));
        assert!(err.to_string().contains("320x240"), "{err}");
    }
}
