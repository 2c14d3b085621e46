//! Shape spaces as products of circle and interval factors, and their tensor-product meshes: one
//! even 1-D [`Mesh`] per factor, the basis functions the products of one 1-D function per factor
//! (numbering in the module doc of [`crate::fem`]).

use super::hermite::{LOCAL, PER_NODE};
use super::{Basis, LocalBasis, Mesh, QuadraturePoint};
use crate::bundle::ShapeDomain;
use crate::error::{Error, Result};
use crate::real::Real;
use serde::{Deserialize, Serialize};

/// Largest shape-space dimension.
pub const MAX_SHAPE_DIM: usize = 3;

/// A shape space S = S_0 × … × S_{d−1}, d ∈ 1..=3: circles (periodic, [0, 2π)) and intervals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<ShapeDomain>", into = "Vec<ShapeDomain>")]
pub struct ShapeSpace {
    factors: Vec<ShapeDomain>,
}

impl TryFrom<Vec<ShapeDomain>> for ShapeSpace {
    type Error = Error;

    fn try_from(factors: Vec<ShapeDomain>) -> Result<ShapeSpace> {
        ShapeSpace::new(factors)
    }
}

impl From<ShapeSpace> for Vec<ShapeDomain> {
    fn from(space: ShapeSpace) -> Vec<ShapeDomain> {
        space.factors
    }
}

fn check_domain(r: usize, domain: &ShapeDomain) -> Result<()> {
    match *domain {
        ShapeDomain::Interval { lower, upper } if !(lower.is_finite() && upper.is_finite() && lower < upper) => {
            Err(Error::Input(format!("shape factor {r}: interval [{lower}, {upper}] must be finite with lower < upper")))
        }
        _ => Ok(()),
    }
}

impl ShapeSpace {
    /// The product of `factors` (1 to [`MAX_SHAPE_DIM`], intervals finite with lower < upper).
    pub fn new(factors: Vec<ShapeDomain>) -> Result<ShapeSpace> {
        if factors.is_empty() || factors.len() > MAX_SHAPE_DIM {
            return Err(Error::Unsupported(format!("a shape space of dimension {} (1 to {MAX_SHAPE_DIM})", factors.len())));
        }
        for (r, f) in factors.iter().enumerate() {
            check_domain(r, f)?;
        }
        Ok(ShapeSpace { factors })
    }

    /// d.
    pub fn dim(&self) -> usize {
        self.factors.len()
    }

    /// The factors, coordinate 0 first.
    pub fn factors(&self) -> &[ShapeDomain] {
        &self.factors
    }

    /// Every coordinate into its factor (circles wrap, intervals clamp), keeping derivative parts.
    pub fn reduce<T: Real>(&self, s: &[T]) -> Vec<T> {
        self.factors.iter().zip(s).map(|(f, x)| Mesh::new(*f, 1).reduce(*x)).collect()
    }
}

/// A tensor-product mesh: `elements[r]` even elements on factor r.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Mesh>", into = "Vec<Mesh>")]
pub struct TensorMesh {
    factors: Vec<Mesh>,
}

impl TryFrom<Vec<Mesh>> for TensorMesh {
    type Error = Error;

    fn try_from(factors: Vec<Mesh>) -> Result<TensorMesh> {
        TensorMesh::from_factors(factors)
    }
}

impl From<TensorMesh> for Vec<Mesh> {
    fn from(mesh: TensorMesh) -> Vec<Mesh> {
        mesh.factors
    }
}

/// The digits of `x` in the mixed radix `radix` (digit 0 least significant).
fn digits(mut x: usize, radix: impl Iterator<Item = usize>) -> [usize; MAX_SHAPE_DIM] {
    let mut out = [0; MAX_SHAPE_DIM];
    for (r, base) in radix.enumerate() {
        out[r] = x % base;
        x /= base;
    }
    out
}

impl TensorMesh {
    /// `elements[r]` (≥ 1) elements on factor r of `space`.
    pub fn new(space: &ShapeSpace, elements: &[usize]) -> Result<TensorMesh> {
        if elements.len() != space.dim() {
            return Err(Error::Input(format!("{} element counts for a shape space of dimension {}", elements.len(), space.dim())));
        }
        TensorMesh::from_factors(space.factors.iter().zip(elements).map(|(f, m)| Mesh::new(*f, *m)).collect())
    }

    /// The product of 1-D meshes (1 to [`MAX_SHAPE_DIM`], each with ≥ 1 element).
    pub fn from_factors(factors: Vec<Mesh>) -> Result<TensorMesh> {
        ShapeSpace::new(factors.iter().map(|f| f.domain).collect())?;
        if let Some(r) = factors.iter().position(|f| f.elements == 0) {
            return Err(Error::Input(format!("shape factor {r}: a mesh needs at least one element")));
        }
        Ok(TensorMesh { factors })
    }

    /// The 1-D mesh of each factor, coordinate 0 first.
    pub fn factors(&self) -> &[Mesh] {
        &self.factors
    }

    /// The shape space it meshes.
    pub fn space(&self) -> ShapeSpace {
        ShapeSpace { factors: self.factors.iter().map(|f| f.domain).collect() }
    }

    /// Number of nodes (the product of the factors').
    pub fn nodes(&self) -> usize {
        self.factors.iter().map(|f| f.nodes()).product()
    }

    /// Scalar dofs per node, 3^d.
    pub fn per_node(&self) -> usize {
        PER_NODE.pow(self.factors.len() as u32)
    }

    /// Node n's position in each factor's node numbering.
    pub fn node_index(&self, n: usize) -> [usize; MAX_SHAPE_DIM] {
        digits(n, self.factors.iter().map(|f| f.nodes()))
    }

    /// Element e's position in each factor's element numbering.
    pub fn element_index(&self, e: usize) -> [usize; MAX_SHAPE_DIM] {
        digits(e, self.factors.iter().map(|f| f.elements))
    }

    /// Shape coordinates of node n.
    pub fn node_position(&self, n: usize) -> Vec<f64> {
        let i = self.node_index(n);
        self.factors.iter().enumerate().map(|(r, f)| f.lower() + i[r] as f64 * f.h()).collect()
    }

    /// The scalar dof ∂^order f at node n (order_r ∈ 0..=2).
    pub fn dof(&self, n: usize, order: &[usize]) -> usize {
        let a: usize = order.iter().rev().fold(0, |acc, a| acc * PER_NODE + a);
        self.per_node() * n + a
    }

    /// The coefficients on `fine` of the spline `w` (`dim` components per scalar dof) on this
    /// mesh: its ∂^a values at the fine nodes. Exact where `fine` subdivides each factor of this
    /// mesh (piecewise C² quintics on a mesh are piecewise C² quintics on any subdivision, and
    /// those are fixed by their nodal ∂^a); an interpolation otherwise.
    pub fn prolong(&self, w: &[f64], dim: usize, fine: &TensorMesh) -> Result<Vec<f64>> {
        if fine.space() != self.space() || w.len() != self.scalar_dofs() * dim {
            return Err(Error::Input("prolongation: another shape space, or coefficients of another mesh".into()));
        }
        let d = self.factors.len();
        let per_node = fine.per_node();
        let mut out = vec![0.0; fine.scalar_dofs() * dim];
        for n in 0..fine.nodes() {
            let s = fine.node_position(n);
            for a in 0..per_node {
                let order = digits(a, std::iter::repeat_n(PER_NODE, d));
                let (dofs, values) = self.partial_at(&s, &order[..d]);
                let target = &mut out[(per_node * n + a) * dim..(per_node * n + a + 1) * dim];
                for (dof, v) in dofs.iter().zip(&values) {
                    for (t, c) in target.iter_mut().zip(&w[dof * dim..(dof + 1) * dim]) {
                        *t += v * c;
                    }
                }
            }
        }
        Ok(out)
    }

    /// Global dofs of the local functions from each factor's 1-D dofs (3 · node + order).
    fn combine(&self, factor_dofs: &[[usize; LOCAL]], out: &mut Vec<usize>) {
        let d = self.factors.len();
        let per_node = self.per_node();
        out.clear();
        for l in 0..LOCAL.pow(d as u32) {
            let (mut rest, mut node, mut order, mut node_stride, mut order_stride) = (l, 0, 0, 1, 1);
            for r in 0..d {
                let fd = factor_dofs[r][rest % LOCAL];
                rest /= LOCAL;
                node += fd / PER_NODE * node_stride;
                order += fd % PER_NODE * order_stride;
                node_stride *= self.factors[r].nodes();
                order_stride *= PER_NODE;
            }
            out.push(per_node * node + order);
        }
    }

    /// Tensor products of one 1-D local function per factor: out[l] = Π_r f[r][l_r].
    fn products<T: Real>(f: &[&[T; LOCAL]], out: &mut Vec<T>) {
        let d = f.len();
        for l in 0..LOCAL.pow(d as u32) {
            let mut rest = l;
            let mut x = f[0][rest % LOCAL];
            for fr in &f[1..] {
                rest /= LOCAL;
                x *= fr[rest % LOCAL];
            }
            out.push(x);
        }
    }

    fn element_of<T: Real>(&self, s: &[T]) -> usize {
        let (mut e, mut stride) = (0, 1);
        for (f, x) in self.factors.iter().zip(s) {
            e += f.element_of(*x) * stride;
            stride *= f.elements;
        }
        e
    }
}

impl Basis for TensorMesh {
    fn shape_dim(&self) -> usize {
        self.factors.len()
    }

    fn elements(&self) -> usize {
        self.factors.iter().map(|f| f.elements).product()
    }

    fn scalar_dofs(&self) -> usize {
        self.per_node() * self.nodes()
    }

    fn local_dofs(&self) -> usize {
        LOCAL.pow(self.factors.len() as u32)
    }

    fn element_dofs_into(&self, e: usize, out: &mut Vec<usize>) {
        let i = self.element_index(e);
        let fd: Vec<[usize; LOCAL]> = self.factors.iter().enumerate().map(|(r, f)| f.element_dofs(i[r])).collect();
        self.combine(&fd, out);
    }

    fn basis_at<T: Real>(&self, s: &[T]) -> LocalBasis<T> {
        let d = self.factors.len();
        let b: Vec<_> = self.factors.iter().zip(s).map(|(f, x)| f.basis(*x)).collect();
        let fd: Vec<[usize; LOCAL]> = b.iter().map(|b| b.dofs).collect();
        let mut dofs = Vec::with_capacity(self.local_dofs());
        self.combine(&fd, &mut dofs);
        let mut value = Vec::with_capacity(dofs.len());
        Self::products(&b.iter().map(|b| &b.value).collect::<Vec<_>>(), &mut value);
        let mut deriv = Vec::with_capacity(d * dofs.len());
        for q in 0..d {
            let f: Vec<_> = b.iter().enumerate().map(|(r, b)| if r == q { &b.deriv } else { &b.value }).collect();
            Self::products(&f, &mut deriv);
        }
        LocalBasis { element: self.element_of(s), dofs, value, deriv }
    }

    fn partial_at<T: Real>(&self, s: &[T], order: &[usize]) -> (Vec<usize>, Vec<T>) {
        let b: Vec<_> = self.factors.iter().enumerate().map(|(r, f)| f.basis_derivative(s[r], order[r])).collect();
        let fd: Vec<[usize; LOCAL]> = b.iter().map(|b| b.0).collect();
        let mut dofs = Vec::with_capacity(self.local_dofs());
        self.combine(&fd, &mut dofs);
        let mut value = Vec::with_capacity(dofs.len());
        Self::products(&b.iter().map(|b| &b.1).collect::<Vec<_>>(), &mut value);
        (dofs, value)
    }

    /// The local functions' values only: the factors' six values each, their products formed
    /// one local function at a time (no derivative products, no per-call buffers but the dofs).
    fn value_at<T: Real>(&self, w: &[f64], dim: usize, s: &[T]) -> Vec<T> {
        let d = self.factors.len();
        let fb: Vec<([usize; LOCAL], [T; LOCAL])> = self.factors.iter().zip(s).map(|(f, x)| f.values(*x)).collect();
        let fd: Vec<[usize; LOCAL]> = fb.iter().map(|b| b.0).collect();
        let mut dofs = Vec::with_capacity(self.local_dofs());
        self.combine(&fd, &mut dofs);
        let mut val = vec![T::zero(); dim];
        for (l, dof) in dofs.iter().enumerate() {
            let mut rest = l;
            let mut x = fb[0].1[rest % LOCAL];
            for b in &fb[1..d] {
                rest /= LOCAL;
                x *= b.1[rest % LOCAL];
            }
            for (k, v) in val.iter_mut().enumerate() {
                *v += x.mulc(w[dof * dim + k]);
            }
        }
        val
    }

    fn quadrature(&self, p: usize) -> Vec<QuadraturePoint> {
        let d = self.factors.len();
        // Per factor: p points per element, in element order.
        let rules: Vec<Vec<(f64, f64, usize)>> = self.factors.iter().map(|f| f.quadrature_points(p)).collect();
        let per_element = p.pow(d as u32);
        let mut out = Vec::with_capacity(self.elements() * per_element);
        for e in 0..self.elements() {
            let ei = self.element_index(e);
            for k in 0..per_element {
                let ki = digits(k, std::iter::repeat_n(p, d));
                let at = |r: usize| rules[r][ei[r] * p + ki[r]];
                let mut weight = at(0).1;
                for r in 1..d {
                    weight *= at(r).1;
                }
                out.push(QuadraturePoint { s: (0..d).map(|r| at(r).0).collect(), weight, element: e });
            }
        }
        out
    }
}
