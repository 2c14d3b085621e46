//! The scalar abstraction: every kinematic and dynamic function is generic over `T: Real`, so that
//! forward-mode automatic differentiation (num-dual) gives exact derivatives of the same code.

use nalgebra::RealField;
use num_dual::{Dual2, Dual64, DualSVec64};

/// A real scalar: `f64` or a num-dual dual number. `re()` is the value without derivative parts.
pub trait Real: RealField + Copy {
    /// The value part (derivative parts dropped).
    fn re(&self) -> f64;
    /// A constant.
    #[inline]
    fn c(x: f64) -> Self {
        nalgebra::convert(x)
    }
    /// The product with a constant, `self · x` (a scaling of every part, without promoting `x`
    /// to the scalar type first).
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self * Self::c(x)
    }
}

impl Real for f64 {
    #[inline]
    fn re(&self) -> f64 {
        *self
    }
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self * x
    }
}

impl Real for Dual64 {
    #[inline]
    fn re(&self) -> f64 {
        self.re
    }
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self * x
    }
}

impl Real for Dual2<f64> {
    #[inline]
    fn re(&self) -> f64 {
        self.re
    }
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self * x
    }
}

/// Dual numbers carrying N directional derivatives at once (one pass for a whole Jacobian).
impl<const N: usize> Real for DualSVec64<N> {
    #[inline]
    fn re(&self) -> f64 {
        self.re
    }
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self * x
    }
}

/// `x` as a dual number with unit derivative.
#[inline]
pub fn variable(x: f64) -> Dual64 {
    Dual64::new(x, 1.0)
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r > std::f64::consts::PI {
        r -= two_pi;
    } else if r <= -std::f64::consts::PI {
        r += two_pi;
    }
    r
}

/// The point `x` as dual numbers with a unit derivative along coordinate `i` only.
pub fn variables(x: &[f64], i: usize) -> Vec<Dual64> {
    x.iter().enumerate().map(|(k, v)| Dual64::new(*v, if k == i { 1.0 } else { 0.0 })).collect()
}
