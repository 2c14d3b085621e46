//! Bench binary (`cargo bench --bench lift`): lift of 1000 flat-output samples with derivatives
//! (continuation, the usual planner case) for the planar aerial manipulator and the planar rocket,
//! and the same from timed poses only (spline fit included); then the multibody stack on jets
//! (kinematics + RNEA, what one lift residual costs in the model) for the spatial aerial
//! manipulator (a quadrotor with a pan–tilt arm on a floating base), and the lift of 1000 samples of
//! a spatial flat output (SE(3): the hand-built map of tests/common/spatial_map.rs).
//!
//! `GEOFLAT_BENCH_REPS` (default 30) sets the repetitions, `GEOFLAT_BENCH_ONLY` (one robot's
//! name) runs one case only: with `GEOFLAT_BENCH_REPS=1` that is a small run for callgrind.
use geoflat::io::plan::{PlanSample, complete};
use geoflat::jet::Jet;
use geoflat::lie::{Group, Motion};
use geoflat::lift::{FlatSample, Jet4, LiftOptions, Lifter, MotionSample};
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::Solver;
use nalgebra::{Matrix3, Vector3};
use std::time::Instant;

#[path = "../tests/common/spatial_map.rs"]
mod spatial_map;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn plan(t: f64) -> FlatSample {
    let tj = Jet4::variable(t, 1.0);
    let c = Jet::constant;
    FlatSample { t, y: [c(0.5) * (tj * c(1.3)).sin(), c(0.3) * (tj * c(0.9)).sin(), c(0.2) * (tj * c(1.7)).sin()] }
}

/// A spatial flat-output plan: the COM and the orientation wobbling about a hover whose thrust
/// axis is in the middle of the map's regular region (pan 0, tilt π/2).
fn spatial_plan(t: f64) -> MotionSample {
    let tj = Jet4::variable(t, 1.0);
    let c = Jet::constant;
    let wobble = Group::Se3.exp(&[c(0.0), c(0.0), c(0.0), c(0.15) * (tj * c(1.1)).sin(), c(0.1) * (tj * c(0.7)).sin(), c(0.3) * (tj * c(0.5)).sin()]);
    let (s, co) = std::f64::consts::FRAC_PI_2.sin_cos();
    let r0 = Matrix3::new(co, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, co).map(c);
    let p = Vector3::new(c(0.3) * (tj * c(0.8)).sin(), c(0.2) * (tj * c(1.2)).sin(), c(1.0) + c(0.1) * (tj * c(1.5)).sin());
    MotionSample { t, y: Motion { r: r0 * wobble.r, t: p } }
}

/// The lift of 1000 spatial flat-output samples (continuation) on the map of
/// tests/common/spatial_map.rs.
fn spatial_lift(reps: usize) {
    let (urdf, problem) = spatial_map::robot();
    let ev = spatial_map::evaluator(&urdf, &problem);
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let samples: Vec<MotionSample> = (0..1000).map(|k| spatial_plan(k as f64 * 0.005)).collect();
    let (mut times, mut ok) = (Vec::new(), 0);
    for _ in 0..reps {
        let t = Instant::now();
        let lifted = lifter.lift_motions(&samples, None);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        ok = lifted.iter().filter(|l| l.ok()).count();
    }
    println!("lift spatial_aerial_manipulator (SE(3), S = box): 1000 samples with derivatives: median {:.2} ms ({ok} ok)", median(times));
}

/// Kinematics + RNEA on `Jet<N>` for the spatial aerial manipulator (quadrotor with a pan–tilt arm
/// on a floating base, the robot of issue 10): ns per call with a reused `Data`
/// and with a new one per call (as the lift calls it today). N = 5 is the lift's jet; N = 3 is
/// enough for the coefficients the lift's Newton uses (q, q̇, q̈ truncated to them).
fn spatial_aerial_manipulator<const N: usize>(reps: usize) {
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").expect("run from the repository root");
    let m = geoflat::io::urdf::read_spatial(&urdf).expect("the shipped URDF").model;
    let g = Vector3::new(0.0, 0.0, -9.81);
    let jet = |k: usize, x: f64| Jet::<N>::new(std::array::from_fn(|i| [x, 0.3 + 0.1 * k as f64, -0.2, 0.05, 0.01][i % 5]));
    let mut q: Vec<Jet<N>> = (0..m.nq()).map(|k| jet(k, 0.1 * k as f64)).collect();
    // A unit quaternion value (the derivative parts need not keep it unit: it is normalized).
    for (c, v) in [0.1, -0.2, 0.3, 0.927].iter().enumerate() {
        q[3 + c].c[0] = *v;
    }
    let qd: Vec<Jet<N>> = (0..m.nv()).map(|k| jet(k, 0.5 - 0.1 * k as f64)).collect();
    let qdd: Vec<Jet<N>> = (0..m.nv()).map(|k| jet(k, -0.3 + 0.05 * k as f64)).collect();
    let calls = 20_000;
    let mut d = m.data::<Jet<N>>();
    let mut tau = vec![Jet::constant(0.0); m.nv()];
    let (mut reused, mut fresh) = (Vec::new(), Vec::new());
    let mut check = 0.0;
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..calls {
            m.kinematics_into(std::hint::black_box(&q), &mut d);
            m.inverse_dynamics_into(&mut d, &qd, &qdd, &g, &mut tau);
            check += tau[6].c[N - 1];
        }
        reused.push(t.elapsed().as_secs_f64() * 1e9 / calls as f64);
        let t = Instant::now();
        for _ in 0..calls {
            let mut d = m.kinematics(std::hint::black_box(&q));
            let tau = m.inverse_dynamics(&mut d, &qd, &qdd, &g);
            check += tau[6].c[N - 1];
        }
        fresh.push(t.elapsed().as_secs_f64() * 1e9 / calls as f64);
    }
    println!(
        "spatial_aerial_manipulator (floating base + pan + tilt, nq {}, nv {}): kinematics + RNEA on Jet<{N}>: median {:.0} ns per call with a reused Data, {:.0} ns with a new one ({check:.3e})",
        m.nq(),
        m.nv(),
        median(reused),
        median(fresh)
    );
}

fn main() {
    let reps: usize = std::env::var("GEOFLAT_BENCH_REPS").ok().and_then(|s| s.parse().ok()).unwrap_or(30).max(1);
    let only = std::env::var("GEOFLAT_BENCH_ONLY").ok();
    let run = |name: &str| only.as_deref().is_none_or(|o| o == name);
    for name in ["planar_aerial_manipulator", "planar_rocket"] {
        if !run(name) {
            continue;
        }
        let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).expect("run from the repository root");
        let pr = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
        let bundle = build_bundle(&urdf, &pr).unwrap();
        let section = Solver::new(&bundle, &pr.solver).unwrap().solve(&mut |_| {}).unwrap();
        let ev = FlatOutputMap::new(&bundle, &pr, &urdf, section).evaluator().unwrap();
        let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
        let samples: Vec<FlatSample> = (0..1000).map(|k| plan(k as f64 * 0.005)).collect();
        let mut times = Vec::new();
        let mut ok = 0;
        for _ in 0..reps {
            let t = Instant::now();
            let lifted = lifter.lift(&samples, None);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            ok = lifted.iter().filter(|l| l.ok()).count();
        }
        println!("lift {name}: 1000 samples with derivatives: median {:.2} ms ({ok} ok)", median(times));
        let poses: Vec<PlanSample> =
            samples.iter().map(|s| PlanSample { t: s.t, pose: [s.y[0].c[0], s.y[1].c[0], s.y[2].c[0]], derivatives: [None; 4] }).collect();
        let mut times = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            let fitted: Vec<FlatSample> = complete(poses.iter().cloned().map(Ok).collect()).into_iter().filter_map(Result::ok).collect();
            let lifted = lifter.lift(&fitted, None);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            ok = lifted.iter().filter(|l| l.ok()).count();
        }
        println!("lift {name}: 1000 timed poses (spline fit + lift): median {:.2} ms ({ok} ok)", median(times));
    }
    if run("spatial_aerial_manipulator") {
        spatial_aerial_manipulator::<5>(reps);
        spatial_aerial_manipulator::<3>(reps);
    }
    if run("spatial_lift") {
        spatial_lift(reps);
    }
}
