//! Finite elements on shape spaces of dimension d = 1..3: products of circle (periodic) and interval
//! (clamped) factors, meshed evenly per factor with C² quintic Hermite elements, and tensor
//! Gauss–Legendre quadrature.
//!
//! Conventions (shared by every [`Basis`]):
//! - A node carries 3^d scalar degrees of freedom ∂^a f, a ∈ {0, 1, 2}^d (value, first and second
//!   derivative in each coordinate and their products); node n's dof of order a is
//!   3^d · n + Σ_r a_r 3^r. Nodes and elements are numbered with coordinate 0 fastest.
//! - Element e has 6^d local basis functions, the products of one 1-D local function per factor;
//!   local index Σ_r l_r 6^r, with l_r = 3 c_r + a_r (corner c_r ∈ {0, 1}, order a_r).
//! - A Lie-algebra-valued spline has `dim` coefficients per scalar dof, index `dof · dim + k`.
//!
//! For d = 1 these are exactly [`Mesh`]'s numbers: node i's dofs 3i, 3i + 1, 3i + 2.

mod hermite;
mod mesh;
mod quadrature;
mod tensor;

pub use mesh::{BasisAt, Mesh};
pub use quadrature::{gauss_legendre, tensor_gauss_legendre};
pub use tensor::{MAX_SHAPE_DIM, ShapeSpace, TensorMesh};

use crate::real::Real;

/// Scalar basis functions nonzero at one shape point.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalBasis<T> {
    /// The element holding the point.
    pub element: usize,
    /// Scalar dof of each local function (the element's dofs, in local order).
    pub dofs: Vec<usize>,
    /// Values of the local functions.
    pub value: Vec<T>,
    /// First partials, direction-major: ∂_r of local function i at `deriv[r * dofs.len() + i]`.
    pub deriv: Vec<T>,
}

impl<T> LocalBasis<T> {
    /// Number of local functions.
    pub fn len(&self) -> usize {
        self.dofs.len()
    }

    /// Always false (an element has 6^d ≥ 6 local functions).
    pub fn is_empty(&self) -> bool {
        self.dofs.is_empty()
    }

    /// ∂_r of the local functions.
    pub fn partial(&self, r: usize) -> &[T] {
        &self.deriv[r * self.len()..(r + 1) * self.len()]
    }
}

/// One point of a quadrature rule over the shape space.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadraturePoint {
    /// Shape coordinates (d of them).
    pub s: Vec<f64>,
    /// Quadrature weight (the element's volume share; Σ = volume of the shape space).
    pub weight: f64,
    /// The element holding the point.
    pub element: usize,
}

/// A finite-element basis of scalar functions on a d-dimensional shape space, with local support
/// on elements: what the transcription assembles over and what a section is evaluated with.
pub trait Basis {
    /// d, the number of shape coordinates.
    fn shape_dim(&self) -> usize;
    /// Number of elements.
    fn elements(&self) -> usize;
    /// Number of scalar degrees of freedom.
    fn scalar_dofs(&self) -> usize;
    /// Local functions per element (6^d).
    fn local_dofs(&self) -> usize;
    /// The scalar dofs of element `e` in local order (replacing `out`'s contents).
    fn element_dofs_into(&self, e: usize, out: &mut Vec<usize>);
    /// Values and first partials of the local functions at `s` (d coordinates; circle factors
    /// wrap, interval factors clamp to the ends keeping derivative parts).
    fn basis_at<T: Real>(&self, s: &[T]) -> LocalBasis<T>;
    /// The mixed partial ∂^order (order_r ≤ 2 per coordinate; beyond, zero) of the local functions
    /// at `s`, and their dofs.
    fn partial_at<T: Real>(&self, s: &[T], order: &[usize]) -> (Vec<usize>, Vec<T>);
    /// Tensor Gauss–Legendre quadrature with p points per coordinate and element, in element order.
    fn quadrature(&self, p: usize) -> Vec<QuadraturePoint>;

    /// Value (dim) and first partials (d × dim, direction-major) of a spline with `dim` components.
    fn eval_at<T: Real>(&self, w: &[f64], dim: usize, s: &[T]) -> (Vec<T>, Vec<T>) {
        let b = self.basis_at(s);
        let (l, d) = (b.len(), self.shape_dim());
        let mut val = vec![T::zero(); dim];
        let mut der = vec![T::zero(); d * dim];
        for i in 0..l {
            for k in 0..dim {
                let c = T::c(w[b.dofs[i] * dim + k]);
                val[k] += b.value[i] * c;
                for r in 0..d {
                    der[r * dim + k] += b.deriv[r * l + i] * c;
                }
            }
        }
        (val, der)
    }

    /// Value (dim) of a spline with `dim` components at `s` (no derivatives).
    fn value_at<T: Real>(&self, w: &[f64], dim: usize, s: &[T]) -> Vec<T> {
        self.eval_partial(w, dim, s, &vec![0; self.shape_dim()])
    }

    /// ∂^order of a spline with `dim` components at `s`.
    fn eval_partial<T: Real>(&self, w: &[f64], dim: usize, s: &[T], order: &[usize]) -> Vec<T> {
        let (dofs, f) = self.partial_at(s, order);
        let mut out = vec![T::zero(); dim];
        for (dof, fi) in dofs.iter().zip(&f) {
            for k in 0..dim {
                out[k] += *fi * T::c(w[dof * dim + k]);
            }
        }
        out
    }
}

impl Basis for Mesh {
    fn shape_dim(&self) -> usize {
        1
    }

    fn elements(&self) -> usize {
        self.elements
    }

    fn scalar_dofs(&self) -> usize {
        Mesh::scalar_dofs(self)
    }

    fn local_dofs(&self) -> usize {
        hermite::LOCAL
    }

    fn element_dofs_into(&self, e: usize, out: &mut Vec<usize>) {
        out.clear();
        out.extend_from_slice(&self.element_dofs(e));
    }

    fn basis_at<T: Real>(&self, s: &[T]) -> LocalBasis<T> {
        let b = self.basis(s[0]);
        let element = self.element_of(s[0]);
        LocalBasis { element, dofs: b.dofs.to_vec(), value: b.value.to_vec(), deriv: b.deriv.to_vec() }
    }

    fn partial_at<T: Real>(&self, s: &[T], order: &[usize]) -> (Vec<usize>, Vec<T>) {
        let (dofs, f) = self.basis_derivative(s[0], order[0]);
        (dofs.to_vec(), f.to_vec())
    }

    fn value_at<T: Real>(&self, w: &[f64], dim: usize, s: &[T]) -> Vec<T> {
        self.value(w, dim, s[0])
    }

    fn quadrature(&self, p: usize) -> Vec<QuadraturePoint> {
        self.quadrature_points(p).into_iter().map(|(s, weight, element)| QuadraturePoint { s: vec![s], weight, element }).collect()
    }
}
