//! Bench binary (`cargo bench`): solve for the aerial manipulator at m = 8 to 128 (median and fastest
//! run; GEOFLAT_BENCH_THREADS sets solver.threads), and eval rate.
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::Solver;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let urdf = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").expect("run from the repository root");
    let base = std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap();
    for (m, reference) in [(8, "arm_link"), (8, "auto"), (32, "auto"), (64, "auto"), (128, "auto")] {
        let mut pr = Problem::parse(&base).unwrap();
        pr.solver.elements = m;
        pr.solver.reference_link = reference.into();
        if let Ok(t) = std::env::var("GEOFLAT_BENCH_THREADS") {
            pr.solver.threads = t.parse().ok();
        }
        let bundle = build_bundle(&urdf, &pr).unwrap();
        let solver = Solver::new(&bundle, &pr.solver).unwrap();
        let runs = if m > 16 { 20 } else { 60 };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let t = Instant::now();
            last = Some(solver.solve(&mut |_| {}).unwrap());
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let s = last.unwrap();
        println!(
            "solve aerial manipulator m = {m:>3}, reference {reference:<8}: median {:8.2} ms, fastest {:8.2} ms  (geometry {:.2}, assembly {:.2}, qp {:.2}, verification {:.2}, error estimate {:.2} ms; {} iterations, {} candidates)",
            median(times.clone()),
            times.iter().cloned().fold(f64::INFINITY, f64::min),
            s.timings_ms.geometry,
            s.timings_ms.assembly,
            s.timings_ms.qp,
            s.timings_ms.verification,
            s.timings_ms.error_estimate,
            s.verdict.iterations,
            s.candidates.len()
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
}
