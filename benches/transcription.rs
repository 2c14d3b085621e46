//! Bench binary (`cargo bench --bench transcription`): the transcription kernel alone, on the planar
//! aerial manipulator (momentum cost, reference base_link, winding −1: the solver's answer) at a
//! Gauss–Newton linearization point two steps from the initial map: `models` and `step` per call.
//! Cases: `nd1` (ShapeTranscription at d = 1; the 1-D Transcription it replaced, measured before
//! its removal, took 398 k, 1.59 M and 6.35 M instructions per `models` call at m = 8, 32, 128) and `nd2` (ShapeTranscription at d = 2: the problem on S × [0, 1], m × 4 elements, the second factor
//! trivial), and `se3` (ShapeTranscription with SE(3) on T² = m × m periodic elements, the
//! synthetic spatial geometry of tests/common/embedded.rs, a winding about body z along the first
//! circle: issue 10's size, 3,450 unknowns at m = 8). Without arguments every case at m = 8, 32,
//! 128 (d = 2: m = 8, 32; se3: m = 8, 16); with `-- CASE M REPS` one case and mesh, REPS calls of
//! each (for `valgrind --tool=callgrind`). Wall and thread CPU time are printed.
//!
//! se3 figures (2 cores shared, load average 7–10 while measured, so wall times are ~2× and CPU
//! times somewhat inflated): m = 8: 3,450 unknowns, 838,635 stored entries, supernodal factor
//! 3.08 M entries, 9.5e8 multiply–adds; CPU time per call models 50–57 ms, step 92–140 ms; setup
//! (pattern, order, symbolic analysis) 280–370 ms wall. m = 16: 13,818 unknowns, 3.36 M stored
//! entries, factor 18.1 M entries, 1.0e10 multiply–adds; models 237 ms, step 1,142 ms CPU; setup
//! 861 ms wall (load 4–7).
use geoflat::bundle::{Bundle, ShapeDomain};
use geoflat::fem::{Basis, Mesh, ShapeSpace, TensorMesh};
use geoflat::map::build_bundle;
use geoflat::problem::Problem;
use geoflat::transcription::nd::{ShapeQuadPoint, ShapeTranscription};
use geoflat::transcription::{Algebra, Models, omega0};
use std::time::Instant;

const P: usize = 6;
const TAU: f64 = 1e-7;
const WINDING: i32 = -1;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[allow(dead_code)]
#[path = "../tests/common/embedded.rs"]
mod embedded;

fn quads_nd(b: &Bundle, mesh: &impl Basis, reference: usize) -> Vec<ShapeQuadPoint> {
    embedded::quads_embedded(b, mesh, P, reference)
}

/// CPU time of the calling thread (s): less inflated than wall time on a loaded machine.
fn cpu_seconds() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: a valid timespec to fill.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Times `reps` calls of `models` and of `step` (µs per call, median of 5 rounds) at the point
/// two Gauss–Newton steps from w = 0.
fn time(
    label: &str,
    coefficients: usize,
    reps: usize,
    models: impl Fn(&[f64]) -> Models,
    step: impl Fn(&Models) -> Vec<f64>,
    apply: impl Fn(&mut [f64], &[f64]) -> f64,
) {
    let mut w = vec![0.0; coefficients];
    for _ in 0..2 {
        let delta = step(&models(&w));
        apply(&mut w, &delta);
    }
    let m = models(&w);
    let (mut tm, mut ts, mut cm, mut cs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut check = 0.0;
    for _ in 0..5 {
        let (t, c) = (Instant::now(), cpu_seconds());
        for _ in 0..reps {
            check += models(&w).e[0];
        }
        tm.push(t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        cm.push((cpu_seconds() - c) * 1e6 / reps as f64);
        let (t, c) = (Instant::now(), cpu_seconds());
        for _ in 0..reps {
            check += step(&m)[0];
        }
        ts.push(t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        cs.push((cpu_seconds() - c) * 1e6 / reps as f64);
    }
    let n = m.e.len();
    println!(
        "{label:<24} {n:>5} unknowns: models {:8.1} µs, step {:8.1} µs; thread CPU time models {:8.1} µs, step {:8.1} µs  (checksum {check:.3e})",
        median(tm),
        median(ts),
        median(cm),
        median(cs)
    );
}

fn run(b: &Bundle, case: &str, m: usize, reps: usize) {
    let reference = b.model.link_index("base_link").unwrap();
    let dim = b.group.dim();
    let o0 = omega0(&b.group, WINDING, &geoflat::section::PLANAR_AXIS);
    match case {
        "nd1" => {
            let mesh = Mesh::new(b.space.factors()[0], m);
            let quads = quads_nd(b, &mesh, reference);
            let tr = ShapeTranscription::new(b.group, &mesh, &quads, TAU).unwrap();
            let o = std::slice::from_ref(&o0);
            time(&format!("nd d=1 m={m}"), tr.coefficients(), reps, |w| tr.models(w, o), |x| tr.step(x).unwrap().delta, |w, x| tr.apply(w, x));
        }
        "nd2" => {
            let space = ShapeSpace::new(vec![b.space.factors()[0], ShapeDomain::Interval { lower: 0.0, upper: 1.0 }]).unwrap();
            let mesh = TensorMesh::new(&space, &[m, 4]).unwrap();
            let quads = quads_nd(b, &mesh, reference);
            let tr = ShapeTranscription::new(b.group, &mesh, &quads, TAU).unwrap();
            let o = [o0.clone(), vec![0.0; dim]];
            time(&format!("nd d=2 m={m}x4"), tr.coefficients(), reps, |w| tr.models(w, &o), |x| tr.step(x).unwrap().delta, |w, x| tr.apply(w, x));
        }
        "se3" => {
            // SE(3) over T² (m × m periodic elements), synthetic spatial geometry, a winding
            // about body z along the first circle (issue 10's target size at m = 8: 3,456 unknowns).
            let space = ShapeSpace::new(vec![ShapeDomain::Circle, ShapeDomain::Circle]).unwrap();
            let mesh = TensorMesh::new(&space, &[m, m]).unwrap();
            let quads = embedded::synthetic_se3(&mesh, P);
            let t = Instant::now();
            let tr = ShapeTranscription::new(Algebra::Se3, &mesh, &quads, TAU).unwrap();
            let setup = t.elapsed().as_secs_f64() * 1e3;
            let o = [vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0], vec![0.0; 6]];
            println!("se3 d=2 m={m}x{m}: setup (pattern, ordering, symbolic factorization) {setup:.1} ms; {}", tr.step_statistics());
            time(&format!("se3 d=2 m={m}x{m}"), tr.coefficients(), reps, |w| tr.models(w, &o), |x| tr.step(x).unwrap().delta, |w, x| tr.apply(w, x));
        }
        _ => panic!("unknown case {case} (nd1, nd2, se3)"),
    }
}

fn main() {
    let urdf = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").expect("run from the repository root");
    let pr = Problem::parse(&std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap()).unwrap();
    let b = build_bundle(&urdf, &pr).unwrap();
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if let [case, m, reps] = args.as_slice() {
        run(&b, case, m.parse().expect("M"), reps.parse().expect("REPS"));
        return;
    }
    for m in [8, 32, 128] {
        let reps = 4096 / m;
        run(&b, "nd1", m, reps);
        if m <= 32 {
            run(&b, "nd2", m, reps / 4);
        }
    }
    run(&b, "se3", 8, 2);
    run(&b, "se3", 16, 1);
}
