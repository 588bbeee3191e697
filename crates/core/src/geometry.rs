//! Frames, points and rigid transforms that carry their frame in their type, and
//! the paper's pose parameterisation φ = (x, y, z, ε1, ε2, ε3).
//!
//! All lengths are millimetres. A [`Point<F>`] is a point expressed in frame `F`;
//! a [`Transform<To, From>`] maps coordinates expressed in `From` to coordinates
//! expressed in `To`, which is the same thing as *the pose of `From` in `To`*.
//! Composition only type-checks when the frames chain:
//! `Transform<A, B> * Transform<B, C> = Transform<A, C>`; each camera has its
//! own optical frame ([`LeftOptical`], [`RightOptical`]), so a point of one
//! camera cannot be mapped by a transform of the other.
//!
//! ```
//! use nalgebra::Vector3;
//! use seadock_core::geometry::{
//!     Marker, MarkerPose, Point, PoseParams, Transform, Vehicle, rotation_from_rpy_deg,
//! };
//!
//! // The marker 600 mm ahead, turned 90° about the vehicle's z axis (down).
//! let pose: MarkerPose =
//!     Transform::from_parts(Vector3::new(600.0, 0.0, 0.0), rotation_from_rpy_deg(0.0, 0.0, 90.0));
//! let p: Point<Vehicle> = pose * Point::<Marker>::new(10.0, 0.0, 0.0);
//! assert!((p.mm().y - 10.0).abs() < 1e-12); // x_M lies along y_H
//! assert!(pose.inverse().apply(&p).distance(&Point::new(10.0, 0.0, 0.0)) < 1e-12);
//!
//! // The paper's parameters φ: the position and the quaternion's vector part.
//! let phi = PoseParams::from_pose(&pose);
//! assert!((phi.epsilon[2] - (45f64).to_radians().sin()).abs() < 1e-12);
//! ```

use std::fmt;
use std::marker::PhantomData;
use std::ops::Mul;

use nalgebra::{
    Isometry3, Matrix3, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3,
};

/// A coordinate frame, known at compile time.
pub trait Frame: 'static {
    /// The frame's name as the paper writes it.
    const NAME: &'static str;
}

/// Σ_H, the vehicle frame (marine FRD: x forward, y starboard, z down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Vehicle;
impl Frame for Vehicle {
    const NAME: &'static str = "Σ_H";
}

/// Σ_M, the marker frame in which the marker file gives its ball centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Marker;
impl Frame for Marker {
    const NAME: &'static str = "Σ_M";
}

/// A camera's optical frame (OpenCV: x right, y down, z along the optical
/// axis): what a camera projects from.
pub trait CameraFrame: Frame {}

/// The left camera's optical frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeftOptical;
impl Frame for LeftOptical {
    const NAME: &'static str = "left optical";
}
impl CameraFrame for LeftOptical {}

/// The right camera's optical frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RightOptical;
impl Frame for RightOptical {
    const NAME: &'static str = "right optical";
}
impl CameraFrame for RightOptical {}

/// The optical frame of a camera picked at run time (by a
/// [`Side`](crate::camera::Side)), for code that treats both cameras alike.
/// Its points mix with neither [`LeftOptical`] nor [`RightOptical`] ones;
/// where the camera is known when writing the code, use those, and the
/// compiler checks that a point meets only transforms of its own camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Optical;
impl Frame for Optical {
    const NAME: &'static str = "optical";
}
impl CameraFrame for Optical {}

/// A point in frame `F`, in millimetres.
pub struct Point<F> {
    mm: Point3<f64>,
    frame: PhantomData<fn() -> F>,
}

impl<F> Clone for Point<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for Point<F> {}
impl<F> PartialEq for Point<F> {
    fn eq(&self, other: &Self) -> bool {
        self.mm == other.mm
    }
}
impl<F: Frame> fmt::Debug for Point<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Point<{}>({}, {}, {}) mm",
            F::NAME,
            self.mm.x,
            self.mm.y,
            self.mm.z
        )
    }
}

impl<F> Point<F> {
    /// The point with coordinates `(x, y, z)` millimetres in `F`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_mm(Point3::new(x, y, z))
    }

    /// Wraps nalgebra coordinates (millimetres) as a point of `F`.
    pub fn from_mm(mm: Point3<f64>) -> Self {
        Point {
            mm,
            frame: PhantomData,
        }
    }

    /// The coordinates in millimetres.
    pub fn mm(&self) -> &Point3<f64> {
        &self.mm
    }

    /// The coordinates as an array, millimetres.
    pub fn to_array(&self) -> [f64; 3] {
        [self.mm.x, self.mm.y, self.mm.z]
    }

    /// Euclidean distance to another point of the same frame, millimetres.
    pub fn distance(&self, other: &Point<F>) -> f64 {
        (self.mm - other.mm).norm()
    }
}

/// A rigid transform taking coordinates in `From` to coordinates in `To`; read
/// it as the pose of frame `From` expressed in frame `To`.
pub struct Transform<To, From> {
    iso: Isometry3<f64>,
    frames: PhantomData<fn() -> (To, From)>,
}

impl<To, From> Clone for Transform<To, From> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<To, From> Copy for Transform<To, From> {}
impl<To: Frame, From: Frame> fmt::Debug for Transform<To, From> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = self.iso.translation.vector;
        let q = self.quaternion_wxyz();
        write!(
            f,
            "Transform<{} ← {}>(t = [{}, {}, {}] mm, q = {:?})",
            To::NAME,
            From::NAME,
            t.x,
            t.y,
            t.z,
            q
        )
    }
}

impl<To, From> Transform<To, From> {
    /// Wraps a nalgebra isometry (translation in millimetres).
    pub fn from_isometry(iso: Isometry3<f64>) -> Self {
        Transform {
            iso,
            frames: PhantomData,
        }
    }

    /// The transform with rotation `rotation` followed by translation
    /// `translation_mm`: `p_to = R p_from + t`.
    pub fn from_parts(translation_mm: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self::from_isometry(Isometry3::from_parts(
            Translation3::from(translation_mm),
            rotation,
        ))
    }

    /// The identity (the frames coincide).
    pub fn identity() -> Self {
        Self::from_isometry(Isometry3::identity())
    }

    /// The underlying nalgebra isometry.
    pub fn isometry(&self) -> &Isometry3<f64> {
        &self.iso
    }

    /// The translation part: the origin of `From` in `To`, millimetres.
    pub fn translation_mm(&self) -> Vector3<f64> {
        self.iso.translation.vector
    }

    /// The rotation part.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        self.iso.rotation
    }

    /// The rotation as a matrix.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        *self.iso.rotation.to_rotation_matrix().matrix()
    }

    /// The rotation as `[w, x, y, z]` with `w >= 0` (the contract's convention).
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        let q = self.iso.rotation.into_inner();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    /// The inverse transform: the pose of `To` in `From`.
    pub fn inverse(&self) -> Transform<From, To> {
        Transform::from_isometry(self.iso.inverse())
    }

    /// Maps a point of `From` into `To`.
    pub fn apply(&self, p: &Point<From>) -> Point<To> {
        Point::from_mm(self.iso * p.mm)
    }

    /// Rotation angle between two transforms of the same frames, degrees.
    pub fn angle_to_deg(&self, other: &Transform<To, From>) -> f64 {
        self.iso.rotation.angle_to(&other.iso.rotation).to_degrees()
    }
}

impl<A, B, C> Mul<Transform<B, C>> for Transform<A, B> {
    type Output = Transform<A, C>;
    fn mul(self, rhs: Transform<B, C>) -> Transform<A, C> {
        Transform::from_isometry(self.iso * rhs.iso)
    }
}

impl<A, B> Mul<Point<B>> for Transform<A, B> {
    type Output = Point<A>;
    fn mul(self, rhs: Point<B>) -> Point<A> {
        self.apply(&rhs)
    }
}

/// The pose of the marker in the vehicle frame, Σ_M in Σ_H: what RM-GA searches.
pub type MarkerPose = Transform<Vehicle, Marker>;

/// A rotation from roll, pitch and yaw in degrees, applied in that order about
/// the fixed x, y and z axes (`R = Rz(yaw) Ry(pitch) Rx(roll)`, the marine and
/// aerospace ZYX convention).
pub fn rotation_from_rpy_deg(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians())
}

/// A unit quaternion from `[w, x, y, z]`; `None` unless it has unit length
/// (within 1e-3) and finite components.
pub fn quaternion_from_wxyz(q: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    if q.iter().any(|c| !c.is_finite()) {
        return None;
    }
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    if (quat.norm() - 1.0).abs() > 1e-3 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(quat))
}

/// A rotation from a 3×3 matrix given row by row; `None` unless the matrix is
/// orthonormal with determinant +1 (within 1e-3).
pub fn rotation_from_rows(rows: [[f64; 3]; 3]) -> Option<UnitQuaternion<f64>> {
    let m = Matrix3::from_fn(|r, c| rows[r][c]);
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let orthonormal = (m.transpose() * m - Matrix3::identity()).abs().max() < 1e-3;
    if !orthonormal || (m.determinant() - 1.0).abs() > 1e-3 {
        return None;
    }
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix(&m),
    ))
}

/// The paper's pose parameterisation φ = (x, y, z, ε1, ε2, ε3) of Σ_M in Σ_H
/// (section 4.3.1): the position in millimetres and the vector part ε of the
/// unit quaternion, whose scalar part is `w = sqrt(1 - |ε|²) >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseParams {
    /// Position of the origin of Σ_M in Σ_H, millimetres.
    pub position_mm: [f64; 3],
    /// Vector part (ε1, ε2, ε3) of the orientation quaternion.
    pub epsilon: [f64; 3],
}

impl PoseParams {
    /// `|ε|²`; above 1 the parameters describe no rotation.
    pub fn epsilon_norm_squared(&self) -> f64 {
        self.epsilon.iter().map(|e| e * e).sum()
    }

    /// Whether ε is the vector part of some unit quaternion (`|ε| <= 1`).
    pub fn is_valid(&self) -> bool {
        self.epsilon_norm_squared() <= 1.0
    }

    /// The quaternion `[w, ε1, ε2, ε3]`, or `None` if `|ε| > 1`.
    pub fn quaternion_wxyz(&self) -> Option<[f64; 4]> {
        let n2 = self.epsilon_norm_squared();
        (n2 <= 1.0).then(|| {
            let [e1, e2, e3] = self.epsilon;
            [(1.0 - n2).sqrt(), e1, e2, e3]
        })
    }

    /// The rotation matrix of the quaternion, or `None` if `|ε| > 1`.
    /// Written out from `[w, ε]` (no normalisation, no allocation) because the
    /// fitness calls it once per gene.
    #[inline]
    pub fn rotation_matrix(&self) -> Option<Matrix3<f64>> {
        let [w, x, y, z] = self.quaternion_wxyz()?;
        // Matrix3::new takes the entries row by row.
        Some(Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ))
    }

    /// The pose as a transform, or `None` if `|ε| > 1`.
    pub fn to_pose(&self) -> Option<MarkerPose> {
        let [w, x, y, z] = self.quaternion_wxyz()?;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        Some(Transform::from_parts(Vector3::from(self.position_mm), q))
    }

    /// The parameters of a pose, choosing the quaternion sign with `w >= 0`.
    pub fn from_pose(pose: &MarkerPose) -> Self {
        let [_, x, y, z] = pose.quaternion_wxyz();
        let t = pose.translation_mm();
        PoseParams {
            position_mm: [t.x, t.y, t.z],
            epsilon: [x, y, z],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_params_round_trip_through_transform() {
        let q = rotation_from_rpy_deg(5.0, -8.0, 20.0);
        let pose = MarkerPose::from_parts(Vector3::new(600.0, -20.0, 35.0), q);
        let phi = PoseParams::from_pose(&pose);
        let back = phi.to_pose().unwrap();
        assert!(back.angle_to_deg(&pose) < 1e-9);
        assert!((back.translation_mm() - pose.translation_mm()).norm() < 1e-12);
        let r = phi.rotation_matrix().unwrap();
        assert!((r - pose.rotation_matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn epsilon_beyond_unit_norm_is_invalid() {
        let phi = PoseParams {
            position_mm: [0.0; 3],
            epsilon: [0.8, 0.7, 0.0],
        };
        assert!(!phi.is_valid());
        assert!(phi.to_pose().is_none());
    }

    #[test]
    fn quaternion_sign_is_normalised_to_positive_w() {
        let q = UnitQuaternion::from_quaternion(Quaternion::new(-0.9, 0.1, 0.3, 0.2));
        let t = MarkerPose::from_parts(Vector3::zeros(), q);
        assert!(t.quaternion_wxyz()[0] > 0.0);
    }

    #[test]
    fn composition_chains_frames() {
        let marker_in_vehicle: Transform<Vehicle, Marker> = Transform::from_parts(
            Vector3::new(600.0, 0.0, 0.0),
            rotation_from_rpy_deg(0.0, 0.0, 90.0),
        );
        let vehicle_in_camera: Transform<Optical, Vehicle> =
            Transform::from_parts(Vector3::new(0.0, 0.0, -10.0), UnitQuaternion::identity());
        let marker_in_camera: Transform<Optical, Marker> = vehicle_in_camera * marker_in_vehicle;
        let p = marker_in_camera * Point::<Marker>::new(1.0, 0.0, 0.0);
        // Yaw 90° turns the marker's x axis onto the vehicle's y axis.
        assert!((p.mm() - Point3::new(600.0, 1.0, -10.0)).norm() < 1e-12);
        let back = marker_in_camera.inverse() * p;
        assert!((back.mm() - Point3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }
}
