//! Bench binary (`cargo bench --bench lift`): lift of 1000 flat-output samples with derivatives
//! (continuation, the usual planner case) for the planar aerial manipulator and the planar rocket,
//! and the same from timed poses only (spline fit included).
use geoflat::jet::Jet;
use geoflat::lift::{FlatSample, Jet4, LiftOptions, Lifter};
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::plan::{PlanSample, complete};
use geoflat::problem::Problem;
use geoflat::section::Solver;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn plan(t: f64) -> FlatSample {
    let tj = Jet4::variable(t, 1.0);
    let c = Jet::constant;
    FlatSample { t, y: [c(0.5) * (tj * c(1.3)).sin(), c(0.3) * (tj * c(0.9)).sin(), c(0.2) * (tj * c(1.7)).sin()] }
}

fn main() {
    for name in ["planar_aerial_manipulator", "planar_rocket"] {
        let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).expect("run from the repository root");
        let pr = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
        let bundle = build_bundle(&urdf, &pr).unwrap();
        let section = Solver::new(&bundle, &pr.solver).unwrap().solve(&mut |_| {}).unwrap();
        let ev = FlatOutputMap::new(&bundle, &pr, &urdf, section).evaluator().unwrap();
        let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
        let samples: Vec<FlatSample> = (0..1000).map(|k| plan(k as f64 * 0.005)).collect();
        let mut times = Vec::new();
        let mut ok = 0;
        for _ in 0..30 {
            let t = Instant::now();
            let lifted = lifter.lift(&samples, None);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            ok = lifted.iter().filter(|l| l.ok()).count();
        }
        println!("lift {name}: 1000 samples with derivatives: median {:.2} ms ({ok} ok)", median(times));
        let poses: Vec<PlanSample> =
            samples.iter().map(|s| PlanSample { t: s.t, pose: [s.y[0].c[0], s.y[1].c[0], s.y[2].c[0]], derivatives: [None; 4] }).collect();
        let mut times = Vec::new();
        for _ in 0..30 {
            let t = Instant::now();
            let fitted: Vec<FlatSample> = complete(poses.iter().cloned().map(Ok).collect()).into_iter().filter_map(Result::ok).collect();
            let lifted = lifter.lift(&fitted, None);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            ok = lifted.iter().filter(|l| l.ok()).count();
        }
        println!("lift {name}: 1000 timed poses (spline fit + lift): median {:.2} ms ({ok} ok)", median(times));
    }
}
