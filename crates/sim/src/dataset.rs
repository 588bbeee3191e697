//! Rendered datasets on disk: the layout that `seadock render` writes and
//! `seadock track` and the tests read.
//!
//! ```text
//! DIR/left/000000.png …    the left camera's images, one per frame
//! DIR/right/000000.png …   the right camera's
//! DIR/truth.jsonl          one TruthRecord per frame: pose of Σ_M in Σ_H and
//!                          ball centres in the left camera's optical frame
//! DIR/rig.toml             the rig rendered for (seadock's rig file)
//! DIR/marker.toml          the marker rendered
//! ```
//!
//! Every frame is flushed as it is written, so an interrupted run leaves a
//! dataset of the frames done.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use seadock_core::camera::{StereoRig, rig_to_toml};
use seadock_core::marker::MarkerModel;
use seadock_core::report::TruthRecord;
use seadock_core::sequence::SequenceFrame;

use crate::frames::{PlannedFrame, RenderedSequence};
use crate::randomize::{SceneRandomizer, SceneRecord};
use crate::render::{RenderError, RenderOptions, Renderer};
use crate::water::Medium;

/// The directory of the left camera's images.
pub const LEFT_DIR: &str = "left";
/// The directory of the right camera's images.
pub const RIGHT_DIR: &str = "right";
/// The ground-truth file, JSON lines.
pub const TRUTH_FILE: &str = "truth.jsonl";
/// The rig file.
pub const RIG_FILE: &str = "rig.toml";
/// The marker file.
pub const MARKER_FILE: &str = "marker.toml";

/// The file name of frame `frame`'s images: six digits and `.png`, so that
/// sorting by name is sorting by frame.
///
/// ```
/// assert_eq!(seadock_sim::dataset::image_name(42), "000042.png");
/// ```
pub fn image_name(frame: usize) -> String {
    format!("{frame:06}.png")
}

/// What can go wrong writing a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A directory or file could not be created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The directory or file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An image could not be encoded or saved.
    #[error("{}: {message}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What the encoder said.
        message: String,
    },
    /// A random scene could not be rendered.
    #[error("frame {frame}: {source}")]
    Render {
        /// The frame's index in its sequence.
        frame: usize,
        /// What went wrong.
        source: RenderError,
    },
    /// A frame without a true pose was given: a dataset records each
    /// frame's ground truth.
    #[error("frame {frame}: no true pose to record")]
    NoTruth {
        /// The frame's index in its sequence.
        frame: usize,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes a dataset frame by frame.
///
/// ```
/// use seadock_core::{camera::StereoRig, marker::MarkerModel};
/// use seadock_sim::dataset::{DatasetWriter, TRUTH_FILE};
/// use seadock_sim::{Motion, RenderOptions, RenderedSequence, Renderer, SceneConfig, Trajectory};
/// let dir = std::env::temp_dir().join(format!("seadock-dataset-doc-{}", std::process::id()));
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let motion = Motion::Trajectory { trajectory: Trajectory::Approach, frames: std::num::NonZeroUsize::new(2) };
/// let planned = motion.frames(30.0, 0, &rig, &marker).unwrap();
/// let mut writer = DatasetWriter::create(&dir, &rig, &marker).unwrap();
/// let renderer = Renderer::new(rig, marker, &SceneConfig::default());
/// for frame in RenderedSequence::new(&renderer, planned, RenderOptions::default(), 0) {
///     writer.write_frame(&frame, true).unwrap();
/// }
/// assert_eq!(writer.frames(), 2);
/// assert!(dir.join("right/000001.png").is_file());
/// assert_eq!(std::fs::read_to_string(dir.join(TRUTH_FILE)).unwrap().lines().count(), 2);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub struct DatasetWriter {
    dir: PathBuf,
    rig: StereoRig,
    marker: MarkerModel,
    truth_path: PathBuf,
    truth: BufWriter<File>,
    frames: usize,
}

impl DatasetWriter {
    /// Creates the dataset's directories (and `dir` itself if need be) and
    /// writes its rig and marker files; the truth file starts empty.
    pub fn create(dir: &Path, rig: &StereoRig, marker: &MarkerModel) -> Result<Self, DatasetError> {
        for side in [LEFT_DIR, RIGHT_DIR] {
            let d = dir.join(side);
            std::fs::create_dir_all(&d).map_err(io_error(&d))?;
        }
        for (name, text) in [
            (RIG_FILE, rig_to_toml(rig, "rendered")),
            (MARKER_FILE, marker.to_toml()),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(io_error(&path))?;
        }
        let truth_path = dir.join(TRUTH_FILE);
        let truth = BufWriter::new(File::create(&truth_path).map_err(io_error(&truth_path))?);
        Ok(DatasetWriter {
            dir: dir.to_path_buf(),
            rig: rig.clone(),
            marker: marker.clone(),
            truth_path,
            truth,
            frames: 0,
        })
    }

    /// Writes one frame, numbered by the frames written before it: its two
    /// images and its truth line, which says whether the marker was in the
    /// scene (`marker_visible`; false for negative examples).
    pub fn write_frame(
        &mut self,
        frame: &SequenceFrame,
        marker_visible: bool,
    ) -> Result<(), DatasetError> {
        self.write(frame, marker_visible, None)
    }

    /// [`write_frame`](Self::write_frame) for a random scene: its truth line
    /// also has the fields of `scene` (its seed, objects, occlusion).
    pub fn write_frame_with_scene(
        &mut self,
        frame: &SequenceFrame,
        marker_visible: bool,
        scene: &SceneRecord,
    ) -> Result<(), DatasetError> {
        self.write(frame, marker_visible, Some(scene))
    }

    fn write(
        &mut self,
        frame: &SequenceFrame,
        marker_visible: bool,
        scene: Option<&SceneRecord>,
    ) -> Result<(), DatasetError> {
        let pose = frame
            .truth
            .ok_or(DatasetError::NoTruth { frame: frame.index })?;
        let index = self.frames;
        for (side, image) in [(LEFT_DIR, &frame.left), (RIGHT_DIR, &frame.right)] {
            let path = self.dir.join(side).join(image_name(index));
            image.save(&path).map_err(|e| DatasetError::Image {
                message: e.to_string(),
                path,
            })?;
        }
        let record = TruthRecord::at_pose(
            index,
            frame.t_s,
            marker_visible,
            &self.rig,
            &self.marker,
            &pose,
        );
        /// A truth record with a scene's fields after its own.
        #[derive(serde::Serialize)]
        struct WithScene<'a> {
            #[serde(flatten)]
            truth: &'a TruthRecord,
            #[serde(flatten)]
            scene: &'a SceneRecord,
        }
        match scene {
            Some(scene) => serde_json::to_writer(
                &mut self.truth,
                &WithScene {
                    truth: &record,
                    scene,
                },
            ),
            None => serde_json::to_writer(&mut self.truth, &record),
        }
        .map_err(std::io::Error::from)
        .and_then(|_| writeln!(self.truth))
        .and_then(|_| self.truth.flush())
        .map_err(io_error(&self.truth_path))?;
        self.frames += 1;
        Ok(())
    }

    /// The frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }
}

/// Renders every frame of `sequence` into a new dataset in `dir`, calling
/// `on_frame` with each frame's index once it is on disk; the number of
/// frames written. The truth says the marker is visible as the sequence's
/// options render it.
pub fn write_dataset<M: Medium>(
    dir: &Path,
    sequence: RenderedSequence<'_, M>,
    mut on_frame: impl FnMut(usize),
) -> Result<usize, DatasetError> {
    let renderer = sequence.renderer();
    let visible = sequence.options().show_marker;
    let mut writer = DatasetWriter::create(dir, renderer.rig(), renderer.marker())?;
    for frame in sequence {
        writer.write_frame(&frame, visible)?;
        on_frame(frame.index);
    }
    Ok(writer.frames())
}

/// Renders `frames` into a new dataset in `dir`, each in its own random
/// scene: frame `i`'s scene is drawn by `randomizer` from `seed + i` and its
/// noise from `seed + i` too, as [`RenderedSequence`] does; its truth line
/// records the scene ([`SceneRecord`]). `on_frame` is called with each
/// frame's index once it is on disk; returns the number of frames written.
pub fn write_random_dataset<M: Medium>(
    dir: &Path,
    renderer: &Renderer<M>,
    randomizer: &SceneRandomizer,
    frames: &[PlannedFrame],
    options: &RenderOptions,
    seed: u64,
    mut on_frame: impl FnMut(usize),
) -> Result<usize, DatasetError> {
    let (rig, marker) = (renderer.rig(), renderer.marker());
    let mut writer = DatasetWriter::create(dir, rig, marker)?;
    for (index, planned) in frames.iter().enumerate() {
        let frame_seed = seed.wrapping_add(index as u64);
        let scene = randomizer.scene(frame_seed, &planned.pose, rig, marker);
        let pair = renderer
            .render_scene(&planned.pose, options, &scene.frame, frame_seed)
            .map_err(|source| DatasetError::Render {
                frame: index,
                source,
            })?;
        let hidden = if options.show_marker {
            renderer.occluded_fraction(&planned.pose, &scene.frame)
        } else {
            vec![0.0; marker.balls().len()]
        };
        let frame = SequenceFrame {
            index,
            t_s: planned.t_s,
            left: pair.left,
            right: pair.right,
            truth: Some(planned.pose),
        };
        writer.write_frame_with_scene(
            &frame,
            options.show_marker,
            &scene.record(marker, &hidden),
        )?;
        on_frame(index);
    }
    Ok(writer.frames())
}

#[cfg(test)]
mod tests {
    use std::num::NonZeroUsize;

    use super::*;
    use crate::{Motion, PoseSampler, RenderOptions, Renderer, SceneConfig};

    fn renderer() -> Renderer {
        Renderer::new(
            StereoRig::paper(),
            MarkerModel::default(),
            &SceneConfig::default(),
        )
    }

    fn random(n: usize, renderer: &Renderer) -> Vec<crate::PlannedFrame> {
        Motion::Random {
            count: NonZeroUsize::new(n).unwrap(),
            sampler: PoseSampler::default(),
        }
        .frames(30.0, 7, renderer.rig(), renderer.marker())
        .unwrap()
    }

    #[test]
    fn a_dataset_has_the_layout_and_the_truth_of_every_frame() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("set");
        let r = renderer();
        let planned = random(3, &r);
        let options = RenderOptions {
            show_marker: false,
            ..RenderOptions::default()
        };
        let mut seen = Vec::new();
        let sequence = RenderedSequence::new(&r, planned.clone(), options, 7);
        let n = write_dataset(&out, sequence, |i| seen.push(i)).unwrap();
        assert_eq!((n, seen), (3, vec![0, 1, 2]));
        for side in [LEFT_DIR, RIGHT_DIR] {
            let mut names: Vec<_> = std::fs::read_dir(out.join(side))
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            names.sort();
            assert_eq!(names, ["000000.png", "000001.png", "000002.png"]);
        }
        let rig = seadock_core::camera::load_calibration(&[out.join(RIG_FILE)]).unwrap();
        assert_eq!(rig.baseline_mm(), r.rig().baseline_mm());
        let marker = MarkerModel::load(&out.join(MARKER_FILE)).unwrap();
        assert_eq!(marker.balls().len(), 3);
        let truth: Vec<TruthRecord> = std::fs::read_to_string(out.join(TRUTH_FILE))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(truth.len(), 3);
        for (i, (t, p)) in truth.iter().zip(&planned).enumerate() {
            let expected = TruthRecord::at_pose(i, p.t_s, false, r.rig(), r.marker(), &p.pose);
            assert_eq!(t, &expected);
        }
        // The images are the sequence's: seed 7 + frame index.
        let left1 = image::open(out.join(LEFT_DIR).join(image_name(1)))
            .unwrap()
            .to_rgb8();
        assert_eq!(left1, r.render(&planned[1].pose, &options, 8).left);
    }

    #[test]
    fn a_random_dataset_records_each_scene_after_the_usual_truth() {
        let dir = tempfile::tempdir().unwrap();
        let r = renderer();
        let planned = random(2, &r);
        let randomizer = SceneRandomizer::new(SceneConfig::default());
        let options = RenderOptions::default();
        let n = write_random_dataset(dir.path(), &r, &randomizer, &planned, &options, 3, |_| {})
            .unwrap();
        assert_eq!(n, 2);
        let lines: Vec<serde_json::Value> = std::fs::read_to_string(dir.path().join(TRUTH_FILE))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        for (i, line) in lines.iter().enumerate() {
            let truth: TruthRecord = serde_json::from_value(line.clone()).unwrap();
            let p = &planned[i];
            assert_eq!(
                truth,
                TruthRecord::at_pose(i, p.t_s, true, r.rig(), r.marker(), &p.pose)
            );
            assert_eq!(line["scene_seed"], 3 + i as u64);
            assert_eq!(line["occlusion"].as_array().unwrap().len(), 3);
        }
        let scene = randomizer.scene(4, &planned[1].pose, r.rig(), r.marker());
        let again = r
            .render_scene(&planned[1].pose, &options, &scene.frame, 4)
            .unwrap();
        let left1 = image::open(dir.path().join(LEFT_DIR).join(image_name(1)))
            .unwrap()
            .to_rgb8();
        assert_eq!(left1, again.left);
    }

    #[test]
    fn frames_without_truth_and_unwritable_directories_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("file");
        std::fs::write(&blocker, "not a directory").unwrap();
        let r = renderer();
        let err = DatasetWriter::create(&blocker, r.rig(), r.marker())
            .err()
            .unwrap();
        assert!(matches!(&err, DatasetError::Io { path, .. } if path.starts_with(&blocker)));
        let mut writer =
            DatasetWriter::create(&dir.path().join("ok"), r.rig(), r.marker()).unwrap();
        let frame = SequenceFrame {
            index: 4,
            t_s: 0.0,
            left: image::RgbImage::new(2, 2),
            right: image::RgbImage::new(2, 2),
            truth: None,
        };
        let err = writer.write_frame(&frame, true).unwrap_err();
        assert!(matches!(err, DatasetError::NoTruth { frame: 4 }));
        assert_eq!(writer.frames(), 0);
    }
}
