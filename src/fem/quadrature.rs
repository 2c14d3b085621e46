//! Gauss–Legendre quadrature: p points on [-1, 1] exact to degree 2p − 1, and its tensor product on
//! the cube [-1, 1]^d (p^d points, exact to degree 2p − 1 in each coordinate).

/// Gauss–Legendre points and weights on [-1, 1] (Newton iteration on P_p), ascending.
pub fn gauss_legendre(p: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; p];
    let mut w = vec![0.0; p];
    for i in 0..p {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (p as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=p {
                let pk = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = pk;
            }
            let pp = if p == 1 { 1.0 } else { p as f64 * (z * p1 - p0) / (z * z - 1.0) };
            dp = pp;
            let dz = p1 / pp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[p - 1 - i] = z;
        w[p - 1 - i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// The tensor Gauss–Legendre rule on [-1, 1]^d: p^d points (coordinate 0 fastest) and weights.
pub fn tensor_gauss_legendre(p: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let (x, w) = gauss_legendre(p);
    let count = p.pow(d as u32);
    let mut points = Vec::with_capacity(count);
    let mut weights = Vec::with_capacity(count);
    for flat in 0..count {
        let (mut rest, mut point, mut weight) = (flat, Vec::with_capacity(d), 1.0);
        for _ in 0..d {
            let i = rest % p;
            rest /= p;
            point.push(x[i]);
            weight *= w[i];
        }
        points.push(point);
        weights.push(weight);
    }
    (points, weights)
}
