//! The scalar types the dynamics formulations run on: plain `f64`,
//! [`Counted`] (an `f64` that counts every operation it performs) and the
//! symbolic [`crate::expr::Expr`].
#![allow(clippy::suspicious_arithmetic_impl)]

use std::cell::Cell;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Arithmetic the formulations need. Implemented by `f64`, [`Counted`] and
/// [`crate::expr::Expr`].
pub trait Scalar:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// A literal.
    fn constant(value: f64) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
}

impl Scalar for f64 {
    fn constant(value: f64) -> Self {
        value
    }
    fn sin(self) -> Self {
        libm::sin(self)
    }
    fn cos(self) -> Self {
        libm::cos(self)
    }
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
}

/// Operation counts of one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct OpCount {
    /// Multiplications.
    pub mul: u64,
    /// Additions and subtractions.
    pub add: u64,
    /// Divisions.
    pub div: u64,
    /// Sign changes (not counted as additions).
    pub neg: u64,
    /// Calls to trigonometric functions (`sin`, `cos`, or `sincos` for both).
    pub trig: u64,
    /// Square roots.
    pub sqrt: u64,
}

thread_local! {
    static COUNT: Cell<OpCount> = const { Cell::new(OpCount { mul: 0, add: 0, div: 0, neg: 0, trig: 0, sqrt: 0 }) };
}

fn bump(f: impl FnOnce(&mut OpCount)) {
    COUNT.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

/// An `f64` that counts, per thread, every arithmetic operation done on it,
/// including multiplications by 0 and ±1: the cost of code that does not
/// know the arm's structure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counted(pub f64);

impl Counted {
    /// Runs `f` and returns its result with the operations it counted.
    pub fn count<R>(f: impl FnOnce() -> R) -> (R, OpCount) {
        COUNT.with(|c| c.set(OpCount::default()));
        let r = f();
        (r, COUNT.with(Cell::get))
    }
}

impl Add for Counted {
    type Output = Counted;
    fn add(self, rhs: Counted) -> Counted {
        bump(|c| c.add += 1);
        Counted(self.0 + rhs.0)
    }
}

impl Sub for Counted {
    type Output = Counted;
    fn sub(self, rhs: Counted) -> Counted {
        bump(|c| c.add += 1);
        Counted(self.0 - rhs.0)
    }
}

impl Mul for Counted {
    type Output = Counted;
    fn mul(self, rhs: Counted) -> Counted {
        bump(|c| c.mul += 1);
        Counted(self.0 * rhs.0)
    }
}

impl Div for Counted {
    type Output = Counted;
    fn div(self, rhs: Counted) -> Counted {
        bump(|c| c.div += 1);
        Counted(self.0 / rhs.0)
    }
}

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        bump(|c| c.neg += 1);
        Counted(-self.0)
    }
}

impl Scalar for Counted {
    fn constant(value: f64) -> Self {
        Counted(value)
    }
    fn sin(self) -> Self {
        bump(|c| c.trig += 1);
        Counted(libm::sin(self.0))
    }
    fn cos(self) -> Self {
        bump(|c| c.trig += 1);
        Counted(libm::cos(self.0))
    }
    fn sqrt(self) -> Self {
        bump(|c| c.sqrt += 1);
        Counted(libm::sqrt(self.0))
    }
}
