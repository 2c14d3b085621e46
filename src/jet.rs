//! Truncated Taylor polynomials ("jets"): univariate Taylor-mode automatic differentiation.
//!
//! A [`Jet<N>`] represents a function of one variable `t` near `t0` by its first `N` normalized
//! Taylor coefficients, `c[k] = f^(k)(t0) / k!` for `k < N` (order `N - 1`). Arithmetic and the
//! elementary functions propagate all coefficients exactly (up to rounding) by the standard
//! `O(N^2)` Taylor recurrences, so `f(x(t))` evaluated on a jet `x(t)` gives the jet of the
//! composition. `Jet` implements [`nalgebra::RealField`] (and [`crate::real::Real`]), so generic
//! code over `T: RealField + Copy` (matrix products, LU, Cholesky, inverses, ...) runs unchanged.
//!
//! Conventions (as for num-dual's dual numbers): comparisons (`PartialOrd`, `max`, `min`, `clamp`,
//! signs, `approx` equality, `is_zero`, `is_finite`) look at the value part `c[0]` only, so that
//! code follows the same execution path as for `f64`; derived `PartialEq` compares all
//! coefficients. Functions whose derivatives are singular at the value (`sqrt(0)`, `ln(0)`, ...)
//! give `inf`/`NaN` in the higher coefficients; nothing panics.

use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign};

use approx::{AbsDiffEq, RelativeEq, UlpsEq};
use nalgebra::{ComplexField, Field, RealField, SimdValue};
use num_traits::{Bounded, FromPrimitive, Num, One, Signed, Zero};
use simba::scalar::SubsetOf;

/// Truncated Taylor polynomial in one variable t: `c[k] = f^(k)(t0) / k!`, `k < N` (order `N-1`).
///
/// `N` must be at least 1 (checked at compile time by the constructors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<const N: usize> {
    /// Normalized Taylor coefficients: `c[k] = f^(k)(t0) / k!`.
    pub c: [f64; N],
}

/// Jet of order 4 (value through 4th derivative).
pub type Jet4 = Jet<5>;

/// `k!` as `f64`.
#[inline]
fn factorial(k: usize) -> f64 {
    (1..=k).fold(1.0, |acc, i| acc * i as f64)
}

impl<const N: usize> Jet<N> {
    const NONEMPTY: () = assert!(N >= 1, "Jet<N> needs N >= 1");

    /// The jet with coefficients `c` (`c[k] = f^(k) / k!`).
    #[inline]
    pub const fn new(c: [f64; N]) -> Self {
        let () = Self::NONEMPTY;
        Self { c }
    }

    /// A constant: value `x`, all derivatives zero.
    #[inline]
    pub const fn constant(x: f64) -> Self {
        let mut c = [0.0; N];
        c[0] = x;
        Self::new(c)
    }

    /// The jet `x + dx t` (a variable with derivative `dx`).
    #[inline]
    pub const fn variable(x: f64, dx: f64) -> Self {
        let mut j = Self::constant(x);
        if N > 1 {
            j.c[1] = dx;
        }
        j
    }

    /// The jet with derivatives `d[k] = f^(k)(t0)` (so `c[k] = d[k] / k!`); missing entries are
    /// zero, entries beyond `N - 1` are ignored.
    pub fn from_derivatives(d: &[f64]) -> Self {
        let mut c = [0.0; N];
        let mut fact = 1.0;
        for (k, (ck, dk)) in c.iter_mut().zip(d).enumerate() {
            if k > 0 {
                fact *= k as f64;
            }
            *ck = dk / fact;
        }
        Self::new(c)
    }

    /// The value part `c[0]`.
    #[inline]
    pub const fn re(&self) -> f64 {
        self.c[0]
    }

    /// The `k`-th derivative `k! c[k]`. Panics if `k >= N`.
    #[inline]
    pub fn derivative(&self, k: usize) -> f64 {
        factorial(k) * self.c[k]
    }

    /// All derivatives `[f, f', f'', ...]` (`k! c[k]`).
    pub fn derivatives(&self) -> [f64; N] {
        let mut d = self.c;
        let mut fact = 1.0;
        for (k, dk) in d.iter_mut().enumerate().skip(1) {
            fact *= k as f64;
            *dk *= fact;
        }
        d
    }

    /// The jet of `df/dt`: coefficients `(k+1) c[k+1]`; the highest coefficient (unknown at this
    /// truncation order) is set to 0.
    pub fn shift(&self) -> Self {
        let mut d = [0.0; N];
        for (k, dk) in d.iter_mut().take(N - 1).enumerate() {
            *dk = (k + 1) as f64 * self.c[k + 1];
        }
        Self::new(d)
    }

    /// `true` if all derivative coefficients `c[1..]` are zero.
    #[inline]
    pub fn is_constant(&self) -> bool {
        self.c[1..].iter().all(|&x| x == 0.0)
    }

    /// `self` with the value part replaced by `v0` (derivative parts kept).
    #[inline]
    fn with_re(mut self, v0: f64) -> Self {
        self.c[0] = v0;
        self
    }

    /// Cauchy product coefficient `sum_{j=0}^{k} a_j b_{k-j}`.
    #[inline]
    fn cauchy(a: &[f64; N], b: &[f64; N], k: usize) -> f64 {
        (0..=k).map(|j| a[j] * b[k - j]).sum()
    }

    /// The jet `v` with `v(t0) = v0` and `v' w = g`, where `g` is the coefficient array of the
    /// derivative jet (`g[0..N-1]` used) and `w` a jet with `w[0] != 0`:
    /// `v_k = (g_{k-1} - sum_{j=1}^{k-1} j v_j w_{k-j}) / (k w_0)`.
    fn integrate_ratio(v0: f64, g: &[f64; N], w: &[f64; N]) -> Self {
        let mut v = [0.0; N];
        v[0] = v0;
        for k in 1..N {
            let s: f64 = (1..k).map(|j| j as f64 * v[j] * w[k - j]).sum();
            v[k] = (g[k - 1] - s) / (k as f64 * w[0]);
        }
        Self::new(v)
    }

    /// `exp` recurrence for the jet `u` with prescribed value `v0 = exp(u0)` (or a scaled
    /// version for `exp2`): `v_k = (1/k) sum_{j=1}^{k} j u_j v_{k-j}`.
    fn exp_rec(u: &[f64; N], v0: f64) -> [f64; N] {
        let mut v = [0.0; N];
        v[0] = v0;
        for k in 1..N {
            let s: f64 = (1..=k).map(|j| j as f64 * u[j] * v[k - j]).sum();
            v[k] = s / k as f64;
        }
        v
    }

    /// `sqrt` recurrence for `w` with prescribed value `v0 = sqrt(w0)`:
    /// `v_k = (w_k - sum_{j=1}^{k-1} v_j v_{k-j}) / (2 v0)`.
    fn sqrt_rec(w: &[f64; N], v0: f64) -> Self {
        let mut v = [0.0; N];
        v[0] = v0;
        for k in 1..N {
            let s: f64 = (1..k).map(|j| v[j] * v[k - j]).sum();
            v[k] = (w[k] - s) / (2.0 * v0);
        }
        Self::new(v)
    }

    /// Power recurrence `u^r` with prescribed value `v0 = u0^r` (requires `u0 != 0`):
    /// `v_k = (1/(k u0)) sum_{j=1}^{k} ((r+1) j - k) u_j v_{k-j}`.
    fn pow_rec(u: &[f64; N], r: f64, v0: f64) -> Self {
        let mut v = [0.0; N];
        v[0] = v0;
        for k in 1..N {
            let s: f64 = (1..=k).map(|j| ((r + 1.0) * j as f64 - k as f64) * u[j] * v[k - j]).sum();
            v[k] = s / (k as f64 * u[0]);
        }
        Self::new(v)
    }

    /// `self * s` for a real scalar.
    #[inline]
    pub fn scale(mut self, s: f64) -> Self {
        self.c.iter_mut().for_each(|x| *x *= s);
        self
    }

    /// `1 / self`.
    pub fn recip(self) -> Self {
        let u = &self.c;
        let mut v = [0.0; N];
        v[0] = 1.0 / u[0];
        for k in 1..N {
            let s: f64 = (0..k).map(|j| v[j] * u[k - j]).sum();
            v[k] = -s / u[0];
        }
        Self::new(v)
    }

    /// `e^self`.
    pub fn exp(self) -> Self {
        Self::new(Self::exp_rec(&self.c, self.c[0].exp()))
    }

    /// `2^self`.
    pub fn exp2(self) -> Self {
        let u = self.scale(std::f64::consts::LN_2);
        Self::new(Self::exp_rec(&u.c, self.c[0].exp2()))
    }

    /// `e^self - 1` (value part accurate near 0).
    pub fn exp_m1(self) -> Self {
        Self::exp(self).with_re(self.c[0].exp_m1())
    }

    /// Natural logarithm.
    pub fn ln(self) -> Self {
        Self::integrate_ratio(self.c[0].ln(), &self.shift().c, &self.c)
    }

    /// `ln(1 + self)` (value part accurate near 0).
    pub fn ln_1p(self) -> Self {
        let w = self + 1.0;
        Self::integrate_ratio(self.c[0].ln_1p(), &self.shift().c, &w.c)
    }

    /// Logarithm to base `base` (`ln self / ln base`).
    pub fn log(self, base: Self) -> Self {
        if base.is_constant() { self.ln().scale(1.0 / base.c[0].ln()).with_re(self.c[0].log(base.c[0])) } else { self.ln() / base.ln() }
    }

    /// Base-2 logarithm.
    pub fn log2(self) -> Self {
        self.ln().scale(std::f64::consts::LOG2_E).with_re(self.c[0].log2())
    }

    /// Base-10 logarithm.
    pub fn log10(self) -> Self {
        self.ln().scale(std::f64::consts::LOG10_E).with_re(self.c[0].log10())
    }

    /// Square root.
    pub fn sqrt(self) -> Self {
        Self::sqrt_rec(&self.c, self.c[0].sqrt())
    }

    /// Real cube root (defined for negative values too).
    pub fn cbrt(self) -> Self {
        let v0 = self.c[0].cbrt();
        if self.c[0] == 0.0 && self.is_constant() {
            return Self::constant(v0);
        }
        Self::pow_rec(&self.c, 1.0 / 3.0, v0)
    }

    /// Integer power `self^n` (exact polynomial arithmetic at a zero value part).
    pub fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Self::one();
        }
        let u0 = self.c[0];
        if u0 != 0.0 && u0.is_finite() {
            return Self::pow_rec(&self.c, n as f64, u0.powi(n));
        }
        // Binary powering of |n|, then reciprocal for negative n.
        let mut e = n.unsigned_abs();
        let mut base = self;
        let mut acc = Self::one();
        while e > 0 {
            if e & 1 == 1 {
                acc *= base;
            }
            e >>= 1;
            if e > 0 {
                base *= base;
            }
        }
        if n < 0 { acc.recip() } else { acc }
    }

    /// Real power `self^r` for a constant exponent `r`.
    pub fn powf_real(self, r: f64) -> Self {
        if r == 0.0 {
            return Self::one();
        }
        let u0 = self.c[0];
        if u0 == 0.0 && r.fract() == 0.0 && r > 0.0 && r <= i32::MAX as f64 {
            return self.powi(r as i32);
        }
        Self::pow_rec(&self.c, r, u0.powf(r))
    }

    /// Power `self^n` for a jet exponent (`exp(n ln self)` unless `n` is constant).
    pub fn powf(self, n: Self) -> Self {
        if n.is_constant() {
            return self.powf_real(n.c[0]);
        }
        let e = n * self.ln();
        Self::new(Self::exp_rec(&e.c, self.c[0].powf(n.c[0])))
    }

    /// `(sin self, cos self)`, computed jointly.
    pub fn sin_cos(self) -> (Self, Self) {
        let u = &self.c;
        let (s0, c0) = u[0].sin_cos();
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        s[0] = s0;
        c[0] = c0;
        // j u_j once per j (the same products as inside the recurrence).
        let ju: [f64; N] = std::array::from_fn(|j| j as f64 * u[j]);
        for k in 1..N {
            let (mut ss, mut cs) = (0.0, 0.0);
            for j in 1..=k {
                ss += ju[j] * c[k - j];
                cs += ju[j] * s[k - j];
            }
            s[k] = ss / k as f64;
            c[k] = -cs / k as f64;
        }
        (Self::new(s), Self::new(c))
    }

    /// Sine.
    pub fn sin(self) -> Self {
        self.sin_cos().0
    }

    /// Cosine.
    pub fn cos(self) -> Self {
        self.sin_cos().1
    }

    /// Tangent (`v' = (1 + v^2) u'`).
    pub fn tan(self) -> Self {
        self.tan_like(self.c[0].tan(), 1.0)
    }

    /// Hyperbolic tangent (`v' = (1 - v^2) u'`).
    pub fn tanh(self) -> Self {
        self.tan_like(self.c[0].tanh(), -1.0)
    }

    /// `v' = (1 + sigma v^2) u'` with `v(t0) = v0`.
    fn tan_like(self, v0: f64, sigma: f64) -> Self {
        let u = &self.c;
        let mut v = [0.0; N];
        let mut w = [0.0; N];
        v[0] = v0;
        w[0] = 1.0 + sigma * v0 * v0;
        for k in 1..N {
            let s: f64 = (1..=k).map(|j| j as f64 * u[j] * w[k - j]).sum();
            v[k] = s / k as f64;
            w[k] = sigma * Self::cauchy(&v, &v, k);
        }
        Self::new(v)
    }

    /// `(sinh self, cosh self)`, computed jointly.
    pub fn sinh_cosh(self) -> (Self, Self) {
        let u = &self.c;
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        s[0] = u[0].sinh();
        c[0] = u[0].cosh();
        for k in 1..N {
            let (mut ss, mut cs) = (0.0, 0.0);
            for j in 1..=k {
                let ju = j as f64 * u[j];
                ss += ju * c[k - j];
                cs += ju * s[k - j];
            }
            s[k] = ss / k as f64;
            c[k] = cs / k as f64;
        }
        (Self::new(s), Self::new(c))
    }

    /// Hyperbolic sine.
    pub fn sinh(self) -> Self {
        self.sinh_cosh().0
    }

    /// Hyperbolic cosine.
    pub fn cosh(self) -> Self {
        self.sinh_cosh().1
    }

    /// Arcsine (`v' = u' / sqrt(1 - u^2)`).
    pub fn asin(self) -> Self {
        let w = ((Self::one() - self) * (Self::one() + self)).sqrt();
        Self::integrate_ratio(self.c[0].asin(), &self.shift().c, &w.c)
    }

    /// Arccosine (`v' = -u' / sqrt(1 - u^2)`).
    pub fn acos(self) -> Self {
        let w = ((Self::one() - self) * (Self::one() + self)).sqrt();
        Self::integrate_ratio(self.c[0].acos(), &(-self.shift()).c, &w.c)
    }

    /// Arctangent (`v' = u' / (1 + u^2)`).
    pub fn atan(self) -> Self {
        let w = self * self + 1.0;
        Self::integrate_ratio(self.c[0].atan(), &self.shift().c, &w.c)
    }

    /// Four-quadrant arctangent of `self / x` (`self` = y): value `atan2(y0, x0)`, derivatives
    /// from `v' = (x y' - y x') / (x^2 + y^2)`, valid in every quadrant and at `x0 = 0`.
    pub fn atan2(self, x: Self) -> Self {
        let y = self;
        let g = x * y.shift() - y * x.shift();
        let w = x * x + y * y;
        Self::integrate_ratio(y.c[0].atan2(x.c[0]), &g.c, &w.c)
    }

    /// Inverse hyperbolic sine (`v' = u' / sqrt(u^2 + 1)`).
    pub fn asinh(self) -> Self {
        let w = (self * self + 1.0).sqrt();
        Self::integrate_ratio(self.c[0].asinh(), &self.shift().c, &w.c)
    }

    /// Inverse hyperbolic cosine (`v' = u' / sqrt(u^2 - 1)`).
    pub fn acosh(self) -> Self {
        let w = ((self - 1.0) * (self + 1.0)).sqrt();
        Self::integrate_ratio(self.c[0].acosh(), &self.shift().c, &w.c)
    }

    /// Inverse hyperbolic tangent (`v' = u' / (1 - u^2)`).
    pub fn atanh(self) -> Self {
        let w = (Self::one() - self) * (Self::one() + self);
        Self::integrate_ratio(self.c[0].atanh(), &self.shift().c, &w.c)
    }

    /// `sqrt(self^2 + other^2)` (value part by `f64::hypot`).
    pub fn hypot(self, other: Self) -> Self {
        let w = self * self + other * other;
        Self::sqrt_rec(&w.c, self.c[0].hypot(other.c[0]))
    }

    /// `self * a + b` (value part fused).
    pub fn mul_add(self, a: Self, b: Self) -> Self {
        (self * a + b).with_re(self.c[0].mul_add(a.c[0], b.c[0]))
    }

    /// `|self|`: the jet times the sign of its value part.
    pub fn abs(self) -> Self {
        if self.c[0].is_sign_negative() { -self } else { self }
    }

    /// The constant jet `signum(c[0])` (derivative zero almost everywhere).
    pub fn signum(self) -> Self {
        Self::constant(self.c[0].signum())
    }

    /// `|self|` with the sign of `sign`'s value part.
    pub fn copysign(self, sign: Self) -> Self {
        let a = self.abs();
        if sign.c[0].is_sign_negative() { -a } else { a }
    }

    /// Constant jet `floor(c[0])`.
    pub fn floor(self) -> Self {
        Self::constant(self.c[0].floor())
    }

    /// Constant jet `ceil(c[0])`.
    pub fn ceil(self) -> Self {
        Self::constant(self.c[0].ceil())
    }

    /// Constant jet `round(c[0])`.
    pub fn round(self) -> Self {
        Self::constant(self.c[0].round())
    }

    /// Constant jet `trunc(c[0])`.
    pub fn trunc(self) -> Self {
        Self::constant(self.c[0].trunc())
    }

    /// `self - trunc(self)`: value `fract(c[0])`, derivatives those of `self`.
    pub fn fract(self) -> Self {
        self.with_re(self.c[0].fract())
    }
}

impl<const N: usize> Default for Jet<N> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const N: usize> From<f64> for Jet<N> {
    fn from(x: f64) -> Self {
        Self::constant(x)
    }
}

impl<const N: usize> fmt::Display for Jet<N> {
    /// `c0 + c1 t + c2 t^2 + ...` (the format spec applies to every coefficient).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.c[0], f)?;
        for (k, ck) in self.c.iter().enumerate().skip(1) {
            f.write_str(" + ")?;
            fmt::Display::fmt(ck, f)?;
            if k == 1 {
                f.write_str(" t")?;
            } else {
                write!(f, " t^{k}")?;
            }
        }
        Ok(())
    }
}

impl<const N: usize> PartialOrd for Jet<N> {
    /// Compares the value parts only.
    #[inline]
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.c[0].partial_cmp(&other.c[0])
    }
}

// ---------------------------------------------------------------------------------------------
// Arithmetic operators
// ---------------------------------------------------------------------------------------------

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    #[inline]
    fn neg(mut self) -> Self {
        self.c.iter_mut().for_each(|x| *x = -*x);
        self
    }
}

impl<const N: usize> Neg for &Jet<N> {
    type Output = Jet<N>;
    #[inline]
    fn neg(self) -> Jet<N> {
        -*self
    }
}

impl<const N: usize> AddAssign for Jet<N> {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        self.c.iter_mut().zip(o.c).for_each(|(a, b)| *a += b);
    }
}

impl<const N: usize> SubAssign for Jet<N> {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        self.c.iter_mut().zip(o.c).for_each(|(a, b)| *a -= b);
    }
}

impl<const N: usize> MulAssign for Jet<N> {
    #[inline]
    fn mul_assign(&mut self, o: Self) {
        let a = self.c;
        // Products with constants (converted f64 factors are common in generic code) are scalings.
        if o.c[1..].iter().all(|&x| x == 0.0) {
            self.c.iter_mut().for_each(|x| *x *= o.c[0]);
            return;
        }
        if a[1..].iter().all(|&x| x == 0.0) {
            self.c = o.c.map(|x| x * a[0]);
            return;
        }
        for k in 0..N {
            self.c[k] = Self::cauchy(&a, &o.c, k);
        }
    }
}

impl<const N: usize> DivAssign for Jet<N> {
    /// Quotient recurrence `q_k = (a_k - sum_{j<k} q_j b_{k-j}) / b_0`.
    #[inline]
    fn div_assign(&mut self, b: Self) {
        for k in 0..N {
            let s: f64 = (0..k).map(|j| self.c[j] * b.c[k - j]).sum();
            self.c[k] = (self.c[k] - s) / b.c[0];
        }
    }
}

impl<const N: usize> RemAssign for Jet<N> {
    /// `a % b = a - b trunc(a0 / b0)` (like `f64`, with the integer quotient held constant).
    #[inline]
    fn rem_assign(&mut self, b: Self) {
        let q = (self.c[0] / b.c[0]).trunc();
        let r0 = self.c[0] % b.c[0];
        *self -= b.scale(q);
        self.c[0] = r0;
    }
}

impl<const N: usize> AddAssign<f64> for Jet<N> {
    #[inline]
    fn add_assign(&mut self, o: f64) {
        self.c[0] += o;
    }
}

impl<const N: usize> SubAssign<f64> for Jet<N> {
    #[inline]
    fn sub_assign(&mut self, o: f64) {
        self.c[0] -= o;
    }
}

impl<const N: usize> MulAssign<f64> for Jet<N> {
    #[inline]
    fn mul_assign(&mut self, o: f64) {
        self.c.iter_mut().for_each(|x| *x *= o);
    }
}

impl<const N: usize> DivAssign<f64> for Jet<N> {
    #[inline]
    fn div_assign(&mut self, o: f64) {
        self.c.iter_mut().for_each(|x| *x /= o);
    }
}

impl<const N: usize> RemAssign<f64> for Jet<N> {
    #[inline]
    fn rem_assign(&mut self, o: f64) {
        self.c[0] %= o;
    }
}

/// Binary operators for all owned/borrowed combinations of `Jet` and `f64`, from the `*Assign`
/// implementations.
macro_rules! binop {
    ($Op:ident, $op:ident, $OpAssign:ident, $op_assign:ident) => {
        impl<const N: usize> $Op for Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(mut self, o: Jet<N>) -> Jet<N> {
                $OpAssign::$op_assign(&mut self, o);
                self
            }
        }
        impl<const N: usize> $Op<&Jet<N>> for Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: &Jet<N>) -> Jet<N> {
                $Op::$op(self, *o)
            }
        }
        impl<const N: usize> $Op<Jet<N>> for &Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: Jet<N>) -> Jet<N> {
                $Op::$op(*self, o)
            }
        }
        impl<const N: usize> $Op<&Jet<N>> for &Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: &Jet<N>) -> Jet<N> {
                $Op::$op(*self, *o)
            }
        }
        impl<const N: usize> $Op<f64> for Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(mut self, o: f64) -> Jet<N> {
                $OpAssign::$op_assign(&mut self, o);
                self
            }
        }
        impl<const N: usize> $Op<f64> for &Jet<N> {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: f64) -> Jet<N> {
                $Op::$op(*self, o)
            }
        }
        impl<const N: usize> $Op<Jet<N>> for f64 {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: Jet<N>) -> Jet<N> {
                $Op::$op(Jet::<N>::constant(self), o)
            }
        }
        impl<const N: usize> $Op<&Jet<N>> for f64 {
            type Output = Jet<N>;
            #[inline]
            fn $op(self, o: &Jet<N>) -> Jet<N> {
                $Op::$op(Jet::<N>::constant(self), *o)
            }
        }
        impl<const N: usize> $OpAssign<&Jet<N>> for Jet<N> {
            #[inline]
            fn $op_assign(&mut self, o: &Jet<N>) {
                $OpAssign::$op_assign(self, *o)
            }
        }
    };
}

binop!(Add, add, AddAssign, add_assign);
binop!(Sub, sub, SubAssign, sub_assign);
binop!(Mul, mul, MulAssign, mul_assign);
binop!(Div, div, DivAssign, div_assign);
binop!(Rem, rem, RemAssign, rem_assign);

impl<const N: usize> Sum for Jet<N> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |a, b| a + b)
    }
}

impl<'a, const N: usize> Sum<&'a Jet<N>> for Jet<N> {
    fn sum<I: Iterator<Item = &'a Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |a, b| a + *b)
    }
}

impl<const N: usize> Product for Jet<N> {
    fn product<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |a, b| a * b)
    }
}

impl<'a, const N: usize> Product<&'a Jet<N>> for Jet<N> {
    fn product<I: Iterator<Item = &'a Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |a, b| a * *b)
    }
}

// ---------------------------------------------------------------------------------------------
// num-traits
// ---------------------------------------------------------------------------------------------

impl<const N: usize> Zero for Jet<N> {
    #[inline]
    fn zero() -> Self {
        Self::constant(0.0)
    }
    /// Value part only (same execution path as `f64`, e.g. for pivot tests).
    #[inline]
    fn is_zero(&self) -> bool {
        self.c[0] == 0.0
    }
}

impl<const N: usize> One for Jet<N> {
    #[inline]
    fn one() -> Self {
        Self::constant(1.0)
    }
}

impl<const N: usize> Num for Jet<N> {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    /// Parses a constant jet.
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}

impl<const N: usize> FromPrimitive for Jet<N> {
    fn from_i64(n: i64) -> Option<Self> {
        f64::from_i64(n).map(Self::constant)
    }
    fn from_u64(n: u64) -> Option<Self> {
        f64::from_u64(n).map(Self::constant)
    }
    fn from_f32(n: f32) -> Option<Self> {
        f64::from_f32(n).map(Self::constant)
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::constant(n))
    }
}

impl<const N: usize> Signed for Jet<N> {
    fn abs(&self) -> Self {
        Jet::abs(*self)
    }
    fn abs_sub(&self, other: &Self) -> Self {
        if self.c[0] <= other.c[0] { Self::zero() } else { *self - *other }
    }
    fn signum(&self) -> Self {
        Jet::signum(*self)
    }
    fn is_positive(&self) -> bool {
        self.c[0].is_sign_positive()
    }
    fn is_negative(&self) -> bool {
        self.c[0].is_sign_negative()
    }
}

impl<const N: usize> Bounded for Jet<N> {
    fn min_value() -> Self {
        Self::constant(f64::MIN)
    }
    fn max_value() -> Self {
        Self::constant(f64::MAX)
    }
}

// ---------------------------------------------------------------------------------------------
// approx (value part only)
// ---------------------------------------------------------------------------------------------

impl<const N: usize> AbsDiffEq for Jet<N> {
    type Epsilon = Self;
    fn default_epsilon() -> Self {
        Self::constant(f64::default_epsilon())
    }
    fn abs_diff_eq(&self, other: &Self, epsilon: Self) -> bool {
        self.c[0].abs_diff_eq(&other.c[0], epsilon.c[0])
    }
}

impl<const N: usize> RelativeEq for Jet<N> {
    fn default_max_relative() -> Self {
        Self::constant(f64::default_max_relative())
    }
    fn relative_eq(&self, other: &Self, epsilon: Self, max_relative: Self) -> bool {
        self.c[0].relative_eq(&other.c[0], epsilon.c[0], max_relative.c[0])
    }
}

impl<const N: usize> UlpsEq for Jet<N> {
    fn default_max_ulps() -> u32 {
        f64::default_max_ulps()
    }
    fn ulps_eq(&self, other: &Self, epsilon: Self, max_ulps: u32) -> bool {
        self.c[0].ulps_eq(&other.c[0], epsilon.c[0], max_ulps)
    }
}

// ---------------------------------------------------------------------------------------------
// simba / nalgebra
// ---------------------------------------------------------------------------------------------

impl<const N: usize> SimdValue for Jet<N> {
    const LANES: usize = 1;
    type Element = Self;
    type SimdBool = bool;

    #[inline]
    fn splat(val: Self) -> Self {
        val
    }
    #[inline]
    fn extract(&self, _: usize) -> Self {
        *self
    }
    #[inline]
    unsafe fn extract_unchecked(&self, _: usize) -> Self {
        *self
    }
    #[inline]
    fn replace(&mut self, _: usize, val: Self) {
        *self = val;
    }
    #[inline]
    unsafe fn replace_unchecked(&mut self, _: usize, val: Self) {
        *self = val;
    }
    #[inline]
    fn select(self, cond: bool, other: Self) -> Self {
        if cond { self } else { other }
    }
}

impl<const N: usize> SubsetOf<Jet<N>> for Jet<N> {
    #[inline]
    fn to_superset(&self) -> Self {
        *self
    }
    #[inline]
    fn from_superset_unchecked(element: &Self) -> Self {
        *element
    }
    #[inline]
    fn is_in_subset(_: &Self) -> bool {
        true
    }
}

/// `f64 -> Jet` embeds as a constant; `Jet -> f64` takes the value part (as num-dual does).
impl<const N: usize> SubsetOf<Jet<N>> for f64 {
    #[inline]
    fn to_superset(&self) -> Jet<N> {
        Jet::constant(*self)
    }
    #[inline]
    fn from_superset_unchecked(element: &Jet<N>) -> f64 {
        element.c[0]
    }
    #[inline]
    fn is_in_subset(_: &Jet<N>) -> bool {
        true
    }
}

/// `f32 -> Jet` embeds as a constant; `Jet -> f32` takes the value part (rounded).
impl<const N: usize> SubsetOf<Jet<N>> for f32 {
    #[inline]
    fn to_superset(&self) -> Jet<N> {
        Jet::constant(*self as f64)
    }
    #[inline]
    fn from_superset_unchecked(element: &Jet<N>) -> f32 {
        element.c[0] as f32
    }
    #[inline]
    fn is_in_subset(_: &Jet<N>) -> bool {
        true
    }
}

impl<const N: usize> Field for Jet<N> {}

impl<const N: usize> ComplexField for Jet<N> {
    type RealField = Self;

    #[inline]
    fn from_real(re: Self) -> Self {
        re
    }
    #[inline]
    fn real(self) -> Self {
        self
    }
    #[inline]
    fn imaginary(self) -> Self {
        Self::zero()
    }
    #[inline]
    fn modulus(self) -> Self {
        Jet::abs(self)
    }
    #[inline]
    fn modulus_squared(self) -> Self {
        self * self
    }
    #[inline]
    fn argument(self) -> Self {
        if self.c[0] < 0.0 { Self::constant(std::f64::consts::PI) } else { Self::zero() }
    }
    #[inline]
    fn norm1(self) -> Self {
        Jet::abs(self)
    }
    #[inline]
    fn scale(self, factor: Self) -> Self {
        self * factor
    }
    #[inline]
    fn unscale(self, factor: Self) -> Self {
        self / factor
    }
    #[inline]
    fn floor(self) -> Self {
        Jet::floor(self)
    }
    #[inline]
    fn ceil(self) -> Self {
        Jet::ceil(self)
    }
    #[inline]
    fn round(self) -> Self {
        Jet::round(self)
    }
    #[inline]
    fn trunc(self) -> Self {
        Jet::trunc(self)
    }
    #[inline]
    fn fract(self) -> Self {
        Jet::fract(self)
    }
    #[inline]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Jet::mul_add(self, a, b)
    }
    #[inline]
    fn abs(self) -> Self {
        Jet::abs(self)
    }
    #[inline]
    fn hypot(self, other: Self) -> Self {
        Jet::hypot(self, other)
    }
    #[inline]
    fn recip(self) -> Self {
        Jet::recip(self)
    }
    #[inline]
    fn conjugate(self) -> Self {
        self
    }
    #[inline]
    fn sin(self) -> Self {
        Jet::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        Jet::cos(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        Jet::sin_cos(self)
    }
    #[inline]
    fn sinh_cosh(self) -> (Self, Self) {
        Jet::sinh_cosh(self)
    }
    #[inline]
    fn tan(self) -> Self {
        Jet::tan(self)
    }
    #[inline]
    fn asin(self) -> Self {
        Jet::asin(self)
    }
    #[inline]
    fn acos(self) -> Self {
        Jet::acos(self)
    }
    #[inline]
    fn atan(self) -> Self {
        Jet::atan(self)
    }
    #[inline]
    fn sinh(self) -> Self {
        Jet::sinh(self)
    }
    #[inline]
    fn cosh(self) -> Self {
        Jet::cosh(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        Jet::tanh(self)
    }
    #[inline]
    fn asinh(self) -> Self {
        Jet::asinh(self)
    }
    #[inline]
    fn acosh(self) -> Self {
        Jet::acosh(self)
    }
    #[inline]
    fn atanh(self) -> Self {
        Jet::atanh(self)
    }
    #[inline]
    fn log(self, base: Self) -> Self {
        Jet::log(self, base)
    }
    #[inline]
    fn log2(self) -> Self {
        Jet::log2(self)
    }
    #[inline]
    fn log10(self) -> Self {
        Jet::log10(self)
    }
    #[inline]
    fn ln(self) -> Self {
        Jet::ln(self)
    }
    #[inline]
    fn ln_1p(self) -> Self {
        Jet::ln_1p(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        Jet::sqrt(self)
    }
    #[inline]
    fn exp(self) -> Self {
        Jet::exp(self)
    }
    #[inline]
    fn exp2(self) -> Self {
        Jet::exp2(self)
    }
    #[inline]
    fn exp_m1(self) -> Self {
        Jet::exp_m1(self)
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        Jet::powi(self, n)
    }
    #[inline]
    fn powf(self, n: Self) -> Self {
        Jet::powf(self, n)
    }
    #[inline]
    fn powc(self, n: Self) -> Self {
        Jet::powf(self, n)
    }
    #[inline]
    fn cbrt(self) -> Self {
        Jet::cbrt(self)
    }
    /// Value part only.
    #[inline]
    fn is_finite(&self) -> bool {
        self.c[0].is_finite()
    }
    /// `Some(sqrt)` for a positive value part (or an exact zero jet), else `None`.
    #[inline]
    fn try_sqrt(self) -> Option<Self> {
        if self.c[0] > 0.0 {
            Some(Jet::sqrt(self))
        } else if self.c.iter().all(|&x| x == 0.0) {
            Some(Self::zero())
        } else {
            None
        }
    }
    #[inline]
    fn signum(self) -> Self {
        Jet::signum(self)
    }
}

impl<const N: usize> RealField for Jet<N> {
    #[inline]
    fn is_sign_positive(&self) -> bool {
        self.c[0].is_sign_positive()
    }
    #[inline]
    fn is_sign_negative(&self) -> bool {
        self.c[0].is_sign_negative()
    }
    #[inline]
    fn copysign(self, sign: Self) -> Self {
        Jet::copysign(self, sign)
    }
    /// By value part (the other argument's derivatives are discarded); NaN values lose.
    #[inline]
    fn max(self, other: Self) -> Self {
        if other.c[0] > self.c[0] || self.c[0].is_nan() { other } else { self }
    }
    /// By value part (the other argument's derivatives are discarded); NaN values lose.
    #[inline]
    fn min(self, other: Self) -> Self {
        if other.c[0] < self.c[0] || self.c[0].is_nan() { other } else { self }
    }
    /// By value part; never panics (unlike `f64::clamp` with `min > max`).
    #[inline]
    fn clamp(self, min: Self, max: Self) -> Self {
        if self.c[0] < min.c[0] {
            min
        } else if self.c[0] > max.c[0] {
            max
        } else {
            self
        }
    }
    #[inline]
    fn atan2(self, other: Self) -> Self {
        Jet::atan2(self, other)
    }
    #[inline]
    fn min_value() -> Option<Self> {
        Some(Self::constant(f64::MIN))
    }
    #[inline]
    fn max_value() -> Option<Self> {
        Some(Self::constant(f64::MAX))
    }
    #[inline]
    fn pi() -> Self {
        Self::constant(std::f64::consts::PI)
    }
    #[inline]
    fn two_pi() -> Self {
        Self::constant(std::f64::consts::TAU)
    }
    #[inline]
    fn frac_pi_2() -> Self {
        Self::constant(std::f64::consts::FRAC_PI_2)
    }
    #[inline]
    fn frac_pi_3() -> Self {
        Self::constant(std::f64::consts::FRAC_PI_3)
    }
    #[inline]
    fn frac_pi_4() -> Self {
        Self::constant(std::f64::consts::FRAC_PI_4)
    }
    #[inline]
    fn frac_pi_6() -> Self {
        Self::constant(std::f64::consts::FRAC_PI_6)
    }
    #[inline]
    fn frac_pi_8() -> Self {
        Self::constant(std::f64::consts::FRAC_PI_8)
    }
    #[inline]
    fn frac_1_pi() -> Self {
        Self::constant(std::f64::consts::FRAC_1_PI)
    }
    #[inline]
    fn frac_2_pi() -> Self {
        Self::constant(std::f64::consts::FRAC_2_PI)
    }
    #[inline]
    fn frac_2_sqrt_pi() -> Self {
        Self::constant(std::f64::consts::FRAC_2_SQRT_PI)
    }
    #[inline]
    fn e() -> Self {
        Self::constant(std::f64::consts::E)
    }
    #[inline]
    fn log2_e() -> Self {
        Self::constant(std::f64::consts::LOG2_E)
    }
    #[inline]
    fn log10_e() -> Self {
        Self::constant(std::f64::consts::LOG10_E)
    }
    #[inline]
    fn ln_2() -> Self {
        Self::constant(std::f64::consts::LN_2)
    }
    #[inline]
    fn ln_10() -> Self {
        Self::constant(std::f64::consts::LN_10)
    }
}

impl<const N: usize> crate::real::Real for Jet<N> {
    #[inline]
    fn re(&self) -> f64 {
        self.c[0]
    }
    #[inline]
    fn mulc(self, x: f64) -> Self {
        self.scale(x)
    }
}
