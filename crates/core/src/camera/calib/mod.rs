//! Stereo calibration files: OpenCV `FileStorage` YAML, ROS `camera_info` YAML
//! and seadock's own TOML rig file, recognised from their content.

mod opencv;
mod rig_file;
mod ros;
mod yaml;

use std::path::{Path, PathBuf};

pub use rig_file::rig_to_toml;

use super::{Distortion, Side, StereoRig};
use crate::error::{CalibrationError, CalibrationProblem, Result, read_text, toml_error};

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

impl std::fmt::Display for CalibrationFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CalibrationFormat::OpenCv => "OpenCV FileStorage YAML",
            CalibrationFormat::Ros => "ROS camera_info",
            CalibrationFormat::Seadock => "seadock TOML",
        })
    }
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
    let rig = match (formats.as_slice(), files) {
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
    }?;
    plausible(&rig).map_err(|problem| CalibrationError {
        files: all(),
        key: None,
        problem: CalibrationProblem::Invalid(problem),
    })?;
    Ok(rig)
}

/// Baselines seadock takes, millimetres: below 1 mm a rig's translation was
/// almost surely written in metres (OpenCV's `T` is in the units of the
/// pattern's square size), above 10 m no vehicle carries it (in
/// micrometres, or a typo).
const BASELINE_MM: std::ops::RangeInclusive<f64> = 1.0..=10_000.0;

/// The largest distortion coefficient seadock takes. Real lenses, fisheye
/// and the rational model included, calibrate to coefficients of order 1 to
/// 100; a far larger one is a corrupted or mis-scaled file, whose
/// undistortion would be garbage.
const MAX_DISTORTION_COEFFICIENT: f64 = 1000.0;

/// Refuses, in words, a rig that parses but that no real calibration
/// describes: a check against silently wrong units.
fn plausible(rig: &StereoRig) -> Result<(), String> {
    let baseline = rig.baseline_mm();
    if !BASELINE_MM.contains(&baseline) {
        let hint = if baseline < *BASELINE_MM.start() {
            " (a translation in metres? seadock reads millimetres)"
        } else {
            ""
        };
        return Err(format!(
            "baseline {baseline:.6} mm is outside {} to {} mm{hint}",
            BASELINE_MM.start(),
            BASELINE_MM.end()
        ));
    }
    for (side, name) in [(Side::Left, "left"), (Side::Right, "right")] {
        let coefficients = match rig.camera(side).distortion() {
            Distortion::None => Vec::new(),
            Distortion::RadialTangential(m) => m.coefficients_trimmed(),
            Distortion::Equidistant(c) => c.to_vec(),
        };
        if let Some(c) = coefficients
            .iter()
            .find(|c| c.abs() > MAX_DISTORTION_COEFFICIENT)
        {
            return Err(format!(
                "{name} camera's distortion coefficient {c:e} is implausible (a real lens's are within ±{MAX_DISTORTION_COEFFICIENT})"
            ));
        }
    }
    Ok(())
}

/// Recognises a calibration file's format from its content.
fn detect(path: &Path, text: &str) -> Result<CalibrationFormat, CalibrationError> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if trimmed.starts_with("%YAML") || text.contains("!!opencv-matrix") {
        return Ok(CalibrationFormat::OpenCv);
    }
    match text.parse::<toml::Table>() {
        Ok(table) if table.contains_key("left") || table.contains_key("right") => {
            return Ok(CalibrationFormat::Seadock);
        }
        // A `.toml` file, or one whose first line is a TOML table header, is
        // meant as a rig file: its TOML error is the one to report.
        Err(e) if looks_like_toml(path, text) => {
            return Err(CalibrationError::file(
                path,
                CalibrationProblem::Syntax(format!("malformed TOML: {}", toml_error(text, &e))),
            ));
        }
        _ => {}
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

/// Whether `path` is named as TOML or its first line that is neither blank
/// nor a comment is a table header (`[left]`; a YAML document cannot start
/// with a bare `[name]` line followed by `key = value`).
fn looks_like_toml(path: &Path, text: &str) -> bool {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        return true;
    }
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .is_some_and(|l| {
            l.starts_with('[') && !l.contains(',') && (l.ends_with(']') || !l.contains(']'))
        })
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
