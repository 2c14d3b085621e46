//! Bench binary (`cargo bench`): solve for the aerial manipulator at m = 8 to 128 (median and fastest
//! run; GEOFLAT_BENCH_THREADS sets solver.threads), and eval rate; then the spatial aerial
//! manipulator (SE(3), S = T²) at 8 × 8 and 16 × 16 elements with the process's peak memory
//! (GEOFLAT_BENCH_SPATIAL=0 skips it).
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::{Section, Solver};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `text`'s problem at `m` elements (solver.threads from GEOFLAT_BENCH_THREADS).
fn problem(text: &str, m: usize) -> Problem {
    let mut pr = Problem::parse(text).unwrap();
    pr.solver.elements = m;
    if let Ok(t) = std::env::var("GEOFLAT_BENCH_THREADS") {
        pr.solver.threads = t.parse().ok();
    }
    pr
}

/// The fastest of `times`.
fn fastest(times: &[f64]) -> f64 {
    times.iter().copied().fold(f64::INFINITY, f64::min)
}

/// A solve's time split (ms, `digits` decimals), iterations and candidates.
fn split(s: &Section, digits: usize) -> String {
    let t = &s.timings_ms;
    format!(
        "geometry {:.digits$}, assembly {:.digits$}, qp {:.digits$}, verification {:.digits$}, error estimate {:.digits$} ms; {} iterations, {} candidates",
        t.geometry,
        t.assembly,
        t.qp,
        t.verification,
        t.error_estimate,
        s.verdict.iterations,
        s.candidates.len()
    )
}

/// `runs` solves: their times (ms) and the last answer.
fn timed(solver: &Solver, runs: usize) -> (Vec<f64>, Section) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        last = Some(solver.solve(&mut |_| {}).unwrap());
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    (times, last.unwrap())
}

fn main() {
    let urdf = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").expect("run from the repository root");
    let base = std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap();
    for (m, reference) in [(8, "arm_link"), (8, "auto"), (32, "auto"), (64, "auto"), (128, "auto")] {
        let mut pr = problem(&base, m);
        pr.solver.reference_link = reference.into();
        let bundle = build_bundle(&urdf, &pr).unwrap();
        let solver = Solver::new(&bundle, &pr.solver).unwrap();
        let (times, s) = timed(&solver, if m > 16 { 20 } else { 60 });
        println!(
            "solve aerial manipulator m = {m:>3}, reference {reference:<8}: median {:8.2} ms, fastest {:8.2} ms  ({})",
            median(times.clone()),
            fastest(&times),
            split(&s, 2)
        );
        if m == 8 && reference == "arm_link" {
            let map = FlatOutputMap::new(&bundle, &pr, &urdf, s);
            let ev = map.evaluator().unwrap();
            let n = 2_000_000;
            let t = Instant::now();
            let mut acc = 0.0;
            for i in 0..n {
                let x = i as f64 * 1e-6;
                let y = ev.flat_output(&[x, 0.5, 0.3 * x, x]).planar();
                acc += y.t[0];
            }
            let dt = t.elapsed().as_secs_f64();
            println!("eval y(q): {:.2} M evaluations/s ({:.0} ns each; checksum {acc:.3})", n as f64 / dt / 1e6, dt / n as f64 * 1e9);
        }
    }
    if std::env::var("GEOFLAT_BENCH_SPATIAL").is_ok_and(|v| v == "0") {
        return;
    }
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").unwrap();
    let base = std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap();
    for (m, runs) in [(8, 3), (16, 1)] {
        let pr = problem(&base, m);
        let bundle = build_bundle(&urdf, &pr).unwrap();
        let solver = Solver::new(&bundle, &pr.solver).unwrap();
        let (times, s) = timed(&solver, runs);
        println!(
            "solve spatial aerial manipulator m = {m:>2}x{m:<2}: median {:8.1} ms, fastest {:8.1} ms  ({}, J = {:.6}, {:?})",
            median(times.clone()),
            fastest(&times),
            split(&s, 1),
            s.verdict.cost,
            s.verdict.verdict,
        );
    }
    // Peak resident memory of the process (Linux), the largest solve included.
    if let Some(line) = std::fs::read_to_string("/proc/self/status").ok().and_then(|t| t.lines().find(|l| l.starts_with("VmHWM")).map(str::to_owned)) {
        println!("peak memory: {}", line.trim_start_matches("VmHWM:").trim());
    }
}
