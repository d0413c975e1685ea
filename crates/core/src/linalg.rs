//! Fixed-size linear algebra: 3-vectors, 3×3 matrices, rigid transforms and
//! joint-space vectors sized by the number of joints. No heap types.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A 3-vector (f64).
pub type Vec3 = Vector3<f64>;
/// A 3×3 matrix (f64).
pub type Mat3 = Matrix3<f64>;
/// A joint-space vector of `N` joints.
pub type JointVector<const N: usize> = SVector<f64, N>;
/// A joint-space `N`×`N` matrix.
pub type JointMatrix<const N: usize> = SMatrix<f64, N, N>;

/// Sine and cosine, exact (0, ±1) at multiples of π/2.
///
/// DH twists of ±π/2 then give rotation matrices whose entries are exactly
/// 0 or ±1, which the customized dynamics rely on to drop terms.
pub fn exact_sin_cos(angle: f64) -> (f64, f64) {
    let quarter = angle / core::f64::consts::FRAC_PI_2;
    let k = libm::round(quarter);
    if libm::fabs(quarter - k) < 1e-12 {
        match (k as i64).rem_euclid(4) {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        (libm::sin(angle), libm::cos(angle))
    }
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A rigid transform: a point `x` in the child frame is `rotation * x +
/// translation` in the parent frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation parent ← child.
    pub rotation: Mat3,
    /// Origin of the child frame, in parent coordinates.
    pub translation: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Transform = Transform {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Rotation about x by `angle` (exact at multiples of π/2).
    pub fn rot_x(angle: f64) -> Self {
        let (s, c) = exact_sin_cos(angle);
        Self::from_rotation(Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
    }

    /// Rotation about y by `angle` (exact at multiples of π/2).
    pub fn rot_y(angle: f64) -> Self {
        let (s, c) = exact_sin_cos(angle);
        Self::from_rotation(Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c))
    }

    /// Rotation about z by `angle` (exact at multiples of π/2).
    pub fn rot_z(angle: f64) -> Self {
        let (s, c) = exact_sin_cos(angle);
        Self::from_rotation(Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
    }

    /// A pure translation.
    pub fn translation(x: f64, y: f64, z: f64) -> Self {
        Transform {
            rotation: Mat3::identity(),
            translation: Vec3::new(x, y, z),
        }
    }

    /// A pure rotation.
    pub fn from_rotation(rotation: Mat3) -> Self {
        Transform {
            rotation,
            translation: Vec3::zeros(),
        }
    }

    /// Translation `xyz` then roll-pitch-yaw `rpy` (URDF convention:
    /// R = Rz(yaw) Ry(pitch) Rx(roll)).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Self::rot_z(rpy[2])
            .then(&Self::rot_y(rpy[1]))
            .then(&Self::rot_x(rpy[0]));
        Transform {
            rotation: r.rotation,
            translation: Vec3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// `self` followed by `next` (next expressed in self's child frame).
    pub fn then(&self, next: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * next.rotation,
            translation: self.rotation * next.translation + self.translation,
        }
    }

    /// Maps a point from child to parent coordinates.
    pub fn apply(&self, point: &Vec3) -> Vec3 {
        self.rotation * point + self.translation
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn quarter_turns_are_exact() {
        assert_eq!(exact_sin_cos(core::f64::consts::FRAC_PI_2), (1.0, 0.0));
        assert_eq!(exact_sin_cos(-core::f64::consts::FRAC_PI_2), (-1.0, 0.0));
        assert_eq!(exact_sin_cos(core::f64::consts::PI), (0.0, -1.0));
        let (s, c) = exact_sin_cos(0.3);
        assert!((s - libm::sin(0.3)).abs() < 1e-16 && (c - libm::cos(0.3)).abs() < 1e-16);
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vec3::new(1.0, -2.0, 0.5);
        let b = Vec3::new(0.3, 0.7, -1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn compose_then_apply() {
        let t = Transform::translation(1.0, 0.0, 0.0).then(&Transform::rot_z(core::f64::consts::FRAC_PI_2));
        let p = t.apply(&Vec3::new(1.0, 0.0, 0.0));
        assert!((p - Vec3::new(1.0, 1.0, 0.0)).norm() < 1e-15);
    }
}
