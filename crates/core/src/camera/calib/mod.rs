//! Stereo calibration files: OpenCV `FileStorage` YAML, ROS `camera_info` YAML
//! and seadock's own TOML rig file, recognised from their content.

mod opencv;
mod rig_file;
mod ros;
mod yaml;

use std::path::{Path, PathBuf};

pub use rig_file::rig_to_toml;

use super::StereoRig;
use crate::error::{CalibrationError, CalibrationProblem, Result, read_text};

/// The calibration formats seadock reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationFormat {
    /// OpenCV `FileStorage` YAML as written after `stereoCalibrate` (one file,
    /// or intrinsics and extrinsics in two).
    OpenCv,
    /// ROS `camera_info` YAML, one file per camera (left, then right).
    Ros,
    /// seadock's TOML rig file describing both cameras.
    Seadock,
}

/// Loads a stereo rig from one calibration file describing both cameras, or
/// from two files (left, then right; or OpenCV intrinsics, then extrinsics).
///
/// Fails with [`crate::Error::Io`] naming a file that cannot be read, and
/// otherwise as [`parse_calibration`] does.
pub fn load_calibration(paths: &[PathBuf]) -> Result<StereoRig> {
    let texts = paths
        .iter()
        .map(|p| read_text(p).map(|t| (p.as_path(), t)))
        .collect::<Result<Vec<_>>>()?;
    let borrowed: Vec<(&Path, &str)> = texts.iter().map(|(p, t)| (*p, t.as_str())).collect();
    Ok(parse_calibration(&borrowed)?)
}

/// Parses calibration text already read from `(path, text)` pairs; the paths
/// only name the files in errors.
///
/// ```
/// use std::path::Path;
/// use seadock_core::camera::{Side, parse_calibration};
/// use seadock_core::error::CalibrationProblem;
///
/// let ros_left = "image_width: 640\nimage_height: 480\n\
///     camera_matrix: {rows: 3, cols: 3, data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]}\n\
///     distortion_model: plumb_bob\n\
///     projection_matrix: {rows: 3, cols: 4, data: [600, 0, 319.5, 0, 0, 600, 239.5, 0, 0, 0, 1, 0]}\n";
/// // The right camera's projection matrix carries -fx · baseline (metres).
/// let ros_right = ros_left.replace("319.5, 0, 0, 600", "319.5, -106.8, 0, 600");
/// let rig = parse_calibration(&[
///     (Path::new("left.yaml"), ros_left),
///     (Path::new("right.yaml"), &ros_right),
/// ])?;
/// assert_eq!(rig.camera(Side::Left).width(), 640);
/// assert!((rig.baseline_mm() - 178.0).abs() < 1e-9);
///
/// // One ROS file describes one camera: the error names the file.
/// let err = parse_calibration(&[(Path::new("left.yaml"), ros_left)]).unwrap_err();
/// assert_eq!(err.problem, CalibrationProblem::SingleCamera);
/// assert!(err.to_string().starts_with("calibration left.yaml: "));
/// # Ok::<(), seadock_core::error::CalibrationError>(())
/// ```
pub fn parse_calibration(files: &[(&Path, &str)]) -> Result<StereoRig, CalibrationError> {
    let all = || {
        files
            .iter()
            .map(|(p, _)| p.to_path_buf())
            .collect::<Vec<_>>()
    };
    if files.is_empty() || files.len() > 2 {
        return Err(CalibrationError {
            files: all(),
            key: None,
            problem: CalibrationProblem::FileCount(files.len()),
        });
    }
    let formats = files
        .iter()
        .map(|(path, text)| detect(path, text))
        .collect::<Result<Vec<_>, _>>()?;
    match (formats.as_slice(), files) {
        ([CalibrationFormat::Seadock], [(path, text)]) => rig_file::parse(path, text),
        ([CalibrationFormat::OpenCv], [one]) => opencv::parse(&[*one]),
        ([CalibrationFormat::OpenCv, CalibrationFormat::OpenCv], [a, b]) => {
            opencv::parse(&[*a, *b])
        }
        ([CalibrationFormat::Ros, CalibrationFormat::Ros], [left, right]) => {
            ros::parse(*left, *right)
        }
        ([CalibrationFormat::Ros], [(path, _)]) => Err(CalibrationError::file(
            path,
            CalibrationProblem::SingleCamera,
        )),
        _ => Err(CalibrationError {
            files: all(),
            key: None,
            problem: CalibrationProblem::Combination(formats),
        }),
    }
}

/// Recognises a calibration file's format from its content.
fn detect(path: &Path, text: &str) -> Result<CalibrationFormat, CalibrationError> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if trimmed.starts_with("%YAML") || text.contains("!!opencv-matrix") {
        return Ok(CalibrationFormat::OpenCv);
    }
    if let Ok(table) = text.parse::<toml::Table>()
        && (table.contains_key("left") || table.contains_key("right"))
    {
        return Ok(CalibrationFormat::Seadock);
    }
    let unrecognised =
        |why: String| CalibrationError::file(path, CalibrationProblem::Unrecognised { why });
    let doc = yaml::load(path, text).map_err(|e| unrecognised(e.problem.to_string()))?;
    if yaml::has_any(&doc, &["camera_matrix"])
        && yaml::has_any(&doc, &["distortion_model", "projection_matrix"])
    {
        Ok(CalibrationFormat::Ros)
    } else if yaml::has_any(&doc, opencv::LEFT_MATRIX_KEYS) || yaml::has_any(&doc, &["R", "T"]) {
        Ok(CalibrationFormat::OpenCv)
    } else {
        Err(unrecognised(
            "no M1/K1/cameraMatrix1, no camera_matrix, no [left] table".into(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_rejected_with_the_file_named() {
        let err = parse_calibration(&[(Path::new("junk.yml"), "hello: [unclosed")]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("calibration junk.yml: not OpenCV"), "{msg}");
        assert!(
            msg.contains("malformed YAML") && !msg.contains('\n'),
            "{msg}"
        );
        let err = parse_calibration(&[(Path::new("other.yml"), "foo: 1\nbar: 2\n")]).unwrap_err();
        assert!(
            matches!(err.problem, CalibrationProblem::Unrecognised { .. }),
            "{err}"
        );
        assert_eq!(err.files, [PathBuf::from("other.yml")]);
    }

    #[test]
    fn one_or_two_files_only() {
        for n in [0, 3] {
            let files = vec![(Path::new("a.toml"), ""); n];
            let err = parse_calibration(&files).unwrap_err();
            assert_eq!(err.problem, CalibrationProblem::FileCount(n));
        }
    }
}
