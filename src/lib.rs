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
// Every public item of the core is documented; the shells (bags, io, plot, problem file, replay,
// ROS, live streams) are not yet.
#![warn(missing_docs)]

#[allow(missing_docs)]
pub mod bag;
pub mod bundle;
pub mod error;
pub mod fem;
pub mod geometry;
#[allow(missing_docs)]
pub mod io;
pub mod jet;
pub mod lie;
pub mod lift;
pub mod map;
pub mod model;
#[allow(missing_docs)]
pub mod plot;
pub mod pose;
#[allow(missing_docs)]
pub mod problem;
pub mod qp;
pub mod real;
#[allow(missing_docs)]
pub mod replay;
#[allow(missing_docs)]
pub mod ros;
pub mod section;
pub mod simulate;
pub mod spline;
#[allow(missing_docs)]
pub mod stream;
pub mod transcription;

pub use error::{Error, Result};
