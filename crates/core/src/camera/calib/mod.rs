//! Stereo calibration files: OpenCV `FileStorage` YAML, ROS `camera_info` YAML
//! and seadock's own TOML rig file, recognised from their content.

mod opencv;
mod rig_file;
mod ros;
mod yaml;

use std::path::{Path, PathBuf};

pub use rig_file::rig_to_toml;

use super::StereoRig;
use crate::error::{Error, Result, read_text};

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
pub fn load_calibration(paths: &[PathBuf]) -> Result<StereoRig> {
    let texts = paths
        .iter()
        .map(|p| read_text(p).map(|t| (p.as_path(), t)))
        .collect::<Result<Vec<_>>>()?;
    let borrowed: Vec<(&Path, &str)> = texts.iter().map(|(p, t)| (*p, t.as_str())).collect();
    parse_calibration(&borrowed)
}

/// Parses calibration text already read from `(path, text)` pairs; the paths
/// only name the files in errors.
pub fn parse_calibration(files: &[(&Path, &str)]) -> Result<StereoRig> {
    let joined = || -> PathBuf {
        files
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" + ")
            .into()
    };
    if files.is_empty() || files.len() > 2 {
        return Err(Error::parameter(
            "--calib",
            format!(
                "give one calibration file or two (left, then right), not {}",
                files.len()
            ),
        ));
    }
    let formats = files
        .iter()
        .map(|(path, text)| detect(path, text))
        .collect::<Result<Vec<_>>>()?;
    match (formats.as_slice(), files) {
        ([CalibrationFormat::Seadock], [(path, text)]) => rig_file::parse(path, text),
        ([CalibrationFormat::OpenCv], [one]) => opencv::parse(&[*one]),
        ([CalibrationFormat::OpenCv, CalibrationFormat::OpenCv], [a, b]) => {
            opencv::parse(&[*a, *b])
        }
        ([CalibrationFormat::Ros, CalibrationFormat::Ros], [left, right]) => {
            ros::parse(*left, *right)
        }
        ([CalibrationFormat::Ros], [(path, _)]) => Err(Error::calibration(
            path,
            "a ROS camera_info file describes one camera: give --calib twice, left file then right file",
        )),
        _ => Err(Error::calibration(
            joined(),
            format!(
                "cannot combine these formats ({formats:?}): give one OpenCV or seadock file, or two ROS files"
            ),
        )),
    }
}

/// Recognises a calibration file's format from its content.
fn detect(path: &Path, text: &str) -> Result<CalibrationFormat> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if trimmed.starts_with("%YAML") || text.contains("!!opencv-matrix") {
        return Ok(CalibrationFormat::OpenCv);
    }
    if let Ok(table) = text.parse::<toml::Table>()
        && (table.contains_key("left") || table.contains_key("right"))
    {
        return Ok(CalibrationFormat::Seadock);
    }
    let doc = yaml::load(path, text).map_err(|e| {
        let why = match e {
            Error::Calibration { message, .. } => message,
            other => other.to_string(),
        };
        Error::calibration(
            path,
            format!("not OpenCV FileStorage YAML, ROS camera_info YAML or a seadock TOML rig file ({why})"),
        )
    })?;
    if yaml::has_any(&doc, &["camera_matrix"])
        && yaml::has_any(&doc, &["distortion_model", "projection_matrix"])
    {
        Ok(CalibrationFormat::Ros)
    } else if yaml::has_any(&doc, opencv::LEFT_MATRIX_KEYS) || yaml::has_any(&doc, &["R", "T"]) {
        Ok(CalibrationFormat::OpenCv)
    } else {
        Err(Error::calibration(
            path,
            "not OpenCV FileStorage YAML (no M1/K1/cameraMatrix1), ROS camera_info YAML (no camera_matrix) or a seadock TOML rig file (no [left] table)",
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
        assert!(msg.starts_with("calibration junk.yml:"), "{msg}");
        assert!(!msg.contains('\n'));
        let err = parse_calibration(&[(Path::new("other.yml"), "foo: 1\nbar: 2\n")]).unwrap_err();
        assert!(err.to_string().contains("other.yml"));
    }
}
