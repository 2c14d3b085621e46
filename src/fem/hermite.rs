//! The C² quintic Hermite reference element on t ∈ [0, 1]: six shape functions, for the nodal data
//! (f0, f0′, f0″, f1, f1′, f1″) with the derivative data in units of the element (scaled by h and
//! h² on a mesh of element length h), and their first and second derivatives in t.

use crate::real::Real;

/// Local shape functions per element of one coordinate (two nodes × value, first and second derivative).
pub const LOCAL: usize = 6;
/// Degrees of freedom per node of one coordinate: value, first and second derivative.
pub const PER_NODE: usize = 3;

/// Shape functions and their first derivatives in t.
pub fn hermite<T: Real>(t: T) -> ([T; LOCAL], [T; LOCAL]) {
    let c = T::c;
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    let t5 = t4 * t;
    let v = values_of_powers(t, t2, t3, t4, t5);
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

/// The shape functions' values at t (what [`hermite`] returns first, without the derivatives).
pub fn hermite_values<T: Real>(t: T) -> [T; LOCAL] {
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    values_of_powers(t, t2, t3, t4, t4 * t)
}

fn values_of_powers<T: Real>(t: T, t2: T, t3: T, t4: T, t5: T) -> [T; LOCAL] {
    let c = T::c;
    [
        T::one() - t3 * c(10.0) + t4 * c(15.0) - t5 * c(6.0),
        t - t3 * c(6.0) + t4 * c(8.0) - t5 * c(3.0),
        (t2 - t3 * c(3.0) + t4 * c(3.0) - t5) * c(0.5),
        t3 * c(10.0) - t4 * c(15.0) + t5 * c(6.0),
        -t3 * c(4.0) + t4 * c(7.0) - t5 * c(3.0),
        (t3 - t4 * c(2.0) + t5) * c(0.5),
    ]
}

/// Second derivatives of the shape functions in t.
pub fn hermite_second<T: Real>(t: T) -> [T; LOCAL] {
    let c = T::c;
    let t2 = t * t;
    let t3 = t2 * t;
    [
        -t * c(60.0) + t2 * c(180.0) - t3 * c(120.0),
        -t * c(36.0) + t2 * c(96.0) - t3 * c(60.0),
        (c(2.0) - t * c(18.0) + t2 * c(36.0) - t3 * c(20.0)) * c(0.5),
        t * c(60.0) - t2 * c(180.0) + t3 * c(120.0),
        -t * c(24.0) + t2 * c(84.0) - t3 * c(60.0),
        (t * c(6.0) - t2 * c(24.0) + t3 * c(20.0)) * c(0.5),
    ]
}
