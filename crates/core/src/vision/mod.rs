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
//!
//! A frame passes through these stages, one module each:
//!
//! 1. `load`: [`load_image`] decodes a file, refusing it with the file named
//!    when it cannot serve;
//! 2. `classify`: [`HueClassifier`] turns RGB pixels into class bytes by the
//!    marker's hue windows (clear water), or `adaptive`:
//!    [`BackgroundClassifier`] by the same windows on each pixel's colour
//!    relative to the local background (any water; see [`ColourModel`]);
//! 3. `undistort`: a table per distorted camera moves each class byte to its
//!    pixel in the ideal pinhole image;
//! 4. `map`: the result, a [`HueClassMap`] per camera in a [`StereoFrame`];
//! 5. `morphology` and `scale`: the dilated maps of the coarse-to-fine
//!    acquisition ([`HueClassMap::dilated`]), cached per frame by a
//!    [`ScaledFrame`].
//!
//! [`Vision`] runs stages 2 and 3 on a stereo pair, on the whole of each
//! image or, while the marker is tracked, inside a [`PixelWindow`] round it
//! (`window`).
//!
//! ```
//! use image::{Rgb, RgbImage};
//! use seadock_core::camera::StereoRig;
//! use seadock_core::marker::MarkerModel;
//! use seadock_core::vision::{StereoFrame, Vision};
//!
//! let rig = StereoRig::paper();
//! let vision = Vision::new(&rig, &MarkerModel::default());
//! // A red pixel in the left image, a blue one in the right.
//! let mut left = RgbImage::new(640, 480);
//! left.put_pixel(100, 50, Rgb([220, 20, 20]));
//! let mut right = RgbImage::new(640, 480);
//! right.put_pixel(300, 200, Rgb([20, 20, 220]));
//! let mut frame = StereoFrame::for_rig(&rig);
//! vision.prepare(&left, &right, &mut frame)?;
//! assert_eq!(frame.left.get(100, 50), 0b001); // ball 0, red
//! assert_eq!(frame.right.get(300, 200), 0b100); // ball 2, blue
//! assert_eq!(frame.left.count(0) + frame.right.count(2), 2);
//! # Ok::<(), seadock_core::error::ImageError>(())
//! ```

mod adaptive;
mod classify;
mod components;
mod discs;
mod flat;
mod load;
mod map;
mod morphology;
mod scale;
mod undistort;
mod window;

pub use adaptive::BackgroundClassifier;
pub use classify::{HueClassifier, rgb_to_hsv};
pub use components::Labeller;
pub use discs::{Disc, DiscFinder};
pub use load::{decode_image, load_image};
pub use map::{HueClassMap, StereoFrame};
pub use scale::ScaledFrame;
pub use window::PixelWindow;

use image::RgbImage;

use crate::camera::{Side, StereoRig};
use crate::error::{ImageError, ImageProblem, ImageSource};
use crate::marker::MarkerModel;
use undistort::UndistortMap;

/// How pixels are told to show a ball's colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColourModel {
    /// The marker's hue windows on each pixel's own colour: the paper's,
    /// for clear water.
    HueWindows,
    /// The same windows on each pixel's colour divided by the local
    /// background's: a ball's contrast to the water, whatever its colour.
    #[default]
    RelativeToBackground,
}

/// The classifier of a [`ColourModel`].
#[derive(Debug, Clone)]
enum Classifier {
    Hue(HueClassifier),
    // Boxed: its hue table makes it much larger than the other.
    Background(Box<BackgroundClassifier>),
}

impl Classifier {
    fn classify(&self, image: &RgbImage, out: &mut HueClassMap, window: Option<&PixelWindow>) {
        match (self, window) {
            (Classifier::Hue(c), None) => c.classify(image, out),
            (Classifier::Hue(c), Some(w)) => c.classify_within(image, out, w),
            (Classifier::Background(c), None) => c.classify(image, out),
            (Classifier::Background(c), Some(w)) => c.classify_within(image, out, w),
        }
    }
}

/// The per-frame preprocessing of one rig and marker: classify each image by
/// colour and undo its lens distortion.
#[derive(Debug, Clone)]
pub struct Vision {
    classifier: Classifier,
    /// The relative-colour model's classifier for faint frames.
    faint: Option<Classifier>,
    sizes: [(u32, u32); 2],
    undistort: [Option<UndistortMap>; 2],
}

impl Vision {
    /// The preprocessing for `rig` and `marker` by the marker's hue windows;
    /// builds the undistortion tables of distorted cameras once.
    pub fn new(rig: &StereoRig, marker: &MarkerModel) -> Self {
        Self::with_colour(rig, marker, ColourModel::HueWindows)
    }

    /// The preprocessing for `rig` and `marker` by `colour`.
    pub fn with_colour(rig: &StereoRig, marker: &MarkerModel, colour: ColourModel) -> Self {
        let table = |s| {
            let cam = rig.camera(s);
            (!cam.distortion().is_none()).then(|| UndistortMap::new(cam))
        };
        let size = |s: Side| (rig.camera(s).width(), rig.camera(s).height());
        Vision {
            classifier: match colour {
                ColourModel::HueWindows => Classifier::Hue(HueClassifier::new(marker)),
                ColourModel::RelativeToBackground => {
                    Classifier::Background(Box::new(BackgroundClassifier::new(marker)))
                }
            },
            faint: (colour == ColourModel::RelativeToBackground)
                .then(|| Classifier::Background(Box::new(BackgroundClassifier::faint(marker)))),
            sizes: [size(Side::Left), size(Side::Right)],
            undistort: [table(Side::Left), table(Side::Right)],
        }
    }

    /// Whether [`Vision::prepare_faint`] would classify the pair otherwise
    /// than [`Vision::prepare_scaled`]: with the relative-colour model,
    /// where an image is veiled ([`BackgroundClassifier::faint_floor`]).
    pub fn faint_applies(&self, left: &RgbImage, right: &RgbImage) -> bool {
        self.faint.is_some()
            && [left, right]
                .iter()
                .any(|i| BackgroundClassifier::faint_floor(i).is_some())
    }

    /// [`Vision::prepare_scaled`] with the colour model's classifier for
    /// faint frames (the relative-colour model's
    /// [`BackgroundClassifier::faint`]; the usual one otherwise), both
    /// images whole.
    pub fn prepare_faint(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut ScaledFrame,
    ) -> Result<(), ImageError> {
        frame.reset();
        let classifier = self.faint.as_ref().unwrap_or(&self.classifier);
        self.prepare_with(classifier, left, right, &mut frame.fine, [None, None])
    }

    /// Fills `frame` from a raw stereo pair, forgetting its old dilations.
    pub fn prepare_scaled(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut ScaledFrame,
    ) -> Result<(), ImageError> {
        self.prepare_scaled_within(left, right, frame, [None, None])
    }

    /// [`Vision::prepare_scaled`] with each image classified only inside its
    /// window (left, right; `None`: the whole image). A distorted camera's
    /// image is classified whole: its window would have to be mapped through
    /// the distortion.
    pub fn prepare_scaled_within(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut ScaledFrame,
        windows: [Option<&PixelWindow>; 2],
    ) -> Result<(), ImageError> {
        frame.reset();
        self.prepare_within(left, right, &mut frame.fine, windows)
    }

    /// Fills `frame` from a raw stereo pair; the images must have the rig's
    /// sizes (see [`load_image`], which checks them with the file named).
    pub fn prepare(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut StereoFrame,
    ) -> Result<(), ImageError> {
        self.prepare_within(left, right, frame, [None, None])
    }

    fn prepare_within(
        &self,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut StereoFrame,
        windows: [Option<&PixelWindow>; 2],
    ) -> Result<(), ImageError> {
        self.prepare_with(&self.classifier, left, right, frame, windows)
    }

    fn prepare_with(
        &self,
        classifier: &Classifier,
        left: &RgbImage,
        right: &RgbImage,
        frame: &mut StereoFrame,
        [wl, wr]: [Option<&PixelWindow>; 2],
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
            || self.prepare_one(classifier, 0, left, l, wl),
            || self.prepare_one(classifier, 1, right, r, wr),
        );
        Ok(())
    }

    fn prepare_one(
        &self,
        classifier: &Classifier,
        i: usize,
        image: &RgbImage,
        out: &mut HueClassMap,
        window: Option<&PixelWindow>,
    ) {
        match &self.undistort[i] {
            None => classifier.classify(image, out, window),
            Some(table) => {
                let mut raw = HueClassMap::new(image.width(), image.height());
                classifier.classify(image, &mut raw, None);
                table.apply(&raw, out);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Distortion, Intrinsics, Mount, Pixel};
    use crate::geometry::Transform;
    use nalgebra::{UnitQuaternion, Vector3};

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
