//! OpenCV `FileStorage` YAML stereo calibrations, as written after
//! `stereoCalibrate`: `M1`/`K1`/`cameraMatrix1`, `D1`/`distCoeffs1`, the same
//! for camera 2, `R`, `T` (`X_right = R X_left + T`, millimetres) and the image
//! size. The keys may be spread over two files (OpenCV's sample writes
//! `intrinsics.yml` and `extrinsics.yml`).

use std::path::Path;

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use yaml_rust2::Yaml;

use super::yaml;
use crate::camera::{Camera, Distortion, Intrinsics, Mount, StereoRig};
use crate::error::{CalibrationError, CalibrationProblem};
use crate::geometry::{Transform, rotation_from_rows};

/// Keys under which OpenCV writes the left camera matrix.
pub(super) const LEFT_MATRIX_KEYS: &[&str] = &["M1", "K1", "cameraMatrix1"];
const RIGHT_MATRIX_KEYS: &[&str] = &["M2", "K2", "cameraMatrix2"];
const LEFT_DIST_KEYS: &[&str] = &["D1", "distCoeffs1"];
const RIGHT_DIST_KEYS: &[&str] = &["D2", "distCoeffs2"];

type Result<T> = std::result::Result<T, CalibrationError>;

/// The documents of one calibration, searched in order for each key.
struct Documents<'a> {
    docs: Vec<(&'a Path, Yaml)>,
}

impl<'a> Documents<'a> {
    fn find(&self, keys: &[&'static str]) -> Option<(&'a Path, &'static str, &Yaml)> {
        self.docs
            .iter()
            .find_map(|(path, doc)| yaml::first(doc, keys).map(|(k, v)| (*path, k, v)))
    }

    /// Refuses a value that two files both give (two whole calibrations, not
    /// intrinsics and extrinsics): which one was meant cannot be told.
    fn each_key_once(&self) -> Result<()> {
        let groups: [&[&'static str]; 8] = [
            LEFT_MATRIX_KEYS,
            RIGHT_MATRIX_KEYS,
            LEFT_DIST_KEYS,
            RIGHT_DIST_KEYS,
            &["R"],
            &["T"],
            &["imageSize", "image_size"],
            &["image_width", "image_height"],
        ];
        let Some(((first, a), rest)) = self.docs.split_first() else {
            return Ok(());
        };
        for (path, b) in rest {
            if let Some(&key) = groups
                .iter()
                .find(|keys| yaml::has_any(a, keys) && yaml::has_any(b, keys))
                .and_then(|keys| keys.iter().find(|k| yaml::has_any(b, &[**k])))
            {
                return Err(yaml::invalid(
                    path,
                    key,
                    format!(
                        "also given by {}: give one whole calibration, or intrinsics and extrinsics in two files",
                        first.display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The first of `keys` found; `keys` is never empty.
    fn require(&self, keys: &[&'static str]) -> Result<(&'a Path, &'static str, &Yaml)> {
        self.find(keys).ok_or_else(|| CalibrationError {
            files: self.docs.iter().map(|(p, _)| p.to_path_buf()).collect(),
            key: Some(keys[0].to_string()),
            problem: CalibrationProblem::Missing(keys[1..].to_vec()),
        })
    }
}

pub(super) fn parse(files: &[(&Path, &str)]) -> Result<StereoRig> {
    let docs = Documents {
        docs: files
            .iter()
            .map(|(path, text)| yaml::load(path, text).map(|d| (*path, d)))
            .collect::<Result<_>>()?,
    };
    docs.each_key_once()?;
    let (width, height) = image_size(&docs)?;
    let left = camera(&docs, LEFT_MATRIX_KEYS, LEFT_DIST_KEYS, width, height)?;
    let right = camera(&docs, RIGHT_MATRIX_KEYS, RIGHT_DIST_KEYS, width, height)?;
    let (path, key, r) = docs.require(&["R"])?;
    let rotation = rotation(path, key, r)?;
    let (path, key, t) = docs.require(&["T"])?;
    let t = yaml::vector(path, key, t)?;
    if t.len() != 3 {
        return Err(yaml::invalid(
            path,
            key,
            format!("expected 3 numbers, got {}", t.len()),
        ));
    }
    let extrinsics = Transform::from_parts(Vector3::new(t[0], t[1], t[2]), rotation);
    if extrinsics.translation_mm().norm() < 1e-9 {
        return Err(yaml::invalid(
            path,
            key,
            "the two cameras coincide (zero baseline)",
        ));
    }
    Ok(StereoRig::new(left, right, extrinsics, Mount::Default))
}

fn image_size(docs: &Documents) -> Result<(u32, u32)> {
    if let Some((path, key, size)) = docs.find(&["imageSize", "image_size"]) {
        let v = yaml::vector(path, key, size)?;
        let ok = |x: f64| x >= 1.0 && x.fract() == 0.0 && x <= u32::MAX as f64;
        return match v.as_slice() {
            [w, h] if ok(*w) && ok(*h) => Ok((*w as u32, *h as u32)),
            _ => Err(yaml::invalid(
                path,
                key,
                "expected [width, height] in pixels",
            )),
        };
    }
    let (pw, kw, w) = docs.require(&["image_width"])?;
    let (ph, kh, h) = docs.require(&["image_height"])?;
    Ok((yaml::dimension(pw, kw, w)?, yaml::dimension(ph, kh, h)?))
}

fn camera(
    docs: &Documents,
    matrix_keys: &[&'static str],
    dist_keys: &[&'static str],
    w: u32,
    h: u32,
) -> Result<Camera> {
    let (path, key, k) = docs.require(matrix_keys)?;
    let intrinsics = Intrinsics::from_matrix(yaml::matrix3(path, key, k)?)
        .map_err(|e| CalibrationError::key(path, key, CalibrationProblem::Camera(e)))?;
    let distortion = match docs.find(dist_keys) {
        None => Distortion::None,
        Some((path, key, d)) => Distortion::from_opencv(&yaml::vector(path, key, d)?)
            .map_err(|e| CalibrationError::key(path, key, CalibrationProblem::Camera(e)))?,
    };
    // The size was checked as a positive integer; only an absurd one is left.
    Camera::new(w, h, intrinsics, distortion)
        .map_err(|e| CalibrationError::file(path, CalibrationProblem::Camera(e)))
}

/// `R` as a 3×3 matrix or a 3-vector in Rodrigues form (radians).
fn rotation(path: &Path, key: &str, node: &Yaml) -> Result<UnitQuaternion<f64>> {
    let (rows, cols, d) = yaml::matrix(path, key, node)?;
    if rows * cols == 3 {
        let v = Vector3::new(d[0], d[1], d[2]);
        return Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::new(v)));
    }
    let m = yaml::matrix3(path, key, node)?;
    rotation_from_rows(m).ok_or_else(|| yaml::invalid(path, key, "not a rotation matrix"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Side;
    use crate::camera::calib::parse_calibration;
    use crate::error::CameraError;

    /// Laid out exactly as `cv::FileStorage` writes a `stereoCalibrate` result.
    pub(crate) const STEREO_YML: &str = r#"%YAML:1.0
---
image_width: 640
image_height: 480
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.0512345678901234e+02, 0., 3.2012345678901234e+02, 0.,
       6.0498765432109876e+02, 2.4087654321098765e+02, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -1.2345678901234567e-01, 4.5678901234567890e-02,
       1.2345678901234567e-04, -2.3456789012345678e-04,
       -6.7890123456789012e-03 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.0387654321098765e+02, 0., 3.1876543210987654e+02, 0.,
       6.0401234567890123e+02, 2.3912345678901234e+02, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 8
   dt: d
   data: [ -1.1e-01, 3.9e-02, 1.e-04, 2.e-04, -5.e-03, 1.e-03, 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9984769515639127e-01, 0., 1.7452406437283512e-02, 0., 1.,
       0., -1.7452406437283512e-02, 0., 9.9984769515639127e-01 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -1.7801234567890123e+02, 2.3456789012345678e-01,
       -1.2345678901234567e+00 ]
R1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
"#;

    #[test]
    fn reads_a_filestorage_stereo_file() {
        let rig = parse_calibration(&[(Path::new("stereo.yml"), STEREO_YML)]).unwrap();
        let left = rig.camera(Side::Left);
        assert_eq!((left.width(), left.height()), (640, 480));
        assert!((left.intrinsics().fx - 605.123_456_789_012_4).abs() < 1e-9);
        assert!((left.intrinsics().cy - 240.87654321098765).abs() < 1e-9);
        match left.distortion() {
            Distortion::RadialTangential(m) => {
                assert!((m.coefficients()[0] + 0.12345678901234567).abs() < 1e-15);
                assert!((m.coefficients()[4] + 0.006_789_012_345_678_901).abs() < 1e-15);
            }
            other => panic!("expected radial-tangential, got {other:?}"),
        }
        let t = rig.right_from_left().translation_mm();
        assert!(
            (t - Vector3::new(
                -178.01234567890123,
                0.23456789012345678,
                -1.2345678901234567
            ))
            .norm()
                < 1e-9
        );
        // R is a 1° rotation about y.
        let angle = rig.right_from_left().rotation().angle().to_degrees();
        assert!((angle - 1.0).abs() < 1e-6, "{angle}");
        assert!((rig.baseline_mm() - 178.0).abs() < 0.1);
    }

    #[test]
    fn reads_intrinsics_and_extrinsics_from_two_files() {
        let (intr, extr) = STEREO_YML.split_at(STEREO_YML.find("R: !!").unwrap());
        let extr = format!("%YAML:1.0\n---\n{extr}");
        let rig = parse_calibration(&[
            (Path::new("intrinsics.yml"), intr),
            (Path::new("extrinsics.yml"), &extr),
        ])
        .unwrap();
        assert!((rig.baseline_mm() - 178.0).abs() < 0.1);
    }

    #[test]
    fn accepts_image_size_and_rodrigues_rotation() {
        let text = "%YAML:1.0\nimageSize: [ 1280, 720 ]\ncameraMatrix1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 900., 360., 0., 0., 1. ]\ndistCoeffs1: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0., 0., 0., 0. ]\ncameraMatrix2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 900., 360., 0., 0., 1. ]\ndistCoeffs2: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0., 0., 0., 0. ]\nR: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ 0., 0., 0. ]\nT: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -120., 0., 0. ]\n";
        let rig = parse_calibration(&[(Path::new("s.yml"), text)]).unwrap();
        assert_eq!(rig.camera(Side::Right).width(), 1280);
        assert!(rig.camera(Side::Left).distortion().is_none());
        assert!((rig.baseline_mm() - 120.0).abs() < 1e-12);
    }

    #[test]
    fn malformed_files_name_the_key() {
        let bad_count = STEREO_YML
            .replace("cols: 5", "cols: 6")
            .replace("-6.7890123456789012e-03 ]", "-6.7890123456789012e-03, 0. ]");
        let msg = parse_calibration(&[(Path::new("s.yml"), &bad_count)])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("D1") && msg.contains("4, 5, 8, 12 or 14"),
            "{msg}"
        );
        let no_t = &STEREO_YML[..STEREO_YML.find("T: !!").unwrap()];
        let msg = parse_calibration(&[(Path::new("s.yml"), no_t)])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("T: missing"), "{msg}");
        let no_m1 = STEREO_YML.replace("M1:", "X1:");
        let err = parse_calibration(&[(Path::new("s.yml"), &no_m1)]).unwrap_err();
        assert_eq!(err.key.as_deref(), Some("M1"));
        assert_eq!(
            err.problem,
            CalibrationProblem::Missing(vec!["K1", "cameraMatrix1"])
        );
        let short = STEREO_YML.replace("rows: 3\n   cols: 1", "rows: 2\n   cols: 1");
        let msg = parse_calibration(&[(Path::new("s.yml"), &short)])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("T:"), "{msg}");
        let nan = STEREO_YML.replace("6.0512345678901234e+02", ".nan");
        let msg = parse_calibration(&[(Path::new("s.yml"), &nan)])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("M1"), "{msg}");
        let flat = STEREO_YML.replace("6.0512345678901234e+02", "-6.05e+02");
        let err = parse_calibration(&[(Path::new("s.yml"), &flat)]).unwrap_err();
        assert_eq!(err.key.as_deref(), Some("M1"));
        assert!(
            matches!(
                err.problem,
                CalibrationProblem::Camera(CameraError::NonPositiveFocal { .. })
            ),
            "{err}"
        );
    }
}
