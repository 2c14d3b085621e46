//! Interpolating quintic B-splines through timed samples (C⁴: value to fourth derivative continuous),
//! for flat-output plans given as timed poses only.
//!
//! Knots are the sample times with the not-a-knot end conditions (interior knots at t₃ … t_{n−4},
//! ends repeated six times), so n ≥ 6 samples interpolate exactly and a polynomial of degree ≤ 5 is
//! reproduced exactly. The collocation matrix is banded and totally positive, so it is solved by
//! banded Gaussian elimination without pivoting (de Boor).

use crate::error::{Error, Result};

const DEGREE: usize = 5;

/// A quintic interpolating spline with several value channels sharing the knots.
#[derive(Clone, Debug)]
pub struct QuinticSpline {
    knots: Vec<f64>,
    /// Coefficients per channel (n each).
    coefficients: Vec<Vec<f64>>,
}

impl QuinticSpline {
    /// Interpolate `values[channel][i]` at strictly increasing `times[i]` (at least 6).
    pub fn interpolate(times: &[f64], values: &[Vec<f64>]) -> Result<QuinticSpline> {
        let n = times.len();
        if n < DEGREE + 1 {
            return Err(Error::Input(format!("a spline through timed poses needs at least {} samples, got {n}", DEGREE + 1)));
        }
        if times.windows(2).any(|w| !(w[1] > w[0])) || times.iter().any(|t| !t.is_finite()) {
            return Err(Error::Input("spline sample times must be finite and strictly increasing".into()));
        }
        if values.iter().any(|v| v.len() != n || v.iter().any(|x| !x.is_finite())) {
            return Err(Error::Input("every spline channel needs one finite value per sample".into()));
        }
        let mut knots = vec![times[0]; DEGREE + 1];
        knots.extend_from_slice(&times[3..n - 3]);
        knots.extend(std::iter::repeat_n(times[n - 1], DEGREE + 1));
        // Band storage: row i holds columns i - DEGREE ..= i + DEGREE at offsets 0 ..= 2 DEGREE.
        let w = 2 * DEGREE + 1;
        let mut band = vec![0.0; n * w];
        for (i, &t) in times.iter().enumerate() {
            let span = find_span(&knots, n, t);
            let mut ders = [[0.0; DEGREE + 1]; 1];
            basis_derivatives::<1>(&knots, span, t, &mut ders);
            for (r, v) in ders[0].iter().enumerate() {
                let col = span - DEGREE + r;
                band[i * w + (col + DEGREE - i)] = *v;
            }
        }
        let mut rhs: Vec<Vec<f64>> = values.to_vec();
        // Forward elimination without pivoting.
        for k in 0..n {
            let pivot = band[k * w + DEGREE];
            if pivot.abs() < 1e-300 {
                return Err(Error::Numerical("singular spline collocation matrix (sample times too close?)".into()));
            }
            for i in k + 1..(k + DEGREE + 1).min(n) {
                let f = band[i * w + (k + DEGREE - i)] / pivot;
                if f == 0.0 {
                    continue;
                }
                for j in k..(k + DEGREE + 1).min(n) {
                    band[i * w + (j + DEGREE - i)] -= f * band[k * w + (j + DEGREE - k)];
                }
                for r in rhs.iter_mut() {
                    r[i] -= f * r[k];
                }
            }
        }
        // Back substitution.
        for r in rhs.iter_mut() {
            for k in (0..n).rev() {
                let mut acc = r[k];
                for j in k + 1..(k + DEGREE + 1).min(n) {
                    acc -= band[k * w + (j + DEGREE - k)] * r[j];
                }
                r[k] = acc / band[k * w + DEGREE];
            }
        }
        Ok(QuinticSpline { knots, coefficients: rhs })
    }

    /// Value and derivatives 0..=4 of every channel at `t` (clamped to the sample range).
    pub fn derivatives(&self, t: f64) -> Vec<[f64; 5]> {
        let n = self.coefficients.first().map_or(0, |c| c.len());
        let t = t.clamp(self.knots[0], self.knots[self.knots.len() - 1]);
        let span = find_span(&self.knots, n, t);
        let mut ders = [[0.0; DEGREE + 1]; 5];
        basis_derivatives::<5>(&self.knots, span, t, &mut ders);
        self.coefficients.iter().map(|c| std::array::from_fn(|k| (0..=DEGREE).map(|r| ders[k][r] * c[span - DEGREE + r]).sum())).collect()
    }
}

/// Knot span index j with knots[j] ≤ t < knots[j+1] (the last non-empty span at the right end).
fn find_span(knots: &[f64], n: usize, t: f64) -> usize {
    if t >= knots[n] {
        return n - 1;
    }
    let (mut lo, mut hi) = (DEGREE, n);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if t < knots[mid] {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Non-zero basis functions of degree 5 on `span` and their derivatives up to order K − 1 at t
/// (The NURBS Book, algorithm A2.3): ders[k][r] = d^k/dt^k N_{span−5+r}(t).
fn basis_derivatives<const K: usize>(knots: &[f64], span: usize, t: f64, ders: &mut [[f64; DEGREE + 1]; K]) {
    let p = DEGREE;
    let mut ndu = [[0.0; DEGREE + 1]; DEGREE + 1];
    let mut left = [0.0; DEGREE + 1];
    let mut right = [0.0; DEGREE + 1];
    ndu[0][0] = 1.0;
    for j in 1..=p {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            ndu[j][r] = right[r + 1] + left[j - r];
            let temp = ndu[r][j - 1] / ndu[j][r];
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    for j in 0..=p {
        ders[0][j] = ndu[j][p];
    }
    let mut a = [[0.0; DEGREE + 1]; 2];
    for r in 0..=p {
        let (mut s1, mut s2) = (0usize, 1usize);
        a[0] = [0.0; DEGREE + 1];
        a[0][0] = 1.0;
        for k in 1..K.min(p + 1) {
            let mut d = 0.0;
            let rk = r as isize - k as isize;
            let pk = p - k;
            if r >= k {
                a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                d = a[s2][0] * ndu[rk as usize][pk];
            }
            let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
            let j2 = if (r as isize - 1) <= pk as isize { k - 1 } else { p - r };
            for j in j1..=j2 {
                let idx = (rk + j as isize) as usize;
                a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                d += a[s2][j] * ndu[idx][pk];
            }
            if r <= pk {
                a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                d += a[s2][k] * ndu[r][pk];
            }
            ders[k][r] = d;
            std::mem::swap(&mut s1, &mut s2);
        }
    }
    let mut f = p as f64;
    for k in 1..K.min(p + 1) {
        for j in 0..=p {
            ders[k][j] *= f;
        }
        f *= (p - k) as f64;
    }
}
