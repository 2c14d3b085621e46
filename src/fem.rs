//! Finite elements on a one-dimensional shape space: C^2 quintic Hermite elements on S^1 (periodic)
//! or on an interval, and Gauss–Legendre quadrature. Each node carries three scalar degrees of
//! freedom (value, first and second derivative in s); a Lie-algebra-valued spline has `dim`
//! coefficients per scalar degree of freedom, index `dof * dim + k`. A tensor-product mesh for higher
//! dimensional shape spaces would reuse `Element1d` per coordinate.

use crate::bundle::ShapeDomain;
use crate::real::Real;
use serde::{Deserialize, Serialize};

/// An even mesh of the shape domain.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Mesh {
    pub domain: ShapeDomain,
    pub elements: usize,
}

/// Quintic Hermite shape functions on t in [0, 1] and their first derivatives in t, for
/// (f0, f0', f0'', f1, f1', f1'') with derivative dofs scaled by h and h^2.
fn hermite<T: Real>(t: T) -> ([T; 6], [T; 6]) {
    let c = T::c;
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    let t5 = t4 * t;
    let v = [
        T::one() - t3 * c(10.0) + t4 * c(15.0) - t5 * c(6.0),
        t - t3 * c(6.0) + t4 * c(8.0) - t5 * c(3.0),
        (t2 - t3 * c(3.0) + t4 * c(3.0) - t5) * c(0.5),
        t3 * c(10.0) - t4 * c(15.0) + t5 * c(6.0),
        -t3 * c(4.0) + t4 * c(7.0) - t5 * c(3.0),
        (t3 - t4 * c(2.0) + t5) * c(0.5),
    ];
    let d = [
        -t2 * c(30.0) + t3 * c(60.0) - t4 * c(30.0),
        T::one() - t2 * c(18.0) + t3 * c(32.0) - t4 * c(15.0),
        (t * c(2.0) - t2 * c(9.0) + t3 * c(12.0) - t4 * c(5.0)) * c(0.5),
        t2 * c(30.0) - t3 * c(60.0) + t4 * c(30.0),
        -t2 * c(12.0) + t3 * c(28.0) - t4 * c(15.0),
        (t2 * c(3.0) - t3 * c(8.0) + t4 * c(5.0)) * c(0.5),
    ];
    (v, d)
}

/// The nonzero basis functions at one point: scalar dof indices, values and s-derivatives.
#[derive(Clone, Copy, Debug)]
pub struct BasisAt<T> {
    pub dofs: [usize; 6],
    pub value: [T; 6],
    pub deriv: [T; 6],
}

impl Mesh {
    pub fn new(domain: ShapeDomain, elements: usize) -> Mesh {
        Mesh { domain, elements }
    }

    pub fn lower(&self) -> f64 {
        match self.domain {
            ShapeDomain::Circle => 0.0,
            ShapeDomain::Interval { lower, .. } => lower,
        }
    }

    pub fn length(&self) -> f64 {
        match self.domain {
            ShapeDomain::Circle => std::f64::consts::TAU,
            ShapeDomain::Interval { lower, upper } => upper - lower,
        }
    }

    pub fn h(&self) -> f64 {
        self.length() / self.elements as f64
    }

    pub fn periodic(&self) -> bool {
        matches!(self.domain, ShapeDomain::Circle)
    }

    pub fn nodes(&self) -> usize {
        if self.periodic() { self.elements } else { self.elements + 1 }
    }

    /// Number of scalar degrees of freedom.
    pub fn scalar_dofs(&self) -> usize {
        3 * self.nodes()
    }

    /// Reduce s into the domain (periodic wrap; clamp for an interval) keeping derivative parts.
    pub fn reduce<T: Real>(&self, s: T) -> T {
        match self.domain {
            ShapeDomain::Circle => {
                let k = (s.re() / std::f64::consts::TAU).floor();
                s - T::c(k * std::f64::consts::TAU)
            }
            ShapeDomain::Interval { lower, upper } => {
                if s.re() < lower {
                    s - T::c(s.re() - lower)
                } else if s.re() > upper {
                    s - T::c(s.re() - upper)
                } else {
                    s
                }
            }
        }
    }

    /// Basis functions at s.
    pub fn basis<T: Real>(&self, s: T) -> BasisAt<T> {
        let h = self.h();
        let s = self.reduce(s);
        let x = (s.re() - self.lower()) / h;
        let e = (x.floor() as isize).clamp(0, self.elements as isize - 1) as usize;
        let t = (s - T::c(self.lower() + e as f64 * h)) / T::c(h);
        let (v, d) = hermite(t);
        let scale = [1.0, h, h * h, 1.0, h, h * h];
        let dofs = self.element_dofs(e);
        let mut value = v;
        let mut deriv = d;
        for k in 0..6 {
            value[k] *= T::c(scale[k]);
            deriv[k] *= T::c(scale[k] / h);
        }
        BasisAt { dofs, value, deriv }
    }

    /// Value and s-derivative of a Lie-algebra spline with `dim` components at s.
    pub fn eval<T: Real>(&self, w: &[f64], dim: usize, s: T) -> (Vec<T>, Vec<T>) {
        let b = self.basis(s);
        let mut val = vec![T::zero(); dim];
        let mut der = vec![T::zero(); dim];
        for i in 0..6 {
            for k in 0..dim {
                let c = T::c(w[b.dofs[i] * dim + k]);
                val[k] += b.value[i] * c;
                der[k] += b.deriv[i] * c;
            }
        }
        (val, der)
    }

    /// The scalar degrees of freedom of element `e`, in the order of [`BasisAt::dofs`].
    pub fn element_dofs(&self, e: usize) -> [usize; 6] {
        let n0 = e;
        let n1 = if self.periodic() { (e + 1) % self.elements } else { e + 1 };
        [3 * n0, 3 * n0 + 1, 3 * n0 + 2, 3 * n1, 3 * n1 + 1, 3 * n1 + 2]
    }

    /// Quadrature points, weights and their element (p Gauss–Legendre points per element).
    pub fn quadrature_points(&self, p: usize) -> Vec<(f64, f64, usize)> {
        let (x, wt) = gauss_legendre(p);
        let h = self.h();
        let mut out = Vec::with_capacity(self.elements * p);
        for e in 0..self.elements {
            let a = self.lower() + e as f64 * h;
            for i in 0..p {
                out.push((a + 0.5 * h * (x[i] + 1.0), 0.5 * h * wt[i], e));
            }
        }
        out
    }

    /// Node positions.
    pub fn node_positions(&self) -> Vec<f64> {
        (0..self.nodes()).map(|i| self.lower() + i as f64 * self.h()).collect()
    }
}

/// Gauss–Legendre points and weights on [-1, 1] (Newton iteration on P_p).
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
