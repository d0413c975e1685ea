//! 3-vectors and 3×3 matrices over any [`Scalar`], written out component by
//! component so that every operation goes through the scalar type (counted,
//! or folded symbolically). A matrix-vector product is 9 multiplications and
//! 6 additions, a cross product 6 and 3, as in the generic code.

use crate::scalar::Scalar;

/// A 3-vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3<S>(pub [S; 3]);

/// A 3×3 matrix, row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M3<S>(pub [[S; 3]; 3]);

impl<S: Scalar> V3<S> {
    /// (x, y, z).
    pub fn new(x: S, y: S, z: S) -> Self {
        V3([x, y, z])
    }

    /// The zero vector.
    pub fn zero() -> Self {
        let z = S::constant(0.0);
        V3([z, z, z])
    }

    /// (0, 0, v).
    pub fn along_z(v: S) -> Self {
        let z = S::constant(0.0);
        V3([z, z, v])
    }

    /// x, y, z.
    pub fn x(&self) -> S {
        self.0[0]
    }
    /// y.
    pub fn y(&self) -> S {
        self.0[1]
    }
    /// z.
    pub fn z(&self) -> S {
        self.0[2]
    }

    /// self + b.
    pub fn add(&self, b: &Self) -> Self {
        V3([self.0[0] + b.0[0], self.0[1] + b.0[1], self.0[2] + b.0[2]])
    }

    /// self − b.
    pub fn sub(&self, b: &Self) -> Self {
        V3([self.0[0] - b.0[0], self.0[1] - b.0[1], self.0[2] - b.0[2]])
    }

    /// −self.
    pub fn neg(&self) -> Self {
        V3([-self.0[0], -self.0[1], -self.0[2]])
    }

    /// self · s.
    pub fn scale(&self, s: S) -> Self {
        V3([self.0[0] * s, self.0[1] * s, self.0[2] * s])
    }

    /// self × b.
    pub fn cross(&self, b: &Self) -> Self {
        let (a, b) = (&self.0, &b.0);
        V3([
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ])
    }

    /// self · b.
    pub fn dot(&self, b: &Self) -> S {
        self.0[0] * b.0[0] + self.0[1] * b.0[1] + self.0[2] * b.0[2]
    }
}

impl<S: Scalar> M3<S> {
    /// The zero matrix.
    pub fn zero() -> Self {
        let z = S::constant(0.0);
        M3([[z; 3]; 3])
    }

    /// The identity.
    pub fn identity() -> Self {
        let (z, o) = (S::constant(0.0), S::constant(1.0));
        M3([[o, z, z], [z, o, z], [z, z, o]])
    }

    /// Rotation about z given (sin, cos).
    pub fn rot_z(s: S, c: S) -> Self {
        let (z, o) = (S::constant(0.0), S::constant(1.0));
        M3([[c, -s, z], [s, c, z], [z, z, o]])
    }

    /// Column `j`.
    pub fn column(&self, j: usize) -> V3<S> {
        V3([self.0[0][j], self.0[1][j], self.0[2][j]])
    }

    /// Transpose.
    pub fn transpose(&self) -> Self {
        let m = &self.0;
        M3([
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ])
    }

    /// self · v.
    pub fn mul_v(&self, v: &V3<S>) -> V3<S> {
        let row = |r: &[S; 3]| r[0] * v.0[0] + r[1] * v.0[1] + r[2] * v.0[2];
        V3([row(&self.0[0]), row(&self.0[1]), row(&self.0[2])])
    }

    /// selfᵀ · v.
    pub fn tr_mul_v(&self, v: &V3<S>) -> V3<S> {
        self.transpose().mul_v(v)
    }

    /// self · b.
    pub fn mul_m(&self, b: &Self) -> Self {
        let mut out = Self::zero();
        for r in 0..3 {
            for c in 0..3 {
                out.0[r][c] = self.0[r][0] * b.0[0][c] + self.0[r][1] * b.0[1][c] + self.0[r][2] * b.0[2][c];
            }
        }
        out
    }

    /// self + b.
    pub fn add(&self, b: &Self) -> Self {
        let mut out = *self;
        for r in 0..3 {
            for c in 0..3 {
                out.0[r][c] = self.0[r][c] + b.0[r][c];
            }
        }
        out
    }

    /// self − b.
    pub fn sub(&self, b: &Self) -> Self {
        let mut out = *self;
        for r in 0..3 {
            for c in 0..3 {
                out.0[r][c] = self.0[r][c] - b.0[r][c];
            }
        }
        out
    }

    /// self · s.
    pub fn scale(&self, s: S) -> Self {
        let mut out = *self;
        for row in out.0.iter_mut() {
            for v in row.iter_mut() {
                *v = *v * s;
            }
        }
        out
    }

    /// The skew matrix `[v]×`.
    pub fn skew(v: &V3<S>) -> Self {
        let z = S::constant(0.0);
        let [x, y, w] = v.0;
        M3([[z, -w, y], [w, z, -x], [-y, x, z]])
    }

    /// A symmetric matrix from its upper triangle (xx, xy, xz, yy, yz, zz):
    /// the lower entries are the same scalars.
    pub fn symmetric(u: [S; 6]) -> Self {
        let [xx, xy, xz, yy, yz, zz] = u;
        M3([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    }

    /// `self · a · selfᵀ` for symmetric `a`, computing only the upper
    /// triangle (the result is symmetric).
    pub fn congruence_symmetric(&self, a: &Self) -> Self {
        let b = self.mul_m(a);
        let e = |r: usize, c: usize| {
            b.0[r][0] * self.0[c][0] + b.0[r][1] * self.0[c][1] + b.0[r][2] * self.0[c][2]
        };
        M3::symmetric([e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)])
    }
}
