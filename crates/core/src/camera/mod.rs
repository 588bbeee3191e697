//! Cameras: the pinhole model with OpenCV distortion, a calibrated stereo rig and
//! its mount on the vehicle, and the loaders for OpenCV, ROS and seadock
//! calibration files.
//!
//! Pixel coordinates follow OpenCV: `(0, 0)` is the centre of the top-left pixel,
//! `u` grows to the right and `v` downwards.
//!
//! ```
//! use seadock_core::camera::{Camera, Distortion, Intrinsics};
//! use seadock_core::error::CameraError;
//! use seadock_core::geometry::{LeftOptical, Point};
//!
//! let k = Intrinsics::from_matrix([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])?;
//! let lens = Distortion::from_opencv(&[-0.3, 0.1, 0.0, 0.0, 0.0])?;
//! let camera = Camera::new(640, 480, k, lens)?;
//! // A point on the optical axis is imaged at the principal point...
//! let px = camera.project(&Point::<LeftOptical>::new(0.0, 0.0, 1000.0)).unwrap();
//! assert_eq!((px.u, px.v), (320.0, 240.0));
//! // ...one off-axis is pulled inwards by the barrel distortion, and the ray
//! // back through its pixel points at it again.
//! let p = Point::<LeftOptical>::new(200.0, -100.0, 1000.0);
//! let px = camera.project(&p).unwrap();
//! assert!(px.u < 320.0 + 800.0 * 0.2);
//! let ray = camera.ray(px).unwrap();
//! assert!((ray - p.mm().coords.normalize()).norm() < 1e-9);
//!
//! // A camera matrix with a negative focal length is no camera's.
//! let err = Intrinsics::from_matrix([[-800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]]);
//! assert_eq!(err, Err(CameraError::NonPositiveFocal { fx: -800.0, fy: 800.0 }));
//! # Ok::<(), CameraError>(())
//! ```

mod calib;
mod distortion;

pub use calib::{CalibrationFormat, load_calibration, parse_calibration, rig_to_toml};
pub use distortion::{Distortion, RadialTangential};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::error::CameraError;
use crate::geometry::{CameraFrame, LeftOptical, Optical, Point, RightOptical, Transform, Vehicle};

/// A position in an image, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pixel {
    /// Column coordinate, pixels (0 at the centre of the leftmost column).
    pub u: f64,
    /// Row coordinate, pixels (0 at the centre of the top row).
    pub v: f64,
}

/// The camera matrix `[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along `u`, pixels.
    pub fx: f64,
    /// Focal length along `v`, pixels.
    pub fy: f64,
    /// Principal point `u`, pixels.
    pub cx: f64,
    /// Principal point `v`, pixels.
    pub cy: f64,
    /// Axis skew (OpenCV's `K[0][1]`), pixels; almost always 0.
    pub skew: f64,
}

impl Intrinsics {
    /// Intrinsics from a camera matrix given row by row.
    pub fn from_matrix(k: [[f64; 3]; 3]) -> Result<Self, CameraError> {
        if k.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CameraError::NonFiniteMatrix);
        }
        if k[1][0] != 0.0 || k[2][0] != 0.0 || k[2][1] != 0.0 || (k[2][2] - 1.0).abs() > 1e-9 {
            return Err(CameraError::NotACameraMatrix);
        }
        let intrinsics = Intrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
            skew: k[0][1],
        };
        if intrinsics.fx <= 0.0 || intrinsics.fy <= 0.0 {
            return Err(CameraError::NonPositiveFocal {
                fx: intrinsics.fx,
                fy: intrinsics.fy,
            });
        }
        Ok(intrinsics)
    }

    /// Pixel of (distorted) normalised coordinates.
    pub fn to_pixel(&self, x: f64, y: f64) -> Pixel {
        Pixel {
            u: self.fx * x + self.skew * y + self.cx,
            v: self.fy * y + self.cy,
        }
    }

    /// Normalised coordinates of a pixel (the inverse of [`Intrinsics::to_pixel`]).
    pub fn to_normalized(&self, px: Pixel) -> (f64, f64) {
        let y = (px.v - self.cy) / self.fy;
        let x = (px.u - self.cx - self.skew * y) / self.fx;
        (x, y)
    }
}

/// One calibrated camera: image size, camera matrix and lens distortion.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    width: u32,
    height: u32,
    intrinsics: Intrinsics,
    distortion: Distortion,
}

impl Camera {
    /// A camera with a `width`×`height` image.
    pub fn new(
        width: u32,
        height: u32,
        intrinsics: Intrinsics,
        distortion: Distortion,
    ) -> Result<Self, CameraError> {
        if width == 0 || height == 0 || width > 16384 || height > 16384 {
            return Err(CameraError::ImageSize { width, height });
        }
        Ok(Camera {
            width,
            height,
            intrinsics,
            distortion,
        })
    }

    /// The paper's camera: 640×480, `fx = fy = 600`, principal point at the
    /// image centre, no distortion.
    pub fn paper() -> Self {
        Self::paper_scaled(1)
    }

    /// The paper's camera with its image divided by `divisor` (at least 1):
    /// `640/divisor × 480/divisor`, `fx = fy = 600/divisor`, principal point
    /// at the image centre (the docking loop's 320×240 is `paper_scaled(2)`).
    ///
    /// ```
    /// use seadock_core::camera::Camera;
    /// let cam = Camera::paper_scaled(2);
    /// assert_eq!((cam.width(), cam.height()), (320, 240));
    /// assert_eq!((cam.intrinsics().fx, cam.intrinsics().cx), (300.0, 159.5));
    /// ```
    pub fn paper_scaled(divisor: u32) -> Self {
        let d = divisor.max(1);
        let (width, height) = (640 / d, 480 / d);
        let intrinsics = Intrinsics {
            fx: 600.0 / d as f64,
            fy: 600.0 / d as f64,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            skew: 0.0,
        };
        Camera {
            width,
            height,
            intrinsics,
            distortion: Distortion::None,
        }
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The camera matrix.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The lens distortion.
    pub fn distortion(&self) -> &Distortion {
        &self.distortion
    }

    /// The pixel where a point of the optical frame is imaged, distortion
    /// included; `None` behind the camera. The pixel may lie outside the image.
    pub fn project<F: CameraFrame>(&self, p: &Point<F>) -> Option<Pixel> {
        let p = p.mm();
        if p.z <= 0.0 {
            return None;
        }
        let (xd, yd) = self.distortion.distort(p.x / p.z, p.y / p.z);
        Some(self.intrinsics.to_pixel(xd, yd))
    }

    /// The unit direction, in the optical frame, of the ray imaged at `px`;
    /// `None` where the distortion model cannot be inverted.
    pub fn ray(&self, px: Pixel) -> Option<Vector3<f64>> {
        let (xd, yd) = self.intrinsics.to_normalized(px);
        let (x, y) = self.distortion.undistort(xd, yd)?;
        Some(Vector3::new(x, y, 1.0).normalize())
    }

    /// Whether a pixel position lies on the image (its nearest pixel exists).
    pub fn contains(&self, px: Pixel) -> bool {
        px.u > -0.5
            && px.v > -0.5
            && px.u < self.width as f64 - 0.5
            && px.v < self.height as f64 - 0.5
    }
}

/// Which camera of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The left camera (port side in the default mount).
    Left,
    /// The right camera.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];
}

/// How the rig sits on the vehicle.
#[derive(Debug, Clone, Copy)]
pub enum Mount {
    /// The contract's default: Σ_H's origin midway between the two optical
    /// centres, the left camera looking along +x_H with `x_c = y_H`, `y_c = z_H`,
    /// `z_c = x_H`.
    Default,
    /// The pose of the left camera's optical frame in Σ_H.
    LeftCamera(Transform<Vehicle, LeftOptical>),
}

/// A calibrated stereo pair and its mount in Σ_H.
#[derive(Debug, Clone)]
pub struct StereoRig {
    left: Camera,
    right: Camera,
    left_from_vehicle: Transform<LeftOptical, Vehicle>,
    right_from_vehicle: Transform<RightOptical, Vehicle>,
    right_from_left: Transform<RightOptical, LeftOptical>,
}

/// The rotation of the default mount: the left optical frame's axes in Σ_H.
pub fn default_mount_rotation() -> UnitQuaternion<f64> {
    // Columns are the optical axes x_c, y_c, z_c expressed in Σ_H.
    let m = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    UnitQuaternion::from_matrix(&m)
}

impl StereoRig {
    /// A rig from its two cameras, the stereo extrinsics in OpenCV's convention
    /// (`X_right = R X_left + T`) and the mount.
    pub fn new(
        left: Camera,
        right: Camera,
        right_from_left: Transform<RightOptical, LeftOptical>,
        mount: Mount,
    ) -> Self {
        let vehicle_from_left: Transform<Vehicle, LeftOptical> = match mount {
            Mount::LeftCamera(pose) => pose,
            Mount::Default => {
                // The right optical centre in the left frame is -Rᵀ T.
                let right_centre = right_from_left.inverse().translation_mm();
                let rotation = default_mount_rotation();
                Transform::from_parts(rotation * (-right_centre / 2.0), rotation)
            }
        };
        let left_from_vehicle = vehicle_from_left.inverse();
        StereoRig {
            left,
            right,
            left_from_vehicle,
            right_from_vehicle: right_from_left * left_from_vehicle,
            right_from_left,
        }
    }

    /// The paper's rig: two parallel 640×480 cameras, `fx = fy = 600`, 178 mm
    /// apart, in the default mount.
    pub fn paper() -> Self {
        Self::paper_scaled(1)
    }

    /// The paper's rig with both images divided by `divisor` (at least 1;
    /// see [`Camera::paper_scaled`]), the baseline unchanged.
    pub fn paper_scaled(divisor: u32) -> Self {
        let extrinsics =
            Transform::from_parts(Vector3::new(-178.0, 0.0, 0.0), UnitQuaternion::identity());
        let cam = Camera::paper_scaled(divisor);
        StereoRig::new(cam.clone(), cam, extrinsics, Mount::Default)
    }

    /// One camera.
    pub fn camera(&self, side: Side) -> &Camera {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Maps Σ_H into the optical frame of the camera on `side`, picked at
    /// run time (for code that treats both cameras alike); see
    /// [`StereoRig::left_from_vehicle`] and [`StereoRig::right_from_vehicle`]
    /// for the typed transforms.
    pub fn camera_from_vehicle(&self, side: Side) -> Transform<Optical, Vehicle> {
        let iso = match side {
            Side::Left => self.left_from_vehicle.isometry(),
            Side::Right => self.right_from_vehicle.isometry(),
        };
        Transform::from_isometry(*iso)
    }

    /// Maps Σ_H into the left camera's optical frame.
    pub fn left_from_vehicle(&self) -> Transform<LeftOptical, Vehicle> {
        self.left_from_vehicle
    }

    /// Maps Σ_H into the right camera's optical frame.
    pub fn right_from_vehicle(&self) -> Transform<RightOptical, Vehicle> {
        self.right_from_vehicle
    }

    /// The stereo extrinsics `X_right = R X_left + T`: the left camera's
    /// optical frame into the right one's.
    ///
    /// ```
    /// use seadock_core::camera::StereoRig;
    /// use seadock_core::geometry::{LeftOptical, Point};
    ///
    /// let rig = StereoRig::paper();
    /// let ahead = Point::<LeftOptical>::new(0.0, 0.0, 600.0);
    /// // The right camera sits 178 mm to the right: the point is on its left.
    /// let seen_right = rig.right_from_left().apply(&ahead);
    /// assert!((seen_right.mm().x + 178.0).abs() < 1e-9);
    /// ```
    ///
    /// The same code with a point of the right camera does not compile (it
    /// differs from the example above in the frame alone, so that it cannot
    /// fail to compile for another reason):
    ///
    /// ```compile_fail,E0308
    /// use seadock_core::camera::StereoRig;
    /// use seadock_core::geometry::{RightOptical, Point};
    ///
    /// let rig = StereoRig::paper();
    /// let ahead = Point::<RightOptical>::new(0.0, 0.0, 600.0);
    /// // The right camera sits 178 mm to the right: the point is on its left.
    /// let seen_right = rig.right_from_left().apply(&ahead);
    /// assert!((seen_right.mm().x + 178.0).abs() < 1e-9);
    /// ```
    pub fn right_from_left(&self) -> Transform<RightOptical, LeftOptical> {
        self.right_from_left
    }

    /// The distance between the optical centres, millimetres.
    pub fn baseline_mm(&self) -> f64 {
        self.right_from_left.translation_mm().norm()
    }

    /// The pose of the left optical frame in Σ_H.
    pub fn left_camera_in_vehicle(&self) -> Transform<Vehicle, LeftOptical> {
        self.left_from_vehicle.inverse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    #[test]
    fn default_mount_puts_the_left_camera_to_port() {
        let rig = StereoRig::paper();
        let left = rig.left_camera_in_vehicle().translation_mm();
        assert!(
            (left - Vector3::new(0.0, -89.0, 0.0)).norm() < 1e-9,
            "{left}"
        );
        // A point 600 mm ahead on the centre line sits at x_c = +89 in the left camera.
        let ahead = Point::new(600.0, 0.0, 0.0);
        let p = rig.left_from_vehicle().apply(&ahead);
        assert!((p.mm().coords - Vector3::new(89.0, 0.0, 600.0)).norm() < 1e-9);
        let q = rig.right_from_vehicle().apply(&ahead);
        assert!((q.mm().coords - Vector3::new(-89.0, 0.0, 600.0)).norm() < 1e-9);
        // The run-time-sided transforms are the same ones.
        assert_eq!(
            rig.camera_from_vehicle(Side::Left).apply(&ahead).mm(),
            p.mm()
        );
        assert_eq!(
            rig.camera_from_vehicle(Side::Right).apply(&ahead).mm(),
            q.mm()
        );
        assert!((rig.right_from_left().apply(&p).mm() - q.mm()).norm() < 1e-9);
        // Down in Σ_H is down in the image.
        let d = rig
            .camera_from_vehicle(Side::Left)
            .apply(&Point::new(600.0, 0.0, 50.0));
        assert!(d.mm().y > 0.0);
    }

    #[test]
    fn pinhole_projection_matches_hand_computation() {
        let cam = Camera::paper();
        let px = cam
            .project(&Point::<LeftOptical>::new(100.0, -50.0, 500.0))
            .unwrap();
        assert!((px.u - (600.0 * 0.2 + 319.5)).abs() < 1e-12);
        assert!((px.v - (600.0 * -0.1 + 239.5)).abs() < 1e-12);
        assert!(
            cam.project(&Point::<LeftOptical>::new(0.0, 0.0, -1.0))
                .is_none()
        );
    }

    #[test]
    fn distorted_projection_matches_hand_computation() {
        let intrinsics =
            Intrinsics::from_matrix([[800.0, 0.0, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]])
                .unwrap();
        let distortion = Distortion::from_opencv(&[-0.3, 0.1, 0.001, -0.002, 0.01]).unwrap();
        let cam = Camera::new(640, 480, intrinsics, distortion).unwrap();
        // (x, y) = (0.2, -0.1) distorts to (0.19675025, -0.098542...) (see distortion tests).
        let px = cam
            .project(&Point::<LeftOptical>::new(200.0, -100.0, 1000.0))
            .unwrap();
        let r2: f64 = 0.05;
        let radial = 1.0 - 0.3 * r2 + 0.1 * r2 * r2 + 0.01 * r2 * r2 * r2;
        let yd = -0.1 * radial + 0.001 * (r2 + 0.02) + 2.0 * -0.002 * 0.2 * -0.1;
        assert!(
            (px.u - (800.0 * 0.196_750_25 + 320.0)).abs() < 1e-6,
            "{}",
            px.u
        );
        assert!((px.v - (810.0 * yd + 240.0)).abs() < 1e-9);
        // And the ray back through that pixel points at the original point.
        let ray = cam.ray(px).unwrap();
        let expected = Vector3::new(0.2, -0.1, 1.0).normalize();
        assert!((ray - expected).norm() < 1e-9);
    }

    #[test]
    fn skewed_intrinsics_invert() {
        let k =
            Intrinsics::from_matrix([[700.0, 2.0, 300.0], [0.0, 705.0, 250.0], [0.0, 0.0, 1.0]])
                .unwrap();
        let px = k.to_pixel(0.1, 0.2);
        let (x, y) = k.to_normalized(px);
        assert!((x - 0.1).abs() < 1e-12 && (y - 0.2).abs() < 1e-12);
        assert!(
            Intrinsics::from_matrix([[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]).is_err()
        );
    }
}
