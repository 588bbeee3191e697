//! Stereo image sequences: where the frames of a tracking run come from.
//!
//! An [`ImageSource`] is one camera's images, a directory (its PNG and JPEG
//! files sorted by file name) or a list of paths (for example a glob the
//! front end expanded, sorted the same way). A [`StereoSequence`] pairs the
//! left and right sources by position and gives each pair its index and time;
//! it refuses, with a typed [`SequenceError`], a side without images or sides
//! of different lengths. Its frames come as paths ([`StereoSequence::iter`])
//! or decoded ([`StereoSequence::decode`]) as [`SequenceFrame`]s, the item any
//! frame source yields (a renderer's too, with the true pose).
//!
//! [`FrameSource`] is the seam a tracker reads frames through, whatever
//! makes them: [`Frames`] adapts any iterator of decoded frames (an image
//! directory, a renderer) and `seadock-io` implements it for video files,
//! streams and devices, whose frames also carry [`FrameTiming`] and whose
//! pairing is counted in [`SourceCounters`].

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use image::RgbImage;

use crate::camera::{Side, StereoRig};
use crate::error::{ConfigError, Result};
use crate::geometry::MarkerPose;
use crate::vision::load_image;

/// The file extensions of the images a directory is searched for
/// (compared without regard to case).
pub const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// What is wrong with a stereo sequence.
#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    /// A directory could not be listed.
    #[error("{} images {}: {source}", side_name(*side), path.display())]
    ReadDir {
        /// Which camera's images.
        side: Side,
        /// The directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A side has no PNG or JPEG image.
    #[error("{} images {searched}: no PNG or JPEG images", side_name(*side))]
    NoImages {
        /// Which camera's images.
        side: Side,
        /// What was searched: the directory, or how many paths were given.
        searched: String,
    },
    /// The two sides have different numbers of images.
    #[error("{right} right images, but {left} left images")]
    CountMismatch {
        /// Left images.
        left: usize,
        /// Right images.
        right: usize,
    },
    /// The frame rate is not a positive number.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// One camera's images.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageSource {
    /// The PNG and JPEG files of a directory.
    Directory(PathBuf),
    /// The PNG and JPEG files among these paths (others are skipped).
    Paths(Vec<PathBuf>),
}

impl ImageSource {
    /// The source's image files, sorted by file name (then by whole path, so
    /// that equal names from different directories keep one order).
    fn images(&self, side: Side) -> Result<Vec<PathBuf>, SequenceError> {
        let is_image = |p: &Path| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| e.eq_ignore_ascii_case(x)))
        };
        let (mut files, searched): (Vec<PathBuf>, String) = match self {
            ImageSource::Directory(dir) => {
                let read_err = |source| SequenceError::ReadDir {
                    side,
                    path: dir.clone(),
                    source,
                };
                let files = std::fs::read_dir(dir)
                    .map_err(read_err)?
                    .filter_map(|entry| entry.ok().map(|e| e.path()))
                    .filter(|p| is_image(p))
                    .collect();
                (files, dir.display().to_string())
            }
            ImageSource::Paths(paths) => (
                paths.iter().filter(|p| is_image(p)).cloned().collect(),
                format!("among {} paths", paths.len()),
            ),
        };
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()).then_with(|| a.cmp(b)));
        if files.is_empty() {
            return Err(SequenceError::NoImages { side, searched });
        }
        Ok(files)
    }
}

/// One frame of a sequence as files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePaths<'a> {
    /// 0-based frame index.
    pub index: usize,
    /// The frame's time, seconds (`index / fps`).
    pub t_s: f64,
    /// The left camera's image.
    pub left: &'a Path,
    /// The right camera's image.
    pub right: &'a Path,
}

/// One frame of a sequence, decoded: what a tracker consumes.
#[derive(Debug, Clone)]
pub struct SequenceFrame {
    /// 0-based frame index.
    pub index: usize,
    /// The frame's time, seconds.
    pub t_s: f64,
    /// The left camera's raw image.
    pub left: RgbImage,
    /// The right camera's raw image.
    pub right: RgbImage,
    /// The marker's true pose (Σ_M in Σ_H) where the source knows it (a
    /// rendered sequence); `None` for recorded images.
    pub truth: Option<MarkerPose>,
}

/// Left and right images paired by position, at a frame rate.
///
/// ```
/// use seadock_core::sequence::{ImageSource, SequenceError, StereoSequence};
/// let dir = std::env::temp_dir().join(format!("seadock-seq-doc-{}", std::process::id()));
/// for side in ["left", "right"] {
///     std::fs::create_dir_all(dir.join(side)).unwrap();
///     for name in ["b.png", "a.png", "notes.txt"] {
///         std::fs::write(dir.join(side).join(name), b"").unwrap();
///     }
/// }
/// let left = ImageSource::Directory(dir.join("left"));
/// let seq = StereoSequence::new(&left, &ImageSource::Directory(dir.join("right")), 10.0).unwrap();
/// let frames: Vec<_> = seq.iter().collect();
/// assert_eq!(frames.len(), 2);
/// assert!(frames[0].left.ends_with("left/a.png") && frames[1].right.ends_with("right/b.png"));
/// assert_eq!(frames[1].t_s, 0.1);
/// // One right image for two left ones is refused.
/// let one = ImageSource::Paths(vec![dir.join("right/a.png")]);
/// let err = StereoSequence::new(&left, &one, 10.0).unwrap_err();
/// assert!(matches!(err, SequenceError::CountMismatch { left: 2, right: 1 }));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct StereoSequence {
    pairs: Vec<(PathBuf, PathBuf)>,
    fps: f64,
}

impl StereoSequence {
    /// The images of `left` and `right`, each sorted by file name and paired
    /// by position, `fps` frames per second.
    pub fn new(left: &ImageSource, right: &ImageSource, fps: f64) -> Result<Self, SequenceError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(
                ConfigError::new("fps", format!("{fps}: must be a positive frame rate")).into(),
            );
        }
        let left = left.images(Side::Left)?;
        let right = right.images(Side::Right)?;
        if left.len() != right.len() {
            return Err(SequenceError::CountMismatch {
                left: left.len(),
                right: right.len(),
            });
        }
        Ok(StereoSequence {
            pairs: left.into_iter().zip(right).collect(),
            fps,
        })
    }

    /// The number of frames (never zero).
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether the sequence has no frame: never, since empty sides are refused.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The frames as paths, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = FramePaths<'_>> + '_ {
        self.pairs
            .iter()
            .enumerate()
            .map(|(index, (left, right))| FramePaths {
                index,
                t_s: index as f64 / self.fps,
                left,
                right,
            })
    }

    /// The frames decoded, in order, each image checked against its camera
    /// in `rig` (size, colour); a frame that cannot be read is an error
    /// naming its file.
    pub fn decode(
        &self,
        rig: &StereoRig,
    ) -> impl ExactSizeIterator<Item = Result<SequenceFrame>> + '_ {
        let size = |s: Side| Some((rig.camera(s).width(), rig.camera(s).height()));
        let (left_size, right_size) = (size(Side::Left), size(Side::Right));
        self.iter().map(move |f| {
            Ok(SequenceFrame {
                index: f.index,
                t_s: f.t_s,
                left: load_image(f.left, left_size)?,
                right: load_image(f.right, right_size)?,
                truth: None,
            })
        })
    }
}

/// When a frame became available, for latency: capture → decoded → pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTiming {
    /// When the pair was handed to the tracker (both images decoded).
    pub decoded: Instant,
    /// From the frame's capture to `decoded`, where the source knows the
    /// capture time on this machine's clock (a live stream or device);
    /// `None` for a recording, whose capture clock is not ours.
    pub capture_to_decoded: Option<Duration>,
}

/// One frame from a [`FrameSource`], with its timing where the source has one.
#[derive(Debug, Clone)]
pub struct SourcedFrame {
    /// The decoded pair.
    pub frame: SequenceFrame,
    /// When it was captured and decoded; `None` for sources with no clock
    /// of their own (images on disk, a renderer).
    pub timing: Option<FrameTiming>,
}

/// What a source left out: frames that found no partner within the pairing
/// tolerance, and frames dropped to keep a live source's latency bounded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SourceCounters {
    /// Left frames with no right frame within the tolerance.
    pub unpaired_left: u64,
    /// Right frames with no left frame within the tolerance.
    pub unpaired_right: u64,
    /// Frames (of either camera) skipped because newer ones had arrived.
    pub dropped: u64,
}

/// Where a tracker's stereo frames come from, one at a time.
pub trait FrameSource {
    /// What can go wrong reading a frame.
    type Error;

    /// The next frame, `None` at the end of the source.
    fn next_frame(&mut self) -> Option<Result<SourcedFrame, Self::Error>>;

    /// The number of frames still to come, where it is known.
    fn remaining(&self) -> Option<usize>;

    /// Unpaired and dropped frames so far.
    fn counters(&self) -> SourceCounters {
        SourceCounters::default()
    }
}

/// Any iterator of decoded frames (a [`StereoSequence::decode`], a renderer)
/// as a [`FrameSource`] without timing or losses.
///
/// ```
/// use seadock_core::sequence::{FrameSource, Frames, SequenceFrame};
/// let frame = |index| Ok::<_, ()>(SequenceFrame {
///     index, t_s: 0.0, left: Default::default(), right: Default::default(), truth: None,
/// });
/// let mut source = Frames::new((0..2).map(frame));
/// assert_eq!(source.remaining(), Some(2));
/// assert_eq!(source.next_frame().unwrap().unwrap().frame.index, 0);
/// assert!(source.next_frame().unwrap().unwrap().timing.is_none());
/// assert!(source.next_frame().is_none());
/// ```
pub struct Frames<I>(I);

impl<I> Frames<I> {
    /// The frames of `frames`.
    pub fn new(frames: I) -> Self {
        Frames(frames)
    }
}

impl<I, E> FrameSource for Frames<I>
where
    I: ExactSizeIterator<Item = Result<SequenceFrame, E>>,
{
    type Error = E;

    fn next_frame(&mut self) -> Option<Result<SourcedFrame, E>> {
        self.0.next().map(|f| {
            f.map(|frame| SourcedFrame {
                frame,
                timing: None,
            })
        })
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(dir: &Path, names: &[&str]) {
        std::fs::create_dir_all(dir).unwrap();
        for n in names {
            std::fs::write(dir.join(n), b"").unwrap();
        }
    }

    #[test]
    fn directories_are_sorted_by_file_name_and_filtered_to_images() {
        let dir = tempfile::tempdir().unwrap();
        touch(
            &dir.path().join("l"),
            &["010.png", "002.JPG", "001.jpeg", "readme.md"],
        );
        std::fs::create_dir(dir.path().join("l/sub.png")).unwrap();
        touch(&dir.path().join("r"), &["c.png", "a.png", "b.png"]);
        let seq = StereoSequence::new(
            &ImageSource::Directory(dir.path().join("l")),
            &ImageSource::Directory(dir.path().join("r")),
            30.0,
        )
        .unwrap();
        let names: Vec<_> = seq
            .iter()
            .map(|f| {
                let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
                (f.index, name(f.left), name(f.right))
            })
            .collect();
        assert_eq!(
            names,
            [
                (0, "001.jpeg".into(), "a.png".into()),
                (1, "002.JPG".into(), "b.png".into()),
                (2, "010.png".into(), "c.png".into())
            ]
        );
        assert_eq!(seq.len(), 3);
        assert!(!seq.is_empty());
        assert!((seq.iter().last().unwrap().t_s - 2.0 / 30.0).abs() < 1e-15);
    }

    #[test]
    fn path_lists_sort_by_file_name_across_directories() {
        let dir = tempfile::tempdir().unwrap();
        touch(&dir.path().join("x"), &["2.png"]);
        touch(&dir.path().join("y"), &["1.png", "3.png"]);
        let p = |s: &str| dir.path().join(s);
        let paths = vec![p("y/3.png"), p("x/2.png"), p("y/1.png"), p("y/missing.png")];
        let seq = StereoSequence::new(
            &ImageSource::Paths(paths.clone()),
            &ImageSource::Paths(paths),
            30.0,
        )
        .unwrap();
        let left: Vec<_> = seq.iter().map(|f| f.left.to_path_buf()).collect();
        assert_eq!(left, [p("y/1.png"), p("x/2.png"), p("y/3.png")]);
    }

    #[test]
    fn empty_sides_missing_directories_and_unequal_counts_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        touch(&dir.path().join("two"), &["a.png", "b.png"]);
        touch(&dir.path().join("none"), &["a.txt"]);
        let src = |s: &str| ImageSource::Directory(dir.path().join(s));
        let err = StereoSequence::new(&src("two"), &src("none"), 30.0).unwrap_err();
        assert!(
            matches!(&err, SequenceError::NoImages { side: Side::Right, searched } if searched.ends_with("none")),
            "{err}"
        );
        let err = StereoSequence::new(&ImageSource::Paths(vec![]), &src("two"), 30.0).unwrap_err();
        assert!(matches!(
            err,
            SequenceError::NoImages {
                side: Side::Left,
                ..
            }
        ));
        assert_eq!(
            err.to_string(),
            "left images among 0 paths: no PNG or JPEG images"
        );
        let err = StereoSequence::new(&src("two"), &src("gone"), 30.0).unwrap_err();
        assert!(
            matches!(
                err,
                SequenceError::ReadDir {
                    side: Side::Right,
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("gone"));
        let one = ImageSource::Paths(vec![dir.path().join("two/a.png")]);
        let err = StereoSequence::new(&one, &src("two"), 30.0).unwrap_err();
        assert!(matches!(
            err,
            SequenceError::CountMismatch { left: 1, right: 2 }
        ));
        for fps in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = StereoSequence::new(&src("two"), &src("two"), fps).unwrap_err();
            assert!(matches!(
                err,
                SequenceError::Config(ConfigError { field: "fps", .. })
            ));
        }
    }

    #[test]
    fn decoding_checks_each_image_and_names_the_bad_file() {
        let dir = tempfile::tempdir().unwrap();
        let rig = StereoRig::paper();
        for side in ["l", "r"] {
            std::fs::create_dir(dir.path().join(side)).unwrap();
            RgbImage::new(640, 480)
                .save(dir.path().join(side).join("0.png"))
                .unwrap();
        }
        RgbImage::new(320, 240)
            .save(dir.path().join("r/1.png"))
            .unwrap();
        RgbImage::new(640, 480)
            .save(dir.path().join("l/1.png"))
            .unwrap();
        let seq = StereoSequence::new(
            &ImageSource::Directory(dir.path().join("l")),
            &ImageSource::Directory(dir.path().join("r")),
            30.0,
        )
        .unwrap();
        let mut frames = seq.decode(&rig);
        assert_eq!(frames.len(), 2);
        let first = frames.next().unwrap().unwrap();
        assert_eq!((first.index, first.t_s), (0, 0.0));
        assert!(first.truth.is_none());
        assert_eq!(first.left.dimensions(), (640, 480));
        let err = frames.next().unwrap().unwrap_err().to_string();
        assert!(err.contains("1.png") && err.contains("320x240"), "{err}");
        assert!(frames.next().is_none());
    }
}
