//! The mesh of one shape coordinate: C² quintic Hermite elements on S¹ (periodic) or on an
//! interval (clamped). Node i carries the scalar degrees of freedom 3i, 3i + 1, 3i + 2 (value, first
//! and second derivative in s); element e has the nodes e and e + 1 (mod the node count on S¹).

use super::hermite::{LOCAL, PER_NODE, hermite, hermite_second, hermite_values};
use super::quadrature::gauss_legendre;
use crate::bundle::ShapeDomain;
use crate::real::Real;
use serde::{Deserialize, Serialize};

/// An even mesh of the shape domain.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Mesh {
    /// The shape domain (a circle or an interval of one coordinate).
    pub domain: ShapeDomain,
    /// Number of equal elements.
    pub elements: usize,
}

/// The nonzero basis functions at one point: scalar dof indices, values and s-derivatives.
#[derive(Clone, Copy, Debug)]
pub struct BasisAt<T> {
    /// Scalar degree-of-freedom indices of the nonzero functions.
    pub dofs: [usize; LOCAL],
    /// Their values at the point.
    pub value: [T; LOCAL],
    /// Their derivatives in s at the point.
    pub deriv: [T; LOCAL],
}

impl Mesh {
    /// `elements` equal elements over `domain`.
    pub fn new(domain: ShapeDomain, elements: usize) -> Mesh {
        Mesh { domain, elements }
    }

    /// The domain's lower end (0 on a circle).
    pub fn lower(&self) -> f64 {
        match self.domain {
            ShapeDomain::Circle => 0.0,
            ShapeDomain::Interval { lower, .. } => lower,
        }
    }

    /// The domain's length (2π on a circle).
    pub fn length(&self) -> f64 {
        match self.domain {
            ShapeDomain::Circle => std::f64::consts::TAU,
            ShapeDomain::Interval { lower, upper } => upper - lower,
        }
    }

    /// The element length.
    pub fn h(&self) -> f64 {
        self.length() / self.elements as f64
    }

    /// Whether the domain is a circle (the last node is the first).
    pub fn periodic(&self) -> bool {
        matches!(self.domain, ShapeDomain::Circle)
    }

    /// Number of distinct nodes (elements on a circle, elements + 1 on an interval).
    pub fn nodes(&self) -> usize {
        if self.periodic() { self.elements } else { self.elements + 1 }
    }

    /// Number of scalar degrees of freedom.
    pub fn scalar_dofs(&self) -> usize {
        PER_NODE * self.nodes()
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

    /// The element holding s (the last one at the upper end) and s in its coordinate t ∈ [0, 1].
    fn locate<T: Real>(&self, s: T) -> (usize, T) {
        let h = self.h();
        let s = self.reduce(s);
        let x = (s.re() - self.lower()) / h;
        let e = (x.floor() as isize).clamp(0, self.elements as isize - 1) as usize;
        (e, (s - T::c(self.lower() + e as f64 * h)) / T::c(h))
    }

    /// The element holding s (circle: wrapped; interval: clamped, the last one at the upper end).
    pub fn element_of<T: Real>(&self, s: T) -> usize {
        self.locate(s).0
    }

    /// Basis functions at s.
    pub fn basis<T: Real>(&self, s: T) -> BasisAt<T> {
        let h = self.h();
        let (e, t) = self.locate(s);
        let (v, d) = hermite(t);
        let scale = [1.0, h, h * h, 1.0, h, h * h];
        let dofs = self.element_dofs(e);
        let mut value = v;
        let mut deriv = d;
        for k in 0..LOCAL {
            value[k] *= T::c(scale[k]);
            deriv[k] *= T::c(scale[k] / h);
        }
        BasisAt { dofs, value, deriv }
    }

    /// The `order`-th s-derivative (0, 1 or 2; 0 beyond) of the basis functions at s, and their dofs.
    pub fn basis_derivative<T: Real>(&self, s: T, order: usize) -> ([usize; LOCAL], [T; LOCAL]) {
        let h = self.h();
        let (e, t) = self.locate(s);
        let (v, d) = hermite(t);
        let mut out = match order {
            0 => v,
            1 => d,
            2 => hermite_second(t),
            _ => [T::zero(); LOCAL],
        };
        let scale = [1.0, h, h * h, 1.0, h, h * h];
        for k in 0..LOCAL {
            out[k] *= T::c(scale[k] / h.powi(order as i32));
        }
        (self.element_dofs(e), out)
    }

    /// The local functions' values at s (no derivatives) and their dofs.
    pub fn values<T: Real>(&self, s: T) -> ([usize; LOCAL], [T; LOCAL]) {
        let h = self.h();
        let (e, t) = self.locate(s);
        let mut v = hermite_values(t);
        let scale = [1.0, h, h * h, 1.0, h, h * h];
        for k in 0..LOCAL {
            v[k] = v[k].mulc(scale[k]);
        }
        (self.element_dofs(e), v)
    }

    /// Value of a Lie-algebra spline with `dim` components at s.
    pub fn value<T: Real>(&self, w: &[f64], dim: usize, s: T) -> Vec<T> {
        let (dofs, f) = self.values(s);
        let mut val = vec![T::zero(); dim];
        for (dof, fi) in dofs.iter().zip(&f) {
            for (k, v) in val.iter_mut().enumerate() {
                *v += fi.mulc(w[dof * dim + k]);
            }
        }
        val
    }

    /// Value and s-derivative of a Lie-algebra spline with `dim` components at s.
    pub fn eval<T: Real>(&self, w: &[f64], dim: usize, s: T) -> (Vec<T>, Vec<T>) {
        let b = self.basis(s);
        let mut val = vec![T::zero(); dim];
        let mut der = vec![T::zero(); dim];
        for i in 0..LOCAL {
            for k in 0..dim {
                let c = T::c(w[b.dofs[i] * dim + k]);
                val[k] += b.value[i] * c;
                der[k] += b.deriv[i] * c;
            }
        }
        (val, der)
    }

    /// The scalar degrees of freedom of element `e`, in the order of [`BasisAt::dofs`].
    pub fn element_dofs(&self, e: usize) -> [usize; LOCAL] {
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
