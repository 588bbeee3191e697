//! seadock's TOML rig file: both cameras, the stereo extrinsics in OpenCV's
//! convention and, optionally, the mount on the vehicle.
//!
//! ```toml
//! name = "paper-rig"
//!
//! [left]
//! image_size = [640, 480]
//! fx = 600.0
//! fy = 600.0
//! cx = 319.5
//! cy = 239.5
//! distortion_model = "none"       # "none", "opencv" or "equidistant"
//! distortion = []                 # OpenCV order: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [τx τy]]]]
//!
//! [right]
//! image_size = [640, 480]
//! fx = 600.0
//! fy = 600.0
//! cx = 319.5
//! cy = 239.5
//!
//! [extrinsics]                    # X_right = R X_left + T, as stereoCalibrate gives them
//! rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
//! translation_mm = [-178.0, 0.0, 0.0]
//!
//! [mount]                         # optional; the pose of the left optical frame in Σ_H
//! position_mm = [0.0, -89.0, 0.0]
//! rpy_deg = [0.0, -10.0, 0.0]     # relative to looking along +x_H (here: tilted 10° down);
//!                                 # or quaternion_wxyz = [w, x, y, z], absolute
//! ```

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{
    Camera, Distortion, Intrinsics, Mount, Side, StereoRig, default_mount_rotation,
};
use crate::error::{CalibrationError, CalibrationProblem, toml_error};
use crate::geometry::{Transform, quaternion_from_wxyz, rotation_from_rows, rotation_from_rpy_deg};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    left: CameraSpec,
    right: CameraSpec,
    extrinsics: ExtrinsicsSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mount: Option<MountSpec>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    #[serde(deserialize_with = "crate::serde_exact::array")]
    image_size: [u32; 2],
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    skew: f64,
    #[serde(default)]
    distortion_model: DistortionModel,
    #[serde(default)]
    distortion: Vec<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

#[derive(Debug, Default, Clone, Copy, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum DistortionModel {
    #[default]
    None,
    #[serde(alias = "plumb_bob", alias = "rational_polynomial", alias = "radtan")]
    Opencv,
    #[serde(alias = "fisheye")]
    Equidistant,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExtrinsicsSpec {
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::serde_exact::opt_matrix3"
    )]
    rotation: Option<[[f64; 3]; 3]>,
    #[serde(deserialize_with = "crate::serde_exact::array")]
    translation_mm: [f64; 3],
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MountSpec {
    #[serde(deserialize_with = "crate::serde_exact::array")]
    position_mm: [f64; 3],
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::serde_exact::opt_array"
    )]
    quaternion_wxyz: Option<[f64; 4]>,
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::serde_exact::opt_array"
    )]
    rpy_deg: Option<[f64; 3]>,
}

pub(super) fn parse(path: &Path, text: &str) -> Result<StereoRig, CalibrationError> {
    let file: RigFile = toml::from_str(text).map_err(|e| {
        CalibrationError::file(path, CalibrationProblem::Syntax(toml_error(text, &e)))
    })?;
    let invalid = |key: &str, what: &str| {
        CalibrationError::key(path, key, CalibrationProblem::Invalid(what.into()))
    };
    let left = camera(path, "[left]", &file.left)?;
    let right = camera(path, "[right]", &file.right)?;
    let rotation = match file.extrinsics.rotation {
        None => UnitQuaternion::identity(),
        Some(rows) => rotation_from_rows(rows)
            .ok_or_else(|| invalid("[extrinsics] rotation", "not a rotation matrix"))?,
    };
    let t = Vector3::from(file.extrinsics.translation_mm);
    if !t.iter().all(|v| v.is_finite()) || t.norm() < 1e-9 {
        return Err(invalid(
            "[extrinsics] translation_mm",
            "must be finite and non-zero",
        ));
    }
    let mount = match file.mount {
        None => Mount::Default,
        Some(m) => {
            let position = Vector3::from(m.position_mm);
            if !position.iter().all(|v| v.is_finite()) {
                return Err(invalid("[mount] position_mm", "not finite"));
            }
            let orientation = match (m.quaternion_wxyz, m.rpy_deg) {
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        "[mount]",
                        "give quaternion_wxyz or rpy_deg, not both",
                    ));
                }
                (Some(q), None) => quaternion_from_wxyz(q).ok_or_else(|| {
                    invalid("[mount] quaternion_wxyz", "not a finite unit quaternion")
                })?,
                (None, rpy) => {
                    let [r, p, y] = rpy.unwrap_or([0.0; 3]);
                    if ![r, p, y].iter().all(|v| v.is_finite()) {
                        return Err(invalid("[mount] rpy_deg", "not finite"));
                    }
                    rotation_from_rpy_deg(r, p, y) * default_mount_rotation()
                }
            };
            Mount::LeftCamera(Transform::from_parts(position, orientation))
        }
    };
    Ok(StereoRig::new(
        left,
        right,
        Transform::from_parts(t, rotation),
        mount,
    ))
}

/// The camera of table `table` (`[left]`, `[right]`) of the file at `path`.
fn camera(path: &Path, table: &str, spec: &CameraSpec) -> Result<Camera, CalibrationError> {
    let camera_error = |e| CalibrationError::key(path, table, CalibrationProblem::Camera(e));
    let k = [
        [spec.fx, spec.skew, spec.cx],
        [0.0, spec.fy, spec.cy],
        [0.0, 0.0, 1.0],
    ];
    let intrinsics = Intrinsics::from_matrix(k).map_err(camera_error)?;
    let distortion = match spec.distortion_model {
        DistortionModel::None if spec.distortion.iter().any(|c| *c != 0.0) => {
            return Err(CalibrationError::key(
                path,
                format!("{table} distortion"),
                CalibrationProblem::Invalid(
                    "coefficients given with distortion_model = \"none\"".into(),
                ),
            ));
        }
        DistortionModel::None => Ok(Distortion::None),
        DistortionModel::Opencv => Distortion::from_opencv(&spec.distortion),
        DistortionModel::Equidistant => Distortion::equidistant(&spec.distortion),
    }
    .map_err(camera_error)?;
    Camera::new(
        spec.image_size[0],
        spec.image_size[1],
        intrinsics,
        distortion,
    )
    .map_err(camera_error)
}

fn camera_spec(camera: &Camera) -> CameraSpec {
    let k = camera.intrinsics();
    let (distortion_model, distortion) = match camera.distortion() {
        Distortion::None => (DistortionModel::None, Vec::new()),
        Distortion::RadialTangential(m) => (DistortionModel::Opencv, m.coefficients_trimmed()),
        Distortion::Equidistant(c) => (DistortionModel::Equidistant, c.to_vec()),
    };
    CameraSpec {
        image_size: [camera.width(), camera.height()],
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        skew: k.skew,
        distortion_model,
        distortion,
    }
}

/// Writes a rig as a seadock TOML rig file (the mount written out explicitly).
///
/// ```
/// use std::path::Path;
/// use seadock_core::camera::{Side, StereoRig, parse_calibration, rig_to_toml};
///
/// let rig = StereoRig::paper();
/// let text = rig_to_toml(&rig, "paper");
/// let back = parse_calibration(&[(Path::new("rig.toml"), &text)])?;
/// assert_eq!(back.camera(Side::Right), rig.camera(Side::Right));
/// assert!((back.baseline_mm() - 178.0).abs() < 1e-9);
/// # Ok::<(), seadock_core::error::CalibrationError>(())
/// ```
pub fn rig_to_toml(rig: &StereoRig, name: &str) -> String {
    let e = rig.right_from_left();
    let m = e.rotation_matrix();
    let mount = rig.left_camera_in_vehicle();
    let file = RigFile {
        name: Some(name.to_string()),
        left: camera_spec(rig.camera(Side::Left)),
        right: camera_spec(rig.camera(Side::Right)),
        extrinsics: ExtrinsicsSpec {
            rotation: Some([0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)]))),
            translation_mm: e.translation_mm().into(),
        },
        mount: Some(MountSpec {
            position_mm: mount.translation_mm().into(),
            quaternion_wxyz: Some(mount.quaternion_wxyz()),
            rpy_deg: None,
        }),
    };
    toml::to_string(&file).expect("a rig always serialises")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::calib::parse_calibration;
    use crate::geometry::Point;

    const MODULE_DOC_EXAMPLE: &str = r#"
name = "paper-rig"
[left]
image_size = [640, 480]
fx = 600.0
fy = 600.0
cx = 319.5
cy = 239.5
[right]
image_size = [640, 480]
fx = 600.0
fy = 600.0
cx = 319.5
cy = 239.5
[extrinsics]
translation_mm = [-178.0, 0.0, 0.0]
[mount]
position_mm = [0.0, -89.0, 0.0]
rpy_deg = [0.0, -10.0, 0.0]
"#;

    #[test]
    fn tilted_mount_looks_down() {
        let rig = parse_calibration(&[(Path::new("rig.toml"), MODULE_DOC_EXAMPLE)]).unwrap();
        // Pitch −10° about y_H (FRD) points the optical axis 10° down, so a point
        // straight ahead of the camera appears above the image centre: v ≈ 239.5 − 600 tan 10°.
        let p = rig
            .camera_from_vehicle(Side::Left)
            .apply(&Point::new(600.0, -89.0, 0.0));
        let px = rig.camera(Side::Left).project(&p).unwrap();
        assert!(px.v < 239.5 - 50.0, "{px:?}");
    }

    #[test]
    fn round_trips_through_toml() {
        let rig = StereoRig::paper();
        let text = rig_to_toml(&rig, "paper");
        let back = parse_calibration(&[(Path::new("rig.toml"), &text)]).unwrap();
        assert_eq!(back.camera(Side::Left), rig.camera(Side::Left));
        let a = back.camera_from_vehicle(Side::Right);
        let b = rig.camera_from_vehicle(Side::Right);
        assert!((a.translation_mm() - b.translation_mm()).norm() < 1e-9);
        assert!(a.angle_to_deg(&b) < 1e-9);
    }

    #[test]
    fn errors_are_one_line_and_name_the_table() {
        let bad = MODULE_DOC_EXAMPLE.replacen("fx = 600.0", "fx = -1.0", 1);
        let msg = parse_calibration(&[(Path::new("rig.toml"), &bad)])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("[left]: focal"), "{msg}");
        let bad = MODULE_DOC_EXAMPLE.replace(
            "cy = 239.5\n[extrinsics]",
            "cy = 239.5\nzoom = 2\n[extrinsics]",
        );
        let msg = parse_calibration(&[(Path::new("rig.toml"), &bad)])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("line") && msg.contains("zoom") && !msg.contains('\n'),
            "{msg}"
        );
    }
}
