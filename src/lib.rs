//! geoflat: automatic identification of geometric flat outputs (Welde & Kumar) from a URDF.
//!
//! Pipeline, one module each: [`model`] (multibody tree; Model beside a Data workspace;
//! kinematics, CRBA, RNEA, the configuration manifold) -> [`bundle`] (symmetry, shape space,
//! reference trivialization, actuation) -> [`geometry`] (metric blocks, locked inertia,
//! connection, underactuation distribution) -> [`fem`] (Hermite elements and their tensor products
//! over shape spaces, quadrature) -> [`transcription`] (C and J over the mesh, sparse assembly) ->
//! [`qp`] (the sparse lexicographic step) -> [`section`] (re-linearization, candidates, gauge,
//! verdict, error estimate) -> [`map`] (the flat-output map and its evaluation) -> [`lift`]
//! (flat-output trajectory -> motion and feed-forward inputs, on Taylor jets [`jet`]), with
//! [`lie`] (the symmetry groups), [`pose`] (world poses and twists of group elements and
//! coordinates), [`simulate`] (RK4 on the equations of motion) to check a lift and [`spline`] (C⁴
//! fits of timed poses). [`io`] holds the text formats around it (URDF, the lift's JSON plans,
//! the line protocols). The command line (`cli/`), the ROS 2 node ([`ros`]) and bags ([`bag`],
//! [`replay`]) are thin shells; their errors are [`error::ShellError`], the core's [`Error`].

// `!(x > y)` is how the numerical code says "not greater, or NaN"; index loops over several
// parallel arrays (jets, derivatives, angles) read better than zipped iterators.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod bag;
#[warn(missing_docs)]
pub mod bundle;
#[warn(missing_docs)]
pub mod error;
#[warn(missing_docs)]
pub mod fem;
#[warn(missing_docs)]
pub mod geometry;
pub mod io;
#[warn(missing_docs)]
pub mod jet;
#[warn(missing_docs)]
pub mod lie;
#[warn(missing_docs)]
pub mod lift;
#[warn(missing_docs)]
pub mod map;
#[warn(missing_docs)]
pub mod model;
pub mod plot;
#[warn(missing_docs)]
pub mod pose;
pub mod problem;
#[warn(missing_docs)]
pub mod qp;
#[warn(missing_docs)]
pub mod real;
pub mod replay;
pub mod ros;
#[warn(missing_docs)]
pub mod section;
#[warn(missing_docs)]
pub mod simulate;
#[warn(missing_docs)]
pub mod spline;
pub mod stream;
#[warn(missing_docs)]
pub mod transcription;

pub use error::{Error, Result};
