//! Forward-mode automatic differentiation with dual numbers.
//!
//! A [`Dual<T>`] is `re + eps·ε` with ε² = 0, so `f(x + ε) = f(x) + f'(x) ε`
//! exactly (up to rounding): no step size, no truncation error. Nesting
//! (`Dual<Dual<f64>>`) gives two independent infinitesimals ε₁, ε₂ and the
//! mixed coefficient of ε₁ε₂ is a second derivative; three levels give a
//! third-order mixed derivative. The Euler–Lagrange reference
//! ([`crate::reference`]) is written once against [`Scalar`] and evaluated
//! with whatever nesting it needs.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// What the reference's formulas need from a number: a ring with sin and cos.
pub trait Scalar:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    /// The constant `v` (all derivative parts zero).
    fn constant(v: f64) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// The plain value, derivative parts dropped.
    fn value(self) -> f64;
    /// `self · k` for a plain number `k`.
    fn scale(self, k: f64) -> Self;
    /// Square root (of a positive value).
    fn sqrt(self) -> Self;
    /// 1 / self (of a non-zero value).
    fn recip(self) -> Self;
}

impl Scalar for f64 {
    fn constant(v: f64) -> Self {
        v
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn value(self) -> f64 {
        self
    }
    fn scale(self, k: f64) -> Self {
        self * k
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn recip(self) -> Self {
        1.0 / self
    }
}

/// `re + eps·ε` with ε² = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T> {
    /// The value.
    pub re: T,
    /// The coefficient of ε: the derivative along the seeded direction.
    pub eps: T,
}

impl<T: Scalar> Dual<T> {
    /// `re + eps·ε`.
    pub fn new(re: T, eps: T) -> Self {
        Dual { re, eps }
    }

    /// A quantity that does not depend on ε.
    pub fn lift(re: T) -> Self {
        Dual {
            re,
            eps: T::constant(0.0),
        }
    }
}

impl<T: Scalar> Add for Dual<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual::new(self.re + o.re, self.eps + o.eps)
    }
}

impl<T: Scalar> AddAssign for Dual<T> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Scalar> Sub for Dual<T> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual::new(self.re - o.re, self.eps - o.eps)
    }
}

impl<T: Scalar> Mul for Dual<T> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        // (a + a'ε)(b + b'ε) = ab + (ab' + a'b)ε
        Dual::new(self.re * o.re, self.re * o.eps + self.eps * o.re)
    }
}

impl<T: Scalar> Neg for Dual<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual::new(-self.re, -self.eps)
    }
}

impl<T: Scalar> Scalar for Dual<T> {
    fn constant(v: f64) -> Self {
        Dual::lift(T::constant(v))
    }
    fn sin(self) -> Self {
        Dual::new(self.re.sin(), self.re.cos() * self.eps)
    }
    fn cos(self) -> Self {
        Dual::new(self.re.cos(), -(self.re.sin() * self.eps))
    }
    fn value(self) -> f64 {
        self.re.value()
    }
    fn scale(self, k: f64) -> Self {
        Dual::new(self.re.scale(k), self.eps.scale(k))
    }
    fn sqrt(self) -> Self {
        // (√x)' = x' / (2√x)
        let root = self.re.sqrt();
        Dual::new(root, self.eps * root.recip().scale(0.5))
    }
    fn recip(self) -> Self {
        // (1/x)' = −x' / x²
        let inv = self.re.recip();
        Dual::new(inv, -(self.eps * inv * inv))
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn first_derivative_of_a_product_of_sines() {
        // f(x) = x sin x, f' = sin x + x cos x
        let x = 0.7;
        let d = Dual::new(x, 1.0);
        let f = d * d.sin();
        assert!((f.re - x * x.sin()).abs() < 1e-15);
        assert!((f.eps - (x.sin() + x * x.cos())).abs() < 1e-15);
    }

    #[test]
    fn square_root_and_reciprocal() {
        // f(x) = √x / x = x^(−1/2), f' = −½ x^(−3/2), f'' = ¾ x^(−5/2)
        let x = 2.5_f64;
        let d = Dual::new(Dual::new(x, 1.0), Dual::lift(1.0));
        let f = d.sqrt() * d.recip();
        assert!((f.re.re - x.powf(-0.5)).abs() < 1e-15);
        assert!((f.eps.re + 0.5 * x.powf(-1.5)).abs() < 1e-15);
        assert!((f.eps.eps - 0.75 * x.powf(-2.5)).abs() < 1e-15);
    }

    #[test]
    fn nested_duals_give_the_mixed_second_derivative() {
        // f(x, y) = cos(x y) x, ∂²f/∂x∂y = −sin(xy)·2x − cos(xy)·x²y... written out:
        // ∂f/∂y = −x² sin(xy); ∂²f/∂x∂y = −2x sin(xy) − x²y cos(xy).
        let (x, y) = (0.4, -1.3);
        let xd = Dual::new(Dual::new(x, 1.0), Dual::constant(0.0));
        let yd = Dual::new(Dual::lift(y), Dual::lift(1.0));
        let f = (xd * yd).cos() * xd;
        let expected = -2.0 * x * (x * y).sin() - x * x * y * (x * y).cos();
        assert!(
            (f.eps.eps - expected).abs() < 1e-15,
            "{} vs {expected}",
            f.eps.eps
        );
        assert!((f.eps.re - (-x * x * (x * y).sin())).abs() < 1e-15);
    }
}
