//! The quintic interpolating spline: exact on polynomials of degree ≤ 5 (with derivatives up to the
//! fourth), interpolating, C⁴ across knots, and accurate on smooth functions.
use geoflat::spline::QuinticSpline;

fn times(n: usize, jitter: f64) -> Vec<f64> {
    // Non-uniform, strictly increasing.
    (0..n).map(|i| i as f64 * 0.1 + jitter * ((i * 7 % 5) as f64 - 2.0) * 0.01).collect()
}

#[test]
fn reproduces_quintics_with_derivatives() {
    let t = times(17, 1.0);
    let p = |x: f64| [1.0 - 2.0 * x + 0.5 * x * x + 0.3 * x.powi(3) - 0.7 * x.powi(4) + 0.2 * x.powi(5), 0.0, 0.0, 0.0, 0.0];
    let d = |x: f64| {
        [
            1.0 - 2.0 * x + 0.5 * x * x + 0.3 * x.powi(3) - 0.7 * x.powi(4) + 0.2 * x.powi(5),
            -2.0 + x + 0.9 * x * x - 2.8 * x.powi(3) + x.powi(4),
            1.0 + 1.8 * x - 8.4 * x * x + 4.0 * x.powi(3),
            1.8 - 16.8 * x + 12.0 * x * x,
            -16.8 + 24.0 * x,
        ]
    };
    let values = vec![t.iter().map(|&x| p(x)[0]).collect::<Vec<_>>(), t.iter().map(|&x| 2.0 * x - 1.0).collect()];
    let s = QuinticSpline::interpolate(&t, &values).unwrap();
    for k in 0..200 {
        let x = t[0] + (t[16] - t[0]) * k as f64 / 199.0;
        let got = s.derivatives(x);
        let want = d(x);
        for i in 0..5 {
            assert!((got[0][i] - want[i]).abs() < 1e-8 * (1.0 + want[i].abs()), "derivative {i} at {x}: {} vs {}", got[0][i], want[i]);
        }
        assert!((got[1][0] - (2.0 * x - 1.0)).abs() < 1e-12 && (got[1][1] - 2.0).abs() < 1e-10 && got[1][4].abs() < 1e-6);
    }
}

#[test]
fn interpolates_is_c4_and_converges_on_a_sine() {
    let t = times(101, 0.5);
    let f: Vec<f64> = t.iter().map(|x| (3.0 * x).sin()).collect();
    let s = QuinticSpline::interpolate(&t, std::slice::from_ref(&f)).unwrap();
    for (x, y) in t.iter().zip(&f) {
        assert!((s.derivatives(*x)[0][0] - y).abs() < 1e-12);
    }
    // Continuity of the 4th derivative across interior knots.
    for &x in &t[5..95] {
        let (a, b) = (s.derivatives(x - 1e-9)[0], s.derivatives(x + 1e-9)[0]);
        assert!((a[4] - b[4]).abs() < 1e-5, "4th derivative jumps at {x}: {} vs {}", a[4], b[4]);
    }
    // Convergence in the interior: halving h divides the value error by ~2⁶ and the snap error by
    // ~2² (the orders of quintic interpolation).
    let worst = |h: f64| {
        let t: Vec<f64> = (0..=(10.0 / h).round() as usize).map(|i| i as f64 * h + 0.2 * h * ((i * 7 % 5) as f64 - 2.0) / 2.0).collect();
        let f: Vec<f64> = t.iter().map(|x| (3.0 * x).sin()).collect();
        let s = QuinticSpline::interpolate(&t, &[f]).unwrap();
        let mut w = [0.0f64; 5];
        for k in 0..500 {
            let x = 2.0 + 6.0 * k as f64 / 499.0;
            let d = s.derivatives(x)[0];
            let exact = [(3.0 * x).sin(), 3.0 * (3.0 * x).cos(), -9.0 * (3.0 * x).sin(), -27.0 * (3.0 * x).cos(), 81.0 * (3.0 * x).sin()];
            for i in 0..5 {
                w[i] = w[i].max((d[i] - exact[i]).abs());
            }
        }
        w
    };
    let (a, b) = (worst(0.1), worst(0.05));
    println!("h = 0.1: {a:?}\nh = 0.05: {b:?}");
    assert!(a[0] < 1e-6 && a[2] < 1e-3 && a[4] < 0.02 * 81.0, "{a:?}");
    assert!(a[0] / b[0] > 30.0 && a[2] / b[2] > 10.0 && a[4] / b[4] > 3.0, "{a:?} {b:?}");
}

#[test]
fn bad_input_is_refused() {
    assert!(QuinticSpline::interpolate(&[0.0, 1.0, 2.0], &[vec![0.0; 3]]).is_err());
    assert!(QuinticSpline::interpolate(&[0.0, 1.0, 2.0, 2.0, 3.0, 4.0], &[vec![0.0; 6]]).is_err());
    assert!(QuinticSpline::interpolate(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], &[vec![0.0, 1.0, f64::NAN, 0.0, 0.0, 0.0]]).is_err());
}
