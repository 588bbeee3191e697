//! ROS `camera_info` YAML, one file per camera, as written by
//! `camera_calibration`.
//!
//! The stereo extrinsics come from the rectification and projection matrices:
//! the rectified frames differ by the translation `(Tx/fx', Ty/fy', 0)` read
//! from the right camera's `projection_matrix` (metres in ROS), and each raw
//! camera frame is its rectified frame rotated by `rectification_matrix`ᵀ.

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use yaml_rust2::Yaml;

use super::yaml;
use crate::camera::{Camera, Distortion, Intrinsics, Mount, StereoRig};
use crate::error::{CalibrationError, CalibrationProblem, CameraError};
use crate::geometry::{Transform, rotation_from_rows};

type Result<T> = std::result::Result<T, CalibrationError>;

/// One parsed camera_info: the raw camera, its rectification rotation and the
/// translation of its rectified frame relative to the left one, millimetres.
struct CameraInfo {
    camera: Camera,
    rectification: UnitQuaternion<f64>,
    rectified_offset_mm: Vector3<f64>,
}

pub(super) fn parse(left: (&Path, &str), right: (&Path, &str)) -> Result<StereoRig> {
    let l = camera_info(left.0, left.1)?;
    let r = camera_info(right.0, right.1)?;
    let t_rect = r.rectified_offset_mm - l.rectified_offset_mm;
    if t_rect.norm() < 1e-9 {
        return Err(yaml::invalid(
            right.0,
            "projection_matrix",
            "Tx = Ty = 0 like the left camera's: this is not the right camera of a stereo pair",
        ));
    }
    if t_rect.x > 0.0 {
        // A left camera's Tx is 0: a non-zero one means the files are
        // swapped; otherwise the right file's Tx has the wrong sign.
        return Err(if l.rectified_offset_mm.x != 0.0 {
            yaml::invalid(
                left.0,
                "projection_matrix",
                "Tx says this camera is to the right of the other: give the left camera's file first",
            )
        } else {
            yaml::invalid(
                right.0,
                "projection_matrix",
                "Tx is positive, but a right camera's is -fx' times the baseline: a sign is wrong, or this is not the right camera",
            )
        });
    }
    // X_right = R2ᵀ (R1 X_left + t_rect).
    let rotation = r.rectification.inverse() * l.rectification;
    let translation = r.rectification.inverse() * t_rect;
    let extrinsics = Transform::from_parts(translation, rotation);
    Ok(StereoRig::new(
        l.camera,
        r.camera,
        extrinsics,
        Mount::Default,
    ))
}

fn camera_info(path: &Path, text: &str) -> Result<CameraInfo> {
    let doc = yaml::load(path, text)?;
    let field = |key: &'static str| -> Result<&Yaml> {
        let node = &doc[key];
        if node.is_badvalue() {
            Err(CalibrationError::key(
                path,
                key,
                CalibrationProblem::Missing(Vec::new()),
            ))
        } else {
            Ok(node)
        }
    };
    let width = yaml::dimension(path, "image_width", field("image_width")?)?;
    let height = yaml::dimension(path, "image_height", field("image_height")?)?;
    let k = yaml::matrix3(path, "camera_matrix", field("camera_matrix")?)?;
    let camera_error =
        |key: &str, e: CameraError| CalibrationError::key(path, key, CalibrationProblem::Camera(e));
    let intrinsics = Intrinsics::from_matrix(k).map_err(|e| camera_error("camera_matrix", e))?;
    let coefficients = match &doc["distortion_coefficients"] {
        Yaml::BadValue => Vec::new(),
        node => yaml::vector(path, "distortion_coefficients", node)?,
    };
    let model = doc["distortion_model"].as_str().unwrap_or("plumb_bob");
    let distortion = match model {
        "plumb_bob" | "rational_polynomial" => Distortion::from_opencv(&coefficients),
        "equidistant" | "fisheye" => Distortion::equidistant(&coefficients),
        other => {
            return Err(yaml::invalid(
                path,
                "distortion_model",
                format!("unknown model {other:?} (plumb_bob, rational_polynomial or equidistant)"),
            ));
        }
    }
    .map_err(|e| camera_error("distortion_coefficients", e))?;
    let rectification = match &doc["rectification_matrix"] {
        Yaml::BadValue => UnitQuaternion::identity(),
        node => rotation_from_rows(yaml::matrix3(path, "rectification_matrix", node)?)
            .ok_or_else(|| yaml::invalid(path, "rectification_matrix", "not a rotation matrix"))?,
    };
    let (rows, cols, p) = yaml::matrix(path, "projection_matrix", field("projection_matrix")?)?;
    if rows * cols != 12 {
        return Err(yaml::invalid(
            path,
            "projection_matrix",
            format!("expected 3x4, got {rows}x{cols}"),
        ));
    }
    // Row-major 3×4: P[0][0] = fx', P[0][3] = -fx' Bx, P[1][1] = fy', P[1][3] = -fy' By.
    let (fx_p, tx, fy_p, ty) = (p[0], p[3], p[5], p[7]);
    if fx_p <= 0.0 || fy_p <= 0.0 {
        return Err(yaml::invalid(
            path,
            "projection_matrix",
            "focal lengths must be positive",
        ));
    }
    let camera = Camera::new(width, height, intrinsics, distortion)
        .map_err(|e| CalibrationError::file(path, CalibrationProblem::Camera(e)))?;
    Ok(CameraInfo {
        camera,
        rectification,
        // ROS gives the baseline in metres; seadock works in millimetres.
        rectified_offset_mm: Vector3::new(tx / fx_p, ty / fy_p, 0.0) * 1000.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Side;
    use crate::camera::calib::parse_calibration;

    /// Laid out exactly as ROS `camera_calibration` writes `left.yaml`.
    const LEFT_YAML: &str = "image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [601.234, 0.000000, 318.765, 0.000000, 600.987, 241.123, 0.000000, 0.000000, 1.000000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.112345, 0.043210, 0.000123, -0.000456, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0.000000, -0.008727, 0.000000, 1.000000, 0.000000, 0.008727, 0.000000, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590.000000, 0.000000, 320.000000, 0.000000, 0.000000, 590.000000, 240.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000]
";

    /// The right camera of the same pair: baseline 0.178 m, so Tx = -590 × 0.178.
    const RIGHT_YAML: &str = "image_width: 640
image_height: 480
camera_name: narrow_stereo/right
camera_matrix:
  rows: 3
  cols: 3
  data: [603.456, 0.000000, 321.234, 0.000000, 602.789, 238.456, 0.000000, 0.000000, 1.000000]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [-0.101, 0.035, 0.0001, 0.0002, -0.004, 0.001, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999962, 0.000000, 0.008727, 0.000000, 1.000000, 0.000000, -0.008727, 0.000000, 0.999962]
projection_matrix:
  rows: 3
  cols: 4
  data: [590.000000, 0.000000, 320.000000, -105.020000, 0.000000, 590.000000, 240.000000, 0.000000, 0.000000, 0.000000, 1.000000, 0.000000]
";

    #[test]
    fn reads_a_stereo_pair_of_camera_info_files() {
        let rig = parse_calibration(&[
            (Path::new("left.yaml"), LEFT_YAML),
            (Path::new("right.yaml"), RIGHT_YAML),
        ])
        .unwrap();
        assert!((rig.camera(Side::Left).intrinsics().fx - 601.234).abs() < 1e-12);
        assert!(matches!(
            rig.camera(Side::Right).distortion(),
            Distortion::RadialTangential(_)
        ));
        // 105.02 / 590 m = 178 mm.
        assert!(
            (rig.baseline_mm() - 178.0).abs() < 1e-6,
            "{}",
            rig.baseline_mm()
        );
        // Each camera is rotated 0.5° toward the other about y: 1° between them.
        let angle = rig.right_from_left().rotation().angle().to_degrees();
        assert!((angle - 1.0).abs() < 1e-3, "{angle}");
        // The right optical centre lies at +x of the left camera.
        let centre = rig.right_from_left().inverse().translation_mm();
        assert!(centre.x > 177.0, "{centre}");
    }

    #[test]
    fn rejects_swapped_or_single_files() {
        let msg = parse_calibration(&[
            (Path::new("right.yaml"), RIGHT_YAML),
            (Path::new("left.yaml"), LEFT_YAML),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            msg.contains("right.yaml") && msg.contains("left camera's file first"),
            "{msg}"
        );
        let msg = parse_calibration(&[(Path::new("left.yaml"), LEFT_YAML)])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("describes one camera"), "{msg}");
        let bad = LEFT_YAML.replace("plumb_bob", "kannala");
        let msg = parse_calibration(&[
            (Path::new("l.yaml"), &bad),
            (Path::new("r.yaml"), RIGHT_YAML),
        ])
        .unwrap_err()
        .to_string();
        assert!(msg.contains("l.yaml") && msg.contains("kannala"), "{msg}");
        let err = parse_calibration(&[
            (Path::new("l.yaml"), LEFT_YAML),
            (
                Path::new("r.yaml"),
                &RIGHT_YAML.replace("image_height", "height"),
            ),
        ])
        .unwrap_err();
        assert_eq!(err.files, [std::path::PathBuf::from("r.yaml")]);
        assert_eq!(err.key.as_deref(), Some("image_height"));
        assert_eq!(err.problem, CalibrationProblem::Missing(Vec::new()));
    }
}
