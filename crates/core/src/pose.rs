//! Frame-typed rigid transforms, rotations, points and vectors.
//!
//! `Pose<To, From>` maps coordinates expressed in `From` to coordinates expressed in `To`
//! (`ned_from_body: Pose<Ned, Body>`). Composition only compiles when the inner frames agree:
//!
//! ```
//! use touchdown_core::{Pose, Point, Ned, Body, Camera};
//! let ned_from_body: Pose<Ned, Body> = Pose::identity();
//! let body_from_camera: Pose<Body, Camera> = Pose::from_translation([0.0, 0.0, 0.1]);
//! let ned_from_camera: Pose<Ned, Camera> = ned_from_body * body_from_camera;
//! let p_ned: Point<Ned> = ned_from_camera * Point::<Camera>::new(0.0, 0.0, 1.0);
//! assert!((p_ned.z() - 1.1).abs() < 1e-12);
//! ```
//!
//! ```compile_fail
//! use touchdown_core::{Pose, Ned, Body, Camera};
//! let a: Pose<Ned, Body> = Pose::identity();
//! let b: Pose<Ned, Camera> = Pose::identity();
//! let _ = a * b; // Body != Ned: does not compile
//! ```
//!
//! Points and vectors are kept apart: a [`Vector`] is only rotated, never translated.

use std::fmt;
use std::marker::PhantomData;
use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::frames::Frame;

/// A point with coordinates expressed in frame `F` (metres).
#[derive(Copy, Clone, PartialEq)]
pub struct Point<F: Frame> {
    /// Coordinates in `F`.
    pub coords: Vector3<f64>,
    _frame: PhantomData<F>,
}

/// A free vector (direction, velocity, displacement) expressed in frame `F`.
#[derive(Copy, Clone, PartialEq)]
pub struct Vector<F: Frame> {
    /// Components in `F`.
    pub v: Vector3<f64>,
    _frame: PhantomData<F>,
}

/// A rotation taking components in `From` to components in `To`.
#[derive(Copy, Clone, PartialEq)]
pub struct Rotation<To: Frame, From: Frame> {
    /// The rotation as a unit quaternion.
    pub q: UnitQuaternion<f64>,
    _frames: PhantomData<(To, From)>,
}

/// A rigid transform taking coordinates in `From` to coordinates in `To`.
#[derive(Copy, Clone, PartialEq)]
pub struct Pose<To: Frame, From: Frame> {
    /// The rigid transform (rotation then translation): `p_to = R · p_from + t`.
    pub iso: Isometry3<f64>,
    _frames: PhantomData<(To, From)>,
}

impl<F: Frame> Point<F> {
    /// A point from its three coordinates in `F`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }
    /// A point from a coordinate vector in `F`.
    pub fn from_vector(coords: Vector3<f64>) -> Self {
        Self { coords, _frame: PhantomData }
    }
    /// The origin of `F`.
    pub fn origin() -> Self {
        Self::from_vector(Vector3::zeros())
    }
    /// First coordinate.
    pub fn x(&self) -> f64 {
        self.coords.x
    }
    /// Second coordinate.
    pub fn y(&self) -> f64 {
        self.coords.y
    }
    /// Third coordinate.
    pub fn z(&self) -> f64 {
        self.coords.z
    }
    /// True when every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.coords.iter().all(|c| c.is_finite())
    }
}

impl<F: Frame> Vector<F> {
    /// A vector from its three components in `F`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }
    /// A vector from nalgebra components in `F`.
    pub fn from_vector(v: Vector3<f64>) -> Self {
        Self { v, _frame: PhantomData }
    }
    /// The zero vector.
    pub fn zeros() -> Self {
        Self::from_vector(Vector3::zeros())
    }
    /// Euclidean norm.
    pub fn norm(&self) -> f64 {
        self.v.norm()
    }
}

impl<F: Frame> Sub for Point<F> {
    type Output = Vector<F>;
    fn sub(self, rhs: Self) -> Vector<F> {
        Vector::from_vector(self.coords - rhs.coords)
    }
}
impl<F: Frame> Add<Vector<F>> for Point<F> {
    type Output = Point<F>;
    fn add(self, rhs: Vector<F>) -> Point<F> {
        Point::from_vector(self.coords + rhs.v)
    }
}
impl<F: Frame> Add for Vector<F> {
    type Output = Vector<F>;
    fn add(self, rhs: Self) -> Self {
        Vector::from_vector(self.v + rhs.v)
    }
}
impl<F: Frame> Sub for Vector<F> {
    type Output = Vector<F>;
    fn sub(self, rhs: Self) -> Self {
        Vector::from_vector(self.v - rhs.v)
    }
}
impl<F: Frame> Neg for Vector<F> {
    type Output = Vector<F>;
    fn neg(self) -> Self {
        Vector::from_vector(-self.v)
    }
}
impl<F: Frame> Mul<f64> for Vector<F> {
    type Output = Vector<F>;
    fn mul(self, k: f64) -> Self {
        Vector::from_vector(self.v * k)
    }
}

impl<To: Frame, From: Frame> Rotation<To, From> {
    /// The identity rotation (the two frames share their axes).
    pub fn identity() -> Self {
        Self::from_quaternion(UnitQuaternion::identity())
    }
    /// From a unit quaternion.
    pub fn from_quaternion(q: UnitQuaternion<f64>) -> Self {
        Self { q, _frames: PhantomData }
    }
    /// From a rotation matrix (re-orthonormalised through the quaternion).
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        Self::from_quaternion(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(m)))
    }
    /// The 3×3 matrix whose columns are the `From` axes expressed in `To`.
    pub fn matrix(&self) -> Matrix3<f64> {
        *self.q.to_rotation_matrix().matrix()
    }
    /// The inverse rotation.
    pub fn inverse(&self) -> Rotation<From, To> {
        Rotation::from_quaternion(self.q.inverse())
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Rotation<B, C>> for Rotation<A, B> {
    type Output = Rotation<A, C>;
    fn mul(self, rhs: Rotation<B, C>) -> Rotation<A, C> {
        Rotation::from_quaternion(self.q * rhs.q)
    }
}
impl<To: Frame, From: Frame> Mul<Vector<From>> for Rotation<To, From> {
    type Output = Vector<To>;
    fn mul(self, rhs: Vector<From>) -> Vector<To> {
        Vector::from_vector(self.q * rhs.v)
    }
}

impl<To: Frame, From: Frame> Pose<To, From> {
    /// The identity transform.
    pub fn identity() -> Self {
        Self::from_isometry(Isometry3::identity())
    }
    /// From an nalgebra isometry (`p_to = iso * p_from`).
    pub fn from_isometry(iso: Isometry3<f64>) -> Self {
        Self { iso, _frames: PhantomData }
    }
    /// From a rotation and the position of the `From` origin expressed in `To`.
    pub fn from_parts(rotation: Rotation<To, From>, origin_of_from_in_to: Vector3<f64>) -> Self {
        Self::from_isometry(Isometry3::from_parts(Translation3::from(origin_of_from_in_to), rotation.q))
    }
    /// A pure translation.
    pub fn from_translation(t: [f64; 3]) -> Self {
        Self::from_parts(Rotation::identity(), Vector3::from(t))
    }
    /// The rotation part.
    pub fn rotation(&self) -> Rotation<To, From> {
        Rotation::from_quaternion(self.iso.rotation)
    }
    /// The translation part: the origin of `From` expressed in `To`.
    pub fn translation(&self) -> Vector3<f64> {
        self.iso.translation.vector
    }
    /// The origin of `From` as a point of `To`.
    pub fn origin(&self) -> Point<To> {
        Point::from_vector(self.translation())
    }
    /// The inverse transform.
    pub fn inverse(&self) -> Pose<From, To> {
        Pose::from_isometry(self.iso.inverse())
    }
    /// The 4×4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> nalgebra::Matrix4<f64> {
        self.iso.to_homogeneous()
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Pose<B, C>> for Pose<A, B> {
    type Output = Pose<A, C>;
    fn mul(self, rhs: Pose<B, C>) -> Pose<A, C> {
        Pose::from_isometry(self.iso * rhs.iso)
    }
}
impl<To: Frame, From: Frame> Mul<Point<From>> for Pose<To, From> {
    type Output = Point<To>;
    fn mul(self, rhs: Point<From>) -> Point<To> {
        Point::from_vector((self.iso * Point3::from(rhs.coords)).coords)
    }
}
impl<To: Frame, From: Frame> Mul<Vector<From>> for Pose<To, From> {
    type Output = Vector<To>;
    fn mul(self, rhs: Vector<From>) -> Vector<To> {
        Vector::from_vector(self.iso.rotation * rhs.v)
    }
}

impl<F: Frame> fmt::Debug for Point<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Point<{}>({}, {}, {})", F::NAME, self.coords.x, self.coords.y, self.coords.z)
    }
}
impl<F: Frame> fmt::Debug for Vector<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Vector<{}>({}, {}, {})", F::NAME, self.v.x, self.v.y, self.v.z)
    }
}
impl<To: Frame, From: Frame> fmt::Debug for Rotation<To, From> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Rotation<{}←{}>({:?})", To::NAME, From::NAME, self.q)
    }
}
impl<To: Frame, From: Frame> fmt::Debug for Pose<To, From> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Pose<{}←{}>({:?})", To::NAME, From::NAME, self.iso)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{Body, Camera, Ned};

    #[test]
    fn composition_matches_matrix_product_and_inverse_undoes() {
        let a: Pose<Ned, Body> = Pose::from_parts(
            Rotation::from_quaternion(UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7)),
            Vector3::new(1.0, 2.0, -3.0),
        );
        let b: Pose<Body, Camera> = Pose::from_parts(
            Rotation::from_quaternion(UnitQuaternion::from_euler_angles(-0.4, 0.3, 1.1)),
            Vector3::new(0.0, 0.1, 0.2),
        );
        let ab = a * b;
        let m = a.to_homogeneous() * b.to_homogeneous();
        assert!((ab.to_homogeneous() - m).abs().max() < 1e-12);
        let p = Point::<Camera>::new(0.3, -0.5, 4.0);
        let back = ab.inverse() * (ab * p);
        assert!((back.coords - p.coords).norm() < 1e-12);
        // vectors are rotated but not translated
        let v = Vector::<Camera>::new(0.0, 0.0, 1.0);
        assert!(((ab * v).v - ab.rotation().matrix() * v.v).norm() < 1e-12);
    }
}
