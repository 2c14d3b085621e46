//! Truncated Taylor polynomials (`geoflat::jet::Jet`): elementary functions against num-dual's
//! `Dual3_64` (orders 0..=3) and independent 4th-order references, exact polynomial arithmetic,
//! atan2 in every quadrant, and nalgebra linear algebra on jets.
use geoflat::jet::{Jet, Jet4};
use nalgebra::{ComplexField, DMatrix, DVector, Matrix3, RealField};
use num_dual::Dual3_64;

type J = Jet<5>;

/// A real constant in any `RealField`.
fn k<T: RealField>(x: f64) -> T {
    nalgebra::convert(x)
}

/// |a - b| <= tol * max(1, |b|).
fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn assert_jet_eq(a: &J, b: &J, tol: f64, what: &str) {
    for i in 0..5 {
        assert!(close(a.c[i], b.c[i], tol), "{what}: c[{i}] {} vs {} ({a} vs {b})", a.c[i], b.c[i]);
    }
}

/// Derivatives of the polynomial `sum c_k s^k` at `s = t`, orders 0..=3, as a `Dual3_64`.
fn dual_at(c: &[f64; 5], t: f64) -> Dual3_64 {
    let d = |m: usize| -> f64 {
        (m..5)
            .map(|kk| {
                let falling: f64 = ((kk - m + 1)..=kk).map(|i| i as f64).product();
                c[kk] * falling * t.powi((kk - m) as i32)
            })
            .sum()
    };
    Dual3_64::new(d(0), d(1), d(2), d(3))
}

/// The jet of `f(x(t))`, `x(t) = sum input_k t^k`, must match num-dual's `Dual3` through order 3
/// (1e-12 relative) and a 5-point central difference of Dual3's analytic 3rd derivative at order 4.
fn check_unary(name: &str, fj: fn(J) -> J, fd: fn(Dual3_64) -> Dual3_64, input: [f64; 5]) {
    let j = fj(J::new(input));
    let d = fd(dual_at(&input, 0.0));
    for (kk, (a, b)) in [d.re, d.v1, d.v2, d.v3].into_iter().enumerate().map(|(i, b)| (i, (j.derivative(i), b))) {
        assert!(close(a, b, 1e-12), "{name} at {input:?}: order {kk}: jet {a} vs dual3 {b}");
    }
    let h = 1e-3;
    let d3 = |t: f64| fd(dual_at(&input, t)).v3;
    let d4 = (-d3(2.0 * h) + 8.0 * d3(h) - 8.0 * d3(-h) + d3(-2.0 * h)) / (12.0 * h);
    assert!(close(j.derivative(4), d4, 1e-6), "{name} at {input:?}: order 4: jet {} vs FD {d4}", j.derivative(4));
}

/// Check `f` (a generic body in `x: T`) at value parts `pts`, along `x = x0 + t` and along the
/// non-trivial jet `x0 + 0.3 t - 0.2 t^2 + 0.1 t^3 + 0.05 t^4`.
macro_rules! check {
    ($name:literal, |$x:ident| $body:expr, $pts:expr) => {{
        fn f<T: RealField + Copy>($x: T) -> T {
            $body
        }
        for &x0 in $pts.iter() {
            check_unary($name, f::<J>, f::<Dual3_64>, [x0, 1.0, 0.0, 0.0, 0.0]);
            check_unary($name, f::<J>, f::<Dual3_64>, [x0, 0.3, -0.2, 0.1, 0.05]);
        }
    }};
}

const ANY: [f64; 4] = [-1.3, 0.2, 0.7, 2.1];
const POS: [f64; 3] = [0.3, 0.7, 2.5];
const UNIT: [f64; 3] = [-0.6, 0.1, 0.7];

#[test]
fn elementary_functions_match_dual3_and_fourth_order_reference() {
    check!("mul", |x| x * x.sin() * k::<T>(1.5), ANY);
    check!("div", |x| (x + k::<T>(0.5)) / (x * x + k::<T>(1.0)), ANY);
    check!("recip", |x| x.recip(), [-1.3, 0.7, 2.1]);
    check!("exp", |x| x.exp(), ANY);
    check!("exp2", |x| x.exp2(), ANY);
    check!("exp_m1", |x| x.exp_m1(), ANY);
    check!("ln", |x| x.ln(), POS);
    check!("ln_1p", |x| x.ln_1p(), [-0.5, 0.7, 3.0]);
    check!("log", |x| x.log(k::<T>(3.0)), POS);
    check!("log2", |x| x.log2(), POS);
    check!("log10", |x| x.log10(), POS);
    check!("sqrt", |x| x.sqrt(), POS);
    check!("cbrt", |x| x.cbrt(), POS);
    check!("powi3", |x| x.powi(3), ANY);
    check!("powi7", |x| x.powi(7), ANY);
    check!("powi-2", |x| x.powi(-2), [-1.3, 0.7, 2.1]);
    check!("powf", |x| x.powf(k::<T>(2.5)), POS);
    check!("powf_jet", |x| x.powf(x.sin()), POS);
    check!("powc", |x| x.powc(x), POS);
    check!("sin", |x| x.sin(), ANY);
    check!("cos", |x| x.cos(), ANY);
    check!(
        "sin_cos",
        |x| {
            let (s, c) = x.sin_cos();
            s * k::<T>(2.0) + c * c
        },
        ANY
    );
    check!("tan", |x| x.tan(), [-1.0, 0.2, 0.7, 1.3]);
    check!("asin", |x| x.asin(), UNIT);
    check!("acos", |x| x.acos(), UNIT);
    check!("atan", |x| x.atan(), ANY);
    check!("atan2", |x| (x.sin() + k::<T>(0.3)).atan2(x.cos() * k::<T>(2.0) - k::<T>(0.5)), ANY);
    check!("sinh", |x| x.sinh(), ANY);
    check!("cosh", |x| x.cosh(), ANY);
    check!("tanh", |x| x.tanh(), ANY);
    check!("asinh", |x| x.asinh(), ANY);
    check!("acosh", |x| x.acosh(), [1.3, 2.5]);
    check!("atanh", |x| x.atanh(), UNIT);
    check!("hypot", |x| x.hypot(x.sin() + k::<T>(0.5)), ANY);
    check!("mul_add", |x| x.mul_add(x.exp(), x.cos()), ANY);
    check!("abs", |x| (x * x.cos()).abs(), ANY);
    check!("composite", |x| (x.sin() * x.exp()).atan() + (x * x + k::<T>(1.0)).sqrt().ln(), ANY);
}

#[test]
fn negative_cbrt_is_odd_extension() {
    for x0 in [-2.0, -0.3] {
        let x = J::new([x0, 0.3, -0.2, 0.1, 0.05]);
        assert_jet_eq(&x.cbrt(), &-(-x).cbrt(), 1e-13, "cbrt(-x) = -cbrt(x)");
        assert_jet_eq(&x.cbrt().powi(3), &x, 1e-13, "cbrt^3");
    }
}

#[test]
fn composition_identities_all_five_coefficients() {
    let jets = |x0: f64| [J::new([x0, 0.3, -0.2, 0.1, 0.05]), J::variable(x0, 1.0), J::new([x0, -1.1, 0.4, 0.7, -0.3])];
    let one = J::constant(1.0);
    for x0 in [0.3, 0.7, 2.5] {
        for x in jets(x0) {
            assert_jet_eq(&x.ln().exp(), &x, 1e-13, "exp(ln x)");
            assert_jet_eq(&(x.sqrt() * x.sqrt()), &x, 1e-13, "sqrt^2");
            assert_jet_eq(&x.cbrt().powi(3), &x, 1e-13, "cbrt^3");
            assert_jet_eq(&x.powf(J::constant(2.5)), &(x * x * x.sqrt()), 1e-13, "x^2.5");
            assert_jet_eq(&x.powi(-3), &(x * x * x).recip(), 1e-13, "x^-3");
            assert_jet_eq(&x.powi(5), &(x * x * x * x * x), 1e-13, "x^5");
            assert_jet_eq(&x.powf(x), &(x * x.ln()).exp(), 1e-13, "x^x");
            assert_jet_eq(&x.log2(), &(x.ln() / J::constant(2f64.ln())), 1e-13, "log2");
            assert_jet_eq(&x.log10(), &(x.ln() / J::constant(10f64.ln())), 1e-13, "log10");
            assert_jet_eq(&x.log(x + 2.0), &(x.ln() / (x + 2.0).ln()), 1e-13, "log jet base");
            assert_jet_eq(&x.ln_1p(), &(x + 1.0).ln(), 1e-13, "ln_1p");
            assert_jet_eq(&x.recip(), &(one / x), 1e-13, "recip");
        }
    }
    for x0 in [-1.3, 0.2, 0.7, 2.1] {
        for x in jets(x0) {
            assert_jet_eq(&x.exp().ln(), &x, 1e-13, "ln(exp x)");
            let (s, c) = x.sin_cos();
            assert_jet_eq(&s, &x.sin(), 0.0, "sin_cos.0");
            assert_jet_eq(&c, &x.cos(), 0.0, "sin_cos.1");
            assert_jet_eq(&(s * s + c * c), &one, 1e-13, "sin^2 + cos^2");
            assert_jet_eq(&(x.tan() * c), &s, 1e-13, "tan cos = sin");
            let (sh, ch) = (x.sinh(), x.cosh());
            assert_jet_eq(&(ch * ch - sh * sh), &one, 1e-12, "cosh^2 - sinh^2");
            assert_jet_eq(&(x.tanh() * ch), &sh, 1e-13, "tanh cosh = sinh");
            assert_jet_eq(&x.exp2(), &(x * 2f64.ln()).exp(), 1e-13, "exp2");
            assert_jet_eq(&(x.exp_m1() + 1.0), &x.exp(), 1e-13, "exp_m1");
            assert_jet_eq(&x.sinh().asinh(), &x, 1e-13, "asinh(sinh x)");
            assert_jet_eq(&x.tanh().atanh(), &x, 1e-12, "atanh(tanh x)");
            assert_jet_eq(&x.atan().tan(), &x, 1e-13, "tan(atan x)");
            let y = x.sin() + 0.5;
            let hyp = x.hypot(y);
            assert_jet_eq(&(hyp * hyp), &(x * x + y * y), 1e-13, "hypot^2");
        }
    }
    for x0 in [-1.2, -0.4, 0.3, 1.1] {
        for x in jets(x0) {
            assert_jet_eq(&x.sin().asin(), &x, 1e-12, "asin(sin x)");
            assert_jet_eq(&x.tan().atan(), &x, 1e-12, "atan(tan x)");
        }
    }
    for x0 in [0.4, 1.5, 2.8] {
        for x in jets(x0) {
            assert_jet_eq(&x.cos().acos(), &x, 1e-12, "acos(cos x)");
            assert_jet_eq(&x.cosh().acosh(), &x, 1e-12, "acosh(cosh x)");
        }
    }
}

#[test]
fn closed_form_derivatives() {
    // x = x0 + t: all derivatives of exp are e^x0; of sin cycle sin, cos, -sin, -cos, sin.
    let x0 = 0.7f64;
    let x = J::variable(x0, 1.0);
    let e = x.exp().derivatives();
    assert!(e.iter().all(|&d| close(d, x0.exp(), 1e-14)), "{e:?}");
    let s = x.sin().derivatives();
    let want = [x0.sin(), x0.cos(), -x0.sin(), -x0.cos(), x0.sin()];
    (0..5).for_each(|i| assert!(close(s[i], want[i], 1e-14), "sin^({i})"));
    // ln: (-1)^(k-1) (k-1)! / x^k.
    let l = x.ln().derivatives();
    let want = [x0.ln(), 1.0 / x0, -1.0 / x0.powi(2), 2.0 / x0.powi(3), -6.0 / x0.powi(4)];
    (0..5).for_each(|i| assert!(close(l[i], want[i], 1e-13), "ln^({i})"));
    // sqrt(1 + t) = 1 + t/2 - t^2/8 + t^3/16 - 5 t^4/128.
    assert_jet_eq(&J::variable(1.0, 1.0).sqrt(), &J::new([1.0, 0.5, -0.125, 0.0625, -5.0 / 128.0]), 1e-15, "sqrt");
    // atan(t) = t - t^3/3.
    assert_jet_eq(&J::variable(0.0, 1.0).atan(), &J::new([0.0, 1.0, 0.0, -1.0 / 3.0, 0.0]), 1e-15, "atan");
    // tan(t) = t + t^3/3; tanh(t) = t - t^3/3.
    assert_jet_eq(&J::variable(0.0, 1.0).tan(), &J::new([0.0, 1.0, 0.0, 1.0 / 3.0, 0.0]), 1e-15, "tan");
    assert_jet_eq(&J::variable(0.0, 1.0).tanh(), &J::new([0.0, 1.0, 0.0, -1.0 / 3.0, 0.0]), 1e-15, "tanh");
    // asin(t) = t + t^3/6; asinh(t) = t - t^3/6; atanh(t) = t + t^3/3.
    assert_jet_eq(&J::variable(0.0, 1.0).asin(), &J::new([0.0, 1.0, 0.0, 1.0 / 6.0, 0.0]), 1e-15, "asin");
    assert_jet_eq(&J::variable(0.0, 1.0).asinh(), &J::new([0.0, 1.0, 0.0, -1.0 / 6.0, 0.0]), 1e-15, "asinh");
    assert_jet_eq(&J::variable(0.0, 1.0).atanh(), &J::new([0.0, 1.0, 0.0, 1.0 / 3.0, 0.0]), 1e-15, "atanh");
}

#[test]
fn constructors_and_accessors() {
    let j = J::from_derivatives(&[1.0, 2.0, 6.0, 12.0]);
    assert_eq!(j.c, [1.0, 2.0, 3.0, 2.0, 0.0]);
    assert_eq!(j.derivatives(), [1.0, 2.0, 6.0, 12.0, 0.0]);
    assert_eq!(j.derivative(3), 12.0);
    assert_eq!(j.re(), 1.0);
    assert_eq!(j.shift().c, [2.0, 6.0, 6.0, 0.0, 0.0]);
    assert_eq!(J::from_derivatives(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]).derivatives(), [1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(J::constant(3.0).c, [3.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(J::variable(3.0, 2.0).c, [3.0, 2.0, 0.0, 0.0, 0.0]);
    assert_eq!(Jet::<1>::variable(3.0, 2.0).c, [3.0]);
    assert_eq!(Jet4::constant(2.0), J::constant(2.0));
    assert_eq!(<J as geoflat::real::Real>::re(&j), 1.0);
    assert_eq!(<J as geoflat::real::Real>::c(2.5), J::constant(2.5));
    assert_eq!(format!("{}", J::new([1.0, 2.0, 0.5, 0.0, -1.0])), "1 + 2 t + 0.5 t^2 + 0 t^3 + -1 t^4");
}

#[test]
fn polynomial_arithmetic_is_exact_truncated() {
    let p = J::new([1.0, 2.0, 3.0, 0.0, 0.0]); // 1 + 2t + 3t^2
    let q = J::new([2.0, -1.0, 0.0, 0.5, 0.0]); // 2 - t + t^3/2
    assert_eq!((p * q).c, [2.0, 3.0, 4.0, -2.5, 1.0]);
    assert_eq!((p / q).c, [0.5, 1.25, 2.125, 0.9375, 0.15625]);
    assert_jet_eq(&((p / q) * q), &p, 1e-15, "(p/q) q");
    assert_eq!((p + q).c, [3.0, 1.0, 3.0, 0.5, 0.0]);
    assert_eq!((p - q).c, [-1.0, 3.0, 3.0, -0.5, 0.0]);
    assert_eq!((-p).c, [-1.0, -2.0, -3.0, 0.0, 0.0]);
    assert_eq!(J::variable(1.0, 1.0).recip().c, [1.0, -1.0, 1.0, -1.0, 1.0]);
    assert_eq!(J::variable(1.0, 1.0).powi(3).c, [1.0, 3.0, 3.0, 1.0, 0.0]);
    assert_eq!(J::variable(0.0, 1.0).powi(2).c, [0.0, 0.0, 1.0, 0.0, 0.0]);
    assert_eq!(J::variable(0.0, 1.0).powi(7).c, [0.0; 5]);
    assert_eq!(J::variable(0.0, 1.0).powf(J::constant(3.0)).c, [0.0, 0.0, 0.0, 1.0, 0.0]);
    // Scalars on either side, and the *Assign forms.
    assert_eq!((2.0 * p + 1.0).c, [3.0, 4.0, 6.0, 0.0, 0.0]);
    assert_eq!((1.0 - p).c, [0.0, -2.0, -3.0, 0.0, 0.0]);
    assert_eq!((p / 2.0).c, [0.5, 1.0, 1.5, 0.0, 0.0]);
    assert_eq!((1.0 / J::variable(1.0, 1.0)).c, [1.0, -1.0, 1.0, -1.0, 1.0]);
    let mut r = p;
    r *= q;
    r += p;
    r -= q;
    r /= q;
    assert_jet_eq(&r, &((p * q + p - q) / q), 1e-15, "assign ops");
    let (rp, rq) = (&p, &q);
    assert_eq!((rp * rq).c, (p * q).c);
    assert_eq!((rp / 2.0 + rq).c, (p / 2.0 + q).c);
    // Remainder: a % b = a - b trunc(a0/b0).
    let a = J::new([2.3, 1.0, 0.5, 0.0, 0.0]);
    let b = J::new([0.5, 0.1, 0.0, 0.0, 0.0]);
    let m = a % b;
    assert!(close(m.c[0], 2.3 % 0.5, 1e-15));
    assert_eq!(&m.c[1..], &(a - b * 4.0).c[1..]);
    assert_eq!((a % 1.0).c[1..], a.c[1..]);
    // Sum / Product.
    assert_eq!([p, q].iter().sum::<J>(), p + q);
    assert_eq!([p, q].into_iter().product::<J>(), p * q);
    // Piecewise-constant functions give constant jets; fract keeps the derivatives.
    let x = J::new([-2.7, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(ComplexField::floor(x), J::constant(-3.0));
    assert_eq!(ComplexField::ceil(x), J::constant(-2.0));
    assert_eq!(ComplexField::round(x), J::constant(-3.0));
    assert_eq!(ComplexField::trunc(x), J::constant(-2.0));
    let fr = ComplexField::fract(x);
    assert!(close(fr.c[0], (-2.7f64).fract(), 1e-15));
    assert_eq!(fr.c[1..], x.c[1..]);
    assert_eq!(ComplexField::abs(x), -x);
    assert_eq!(ComplexField::signum(x), J::constant(-1.0));
    assert_eq!(RealField::copysign(x, J::constant(1.0)), -x);
    assert_eq!(RealField::copysign(x, J::constant(-1.0)), x);
}

#[test]
fn comparisons_use_the_value_part() {
    let a = J::new([1.0, 5.0, 0.0, 0.0, 0.0]);
    let b = J::new([2.0, -5.0, 0.0, 0.0, 0.0]);
    assert!(a < b);
    assert!(b > a);
    assert_eq!(RealField::max(a, b), b);
    assert_eq!(RealField::min(a, b), a);
    assert_eq!(RealField::clamp(J::constant(3.0), a, b), b);
    assert_eq!(RealField::clamp(J::constant(1.5), a, b), J::constant(1.5));
    assert!(RealField::is_sign_positive(&a) && RealField::is_sign_negative(&-a));
    // Singular derivatives give inf/NaN, never a panic.
    let z = J::variable(0.0, 1.0);
    let (s, l) = (z.sqrt(), z.ln());
    assert_eq!(s.c[0], 0.0);
    assert!(!s.c[1].is_finite() && l.c[0] == f64::NEG_INFINITY && !l.c[1].is_finite());
    let o = J::constant(0.0);
    let _ = (o.atan2(o), o.hypot(o), z.cbrt(), z.powf(J::constant(0.5)), z.asin(), o.recip(), z.powi(-2));
}

/// atan2 of `(r sin a, r cos a)` must be `a` (mod 2 pi) for all coefficients.
#[test]
fn atan2_all_quadrants_and_near_zero_x() {
    use std::f64::consts::{FRAC_PI_2, PI};
    let r = J::new([1.7, -0.4, 0.3, 0.2, -0.1]);
    for a0 in [0.3, 2.0, -2.5, -0.4, FRAC_PI_2, -FRAC_PI_2, PI - 1e-3, -PI + 1e-3, 3.0, FRAC_PI_2 + 1e-9, FRAC_PI_2 - 1e-9] {
        let a = J::new([a0, 0.8, -0.3, 0.25, 0.1]);
        let (s, c) = a.sin_cos();
        let v = (r * s).atan2(r * c);
        assert_jet_eq(&v, &a, 1e-12, &format!("atan2 at a0 = {a0}"));
    }
    // Exactly x0 = 0 (x crossing zero), against pi/2 - atan(x/y) for y > 0 and -pi/2 - atan(x/y).
    for y0 in [1.0, -0.8] {
        let x = J::new([0.0, 0.3, -0.1, 0.2, 0.05]);
        let y = J::new([y0, 0.2, 0.1, -0.3, 0.4]);
        let want = J::constant(FRAC_PI_2.copysign(y0)) - (x / y).atan();
        assert_jet_eq(&y.atan2(x), &want, 1e-13, &format!("atan2 at x = 0, y0 = {y0}"));
    }
    // x < 0 on the branch cut (y0 = +0): atan(y/x) + pi.
    let x = J::new([-1.3, 0.3, -0.1, 0.2, 0.05]);
    let y = J::new([0.0, 0.2, 0.1, -0.3, 0.4]);
    assert_jet_eq(&y.atan2(x), &((y / x).atan() + PI), 1e-13, "atan2 at y = 0, x < 0");
    // Away from x = 0 the four quadrants agree with Dual3's atan(y/x) through order 3.
    for (ys, xs) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)] {
        let yc = [0.6 * ys, 0.2, -0.1, 0.3, 0.05];
        let xc = [0.9 * xs, -0.4, 0.2, 0.1, -0.2];
        let v = J::new(yc).atan2(J::new(xc));
        let d = RealField::atan2(dual_at(&yc, 0.0), dual_at(&xc, 0.0));
        for (i, b) in [d.re, d.v1, d.v2, d.v3].into_iter().enumerate() {
            assert!(close(v.derivative(i), b, 1e-12), "quadrant ({ys}, {xs}) order {i}");
        }
    }
}

/// A(t) = B(t)^T B(t) + 4 I (symmetric positive definite), b(t): polynomial jets.
fn spd_system() -> (DMatrix<J>, DVector<J>) {
    let bm = DMatrix::from_fn(4, 4, |i, j| {
        let s = (i * 4 + j) as f64;
        J::new([(0.3 * s).sin(), 0.2 * (0.7 * s).cos(), -0.1 * (s * 0.11), 0.05 * (s + 1.0).ln(), 0.02 * (s - 7.0)])
    });
    let a = bm.transpose() * &bm + DMatrix::from_diagonal_element(4, 4, J::constant(4.0));
    let b = DVector::from_fn(4, |i, _| J::new([1.0 + i as f64, -0.5 * i as f64, 0.3, (i as f64).sin(), 0.1]));
    (a, b)
}

fn assert_mat_close(m: &DMatrix<J>, want: &DMatrix<J>, tol: f64, what: &str) {
    for (x, y) in m.iter().zip(want.iter()) {
        assert_jet_eq(x, y, tol, what);
    }
}

/// Leibniz determinant (24 permutations), independent of nalgebra.
fn leibniz_det(a: &DMatrix<J>) -> J {
    let mut total = J::constant(0.0);
    let mut perm = [0usize, 1, 2, 3];
    fn permute(k: usize, perm: &mut [usize; 4], a: &DMatrix<J>, total: &mut J) {
        if k == 4 {
            let inversions = (0..4).flat_map(|i| (i + 1..4).map(move |j| (i, j))).filter(|&(i, j)| perm[i] > perm[j]).count();
            let sign = if inversions % 2 == 0 { 1.0 } else { -1.0 };
            *total += (0..4).map(|i| a[(i, perm[i])]).product::<J>() * sign;
            return;
        }
        for i in k..4 {
            perm.swap(k, i);
            permute(k + 1, perm, a, total);
            perm.swap(k, i);
        }
    }
    permute(0, &mut perm, a, &mut total);
    total
}

#[test]
fn nalgebra_lu_cholesky_inverse_determinant() {
    let (a, b) = spd_system();
    let x_lu = a.clone().lu().solve(&b).expect("LU solve");
    let x_ch = a.clone().cholesky().expect("SPD").solve(&b);
    let bm = DMatrix::from_iterator(4, 1, b.iter().copied());
    for (x, what) in [(&x_lu, "LU"), (&x_ch, "Cholesky")] {
        let ax = &a * x;
        assert_mat_close(&DMatrix::from_iterator(4, 1, ax.iter().copied()), &bm, 1e-12, what);
    }
    for (p, q) in x_lu.iter().zip(x_ch.iter()) {
        assert_jet_eq(p, q, 1e-12, "LU vs Cholesky");
    }
    let inv = a.clone().try_inverse().expect("invertible");
    let eye = DMatrix::from_diagonal_element(4, 4, J::constant(1.0));
    assert_mat_close(&(&a * &inv), &eye, 1e-12, "A A^-1");
    for (p, q) in (&inv * &b).iter().zip(x_lu.iter()) {
        assert_jet_eq(p, q, 1e-12, "A^-1 b");
    }
    let det = a.determinant();
    assert_jet_eq(&det, &leibniz_det(&a), 1e-12, "det vs Leibniz");
    assert_jet_eq(&det, &a.clone().lu().determinant(), 1e-12, "det vs LU");
    assert_jet_eq(&(det * inv.determinant()), &J::constant(1.0), 1e-12, "det A det A^-1");
    // Jacobi's formula: (det A)' = det A tr(A^-1 A').
    let da = a.map(|v| v.shift());
    let tr = (&inv * &da).trace();
    assert!(close(det.c[1], det.c[0] * tr.c[0], 1e-12));
    // Orders 0..=3 of det against the same computation in Dual3.
    let ad = a.map(|v| dual_at(&v.c, 0.0));
    let dd = ad.determinant();
    for (i, want) in [dd.re, dd.v1, dd.v2, dd.v3].into_iter().enumerate() {
        assert!(close(det.derivative(i), want, 1e-12), "det order {i}: {} vs {want}", det.derivative(i));
    }
    // Norm of a jet vector: |v|^2 = v . v.
    let n = b.norm();
    assert_jet_eq(&(n * n), &b.dot(&b), 1e-13, "norm^2");
}

#[test]
fn matrix3_rotations() {
    let rz = |a: J| {
        let (s, c) = a.sin_cos();
        let (o, z) = (J::constant(1.0), J::constant(0.0));
        Matrix3::new(c, -s, z, s, c, z, z, z, o)
    };
    let a = J::new([0.4, 1.0, -0.5, 0.2, 0.1]);
    let b = J::new([-1.1, 0.3, 0.7, -0.2, 0.05]);
    let (ra, rb) = (rz(a), rz(b));
    let prod = ra * rb;
    let want = rz(a + b);
    for (x, y) in prod.iter().zip(want.iter()) {
        assert_jet_eq(x, y, 1e-13, "Rz(a) Rz(b) = Rz(a + b)");
    }
    let rtr = ra.transpose() * ra;
    for (x, y) in rtr.iter().zip(Matrix3::<J>::identity().iter()) {
        assert_jet_eq(x, y, 1e-13, "R^T R = I");
    }
    let v = nalgebra::Vector3::new(a, b, a * b);
    assert_jet_eq(&(ra * v).norm(), &v.norm(), 1e-13, "|R v| = |v|");
}
