//! The lift against the truth: round trips through simulated flights of every shipped flat robot
//! (simulate under smooth random inputs, map q(t) to y(t), lift back, compare shapes and inputs),
//! forward simulation of a lifted plan, the rocket's closed form b ∥ ÿ + g e_z, and plans that
//! cannot be lifted.
#![allow(clippy::needless_range_loop)] // coordinate loops index several parallel arrays
mod common;
use common::*;
use geoflat::io::plan::{PlanSample, complete};
use geoflat::jet::Jet;
use geoflat::lift::{FlatSample, Jet4, LiftOptions, LiftedSample, Lifter};
use geoflat::map::Evaluator;
use geoflat::real::Real;
use geoflat::simulate::{Simulator, State};

fn shipped(name: &str) -> (String, String) {
    let root = env!("CARGO_MANIFEST_DIR");
    let urdf = std::fs::read_to_string(format!("{root}/robots/{name}.urdf")).unwrap();
    let problem = std::fs::read_to_string(format!("{root}/robots/{name}.yaml")).unwrap();
    (urdf, problem)
}

/// Smooth inputs: hover-like thrust plus sums of sines with random phases (generic, so that the
/// same function gives f64 values for the simulator and jets for the exact derivatives).
#[derive(Clone)]
struct Inputs {
    mean: Vec<f64>,
    amp: Vec<[f64; 2]>,
    freq: Vec<[f64; 2]>,
    phase: Vec<[f64; 2]>,
}

impl Inputs {
    fn random(mean: Vec<f64>, scale: Vec<f64>, rng: &mut Lcg) -> Inputs {
        let n = mean.len();
        let mut r = || rng.next();
        let amp = (0..n).map(|i| [scale[i] * r(), scale[i] * 0.5 * r()]).collect();
        let freq = (0..n).map(|_| [1.5 + r(), 3.0 + r()]).collect();
        let phase = (0..n).map(|_| [3.0 * r(), 3.0 * r()]).collect();
        Inputs { mean, amp, freq, phase }
    }
    fn at<T: Real>(&self, t: T) -> Vec<T> {
        (0..self.mean.len())
            .map(|i| {
                let mut v = T::c(self.mean[i]);
                for k in 0..2 {
                    v += T::c(self.amp[i][k]) * (t * T::c(self.freq[i][k]) + T::c(self.phase[i][k])).sin();
                }
                v
            })
            .collect()
    }
}

/// A simulated flight and its flat-output samples with exact derivatives (Taylor expansion of the
/// motion through each state, mapped by the flat-output map on jets).
struct Flight {
    states: Vec<State>,
    inputs: Vec<Vec<f64>>,
    samples: Vec<FlatSample>,
}

fn fly(ev: &Evaluator, x0: State, u: &Inputs, dt: f64, steps: usize, every: usize) -> Flight {
    let sim = Simulator::new(&ev.bundle);
    let all = sim.simulate(&x0, dt, steps, &|t| u.at(t)).expect("simulation");
    let states: Vec<State> = all.into_iter().step_by(every).collect();
    let mut samples = Vec::new();
    let mut inputs = Vec::new();
    for x in &states {
        let uj = u.at(Jet4::variable(x.t, 1.0));
        let qj = sim.motion_jet(&x.q, &x.qd, &uj).expect("motion jet");
        let y = ev.flat_output(&qj).planar();
        samples.push(FlatSample { t: x.t, y: [y.t[0], y.t[1], y.angle] });
        inputs.push(u.at(x.t));
    }
    Flight { states, inputs, samples }
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12)
}

fn check_round_trip(name: &str, ev: &Evaluator, flight: &Flight) {
    let b = &ev.bundle;
    let sc = b.shape_coords[0];
    let lifter = Lifter::new(ev, LiftOptions::default()).unwrap();
    let seed = flight.states[0].q[sc] + 0.2;
    // With analytic derivatives.
    let lifted = lifter.lift(&flight.samples, Some(seed));
    let (mut shape_err, mut rate_err, mut input_err) = (0.0f64, 0.0f64, 0.0f64);
    for ((l, x), u) in lifted.iter().zip(&flight.states).zip(&flight.inputs) {
        assert!(l.ok(), "{name}: sample at t = {} not ok: {:?}", l.t, l.message());
        let st = l.state.as_ref().unwrap();
        shape_err = shape_err.max((st.q[sc] - x.q[sc]).abs());
        rate_err = rate_err.max(rel(&st.qd, &x.qd));
        input_err = input_err.max(rel(&st.inputs, u));
        // The whole configuration, base included, is the simulated one.
        for c in 0..b.nq() {
            assert!((st.q[c] - x.q[c]).abs() < 1e-5, "{name}: coordinate {} at t = {}: {} vs {}", b.model.coord_name(c), l.t, st.q[c], x.q[c]);
        }
    }
    println!("{name}: {} samples, shape error {shape_err:.2e} rad, velocity error {rate_err:.2e}, input error {input_err:.2e} (relative)", lifted.len());
    assert!(shape_err <= 1e-6, "{name}: shape error {shape_err:.3e} with derivatives");
    assert!(input_err <= 1e-4, "{name}: input error {input_err:.3e}");
    assert!(rate_err <= 1e-4, "{name}: velocity error {rate_err:.3e}");
    // From timed poses only: the derivatives come from the C⁴ spline.
    let plan: Vec<Result<PlanSample, String>> =
        flight.samples.iter().map(|s| Ok(PlanSample { t: s.t, pose: [s.y[0].c[0], s.y[1].c[0], s.y[2].c[0]], derivatives: [None; 4] })).collect();
    let fitted: Vec<FlatSample> = complete(plan).into_iter().map(|s| s.unwrap()).collect();
    let lifted = lifter.lift(&fitted, Some(seed));
    let mut pose_err = 0.0f64;
    for (l, x) in lifted.iter().zip(&flight.states) {
        assert!(l.ok(), "{name}: poses-only sample at t = {} not ok: {:?}", l.t, l.message());
        pose_err = pose_err.max((l.state.as_ref().unwrap().q[sc] - x.q[sc]).abs());
    }
    println!("{name}: poses only, shape error {pose_err:.2e} rad");
    assert!(pose_err <= 1e-4, "{name}: shape error {pose_err:.3e} from poses only");
}

#[test]
fn round_trip_planar_rocket() {
    let (urdf, problem) = shipped("planar_rocket");
    let (_, ev) = solve(&urdf, &problem);
    let mg = 0.5 * 9.81;
    for seed in [3u64, 11] {
        let mut rng = Lcg(seed);
        let u = Inputs::random(vec![0.0, mg], vec![0.03 * mg, 0.15 * mg], &mut rng);
        let x0 = State { t: 0.0, q: vec![rng.next(), rng.next(), 0.5 * rng.next()], qd: vec![0.5 * rng.next(), 0.5 * rng.next(), 0.5 * rng.next()] };
        let flight = fly(&ev, x0, &u, 1e-3, 3000, 10);
        check_round_trip("planar rocket", &ev, &flight);
    }
}

#[test]
fn round_trip_planar_aerial_manipulator() {
    let (urdf, problem) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&urdf, &problem);
    let m = ev.bundle.model.total_mass();
    for seed in [5u64, 17] {
        let mut rng = Lcg(seed);
        let u = Inputs::random(vec![m * 9.81, 0.0, 0.0], vec![0.15 * m * 9.81, 0.02, 0.05], &mut rng);
        let q0 = vec![rng.next(), rng.next(), 0.4 * rng.next(), 1.5 * rng.next()];
        let qd0 = vec![0.5 * rng.next(), 0.5 * rng.next(), 0.5 * rng.next(), rng.next()];
        let flight = fly(&ev, State { t: 0.0, q: q0, qd: qd0 }, &u, 1e-3, 3000, 10);
        check_round_trip("planar aerial manipulator", &ev, &flight);
    }
}

/// Planned flat-output curves with exact derivatives: (x, z, angle)(t) as sums of sines.
fn planned(t: f64, amp: [[f64; 2]; 3]) -> FlatSample {
    let tj = Jet4::variable(t, 1.0);
    let y = std::array::from_fn(|i| {
        let w = [1.3, 0.9, 1.7][i];
        Jet::constant(amp[i][1]) * (tj * Jet::constant(w)).sin() + Jet::constant(amp[i][0]) * (tj * Jet::constant(0.5 * w)).cos()
    });
    FlatSample { t, y }
}

/// Lift the plan at the RK4 stage times, simulate from the lifted initial state under the lifted
/// inputs, and return the largest deviation of the flat output from the plan.
fn forward_deviation(ev: &Evaluator, amp: [[f64; 2]; 3], seed: f64) -> f64 {
    let (dt, steps) = (1e-3, 500);
    let samples: Vec<FlatSample> = (0..=2 * steps).map(|k| planned(k as f64 * 0.5 * dt, amp)).collect();
    let lifter = Lifter::new(ev, LiftOptions::default()).unwrap();
    let lifted = lifter.lift(&samples, Some(seed));
    assert!(lifted.iter().all(|l| l.ok()), "{:?}", lifted.iter().find(|l| !l.ok()));
    let st0 = lifted[0].state.as_ref().unwrap();
    let inputs: Vec<Vec<f64>> = lifted.iter().map(|l| l.state.as_ref().unwrap().inputs.clone()).collect();
    let u = |t: f64| inputs[((t / (0.5 * dt)).round() as usize).min(inputs.len() - 1)].clone();
    let sim = Simulator::new(&ev.bundle);
    let traj = sim.simulate(&State { t: 0.0, q: st0.q.clone(), qd: st0.qd.clone() }, dt, steps, &u).unwrap();
    let mut worst = 0.0f64;
    for (k, x) in traj.iter().enumerate() {
        let y = ev.flat_output(&x.q).planar();
        let p = &samples[2 * k].y;
        let mut d = ((y.t[0] - p[0].c[0]).powi(2) + (y.t[1] - p[1].c[0]).powi(2)).sqrt();
        if ev.bundle.group.has_rotation() {
            d = d.max(geoflat::real::wrap_angle(y.angle - p[2].c[0]).abs());
        }
        worst = worst.max(d);
    }
    worst
}

#[test]
fn forward_simulation_follows_the_plan() {
    let (urdf, problem) = shipped("planar_rocket");
    let (_, ev) = solve(&urdf, &problem);
    let d = forward_deviation(&ev, [[0.4, 0.3], [0.2, 0.5], [0.0, 0.0]], 0.0);
    println!("rocket: flat output within {d:.2e} m of the plan over 0.5 s");
    assert!(d <= 1e-5, "rocket deviates {d:.3e}");
    let (urdf, problem) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&urdf, &problem);
    let d = forward_deviation(&ev, [[0.4, 0.3], [0.2, 0.5], [0.1, 0.2]], 0.0);
    println!("aerial manipulator: flat output within {d:.2e} (m, rad) of the plan over 0.5 s");
    assert!(d <= 1e-5, "aerial manipulator deviates {d:.3e}");
}

#[test]
fn rocket_heading_is_along_the_specific_force() {
    // Closed form: the centre of oscillation's acceleration plus gravity is along the body axis
    // b = (sin θ, cos θ).
    let (urdf, problem) = shipped("planar_rocket");
    let (_, ev) = solve(&urdf, &problem);
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let samples: Vec<FlatSample> = (0..400).map(|k| planned(k as f64 * 0.01, [[1.0, 2.0], [0.5, 3.0], [0.0, 0.0]])).collect();
    let lifted = lifter.lift(&samples, None);
    let mut worst = 0.0f64;
    for (l, s) in lifted.iter().zip(&samples) {
        assert!(l.ok(), "{:?}", l.message());
        let th = l.state.as_ref().unwrap().q[2];
        let f = [2.0 * s.y[0].c[2], 2.0 * s.y[1].c[2] + 9.81];
        let cross = (th.sin() * f[1] - th.cos() * f[0]) / (f[0].hypot(f[1]));
        worst = worst.max(cross.abs());
    }
    println!("rocket: |b × (ÿ + g e_z)| / |ÿ + g e_z| ≤ {worst:.2e}");
    assert!(worst <= 1e-6, "{worst:.3e}");
}

#[test]
fn unliftable_plans_are_flagged_and_the_rest_is_lifted() {
    let (urdf, problem) = shipped("planar_rocket");
    let (_, ev) = solve(&urdf, &problem);
    let lifter = Lifter::new(&ev, LiftOptions::default()).unwrap();
    let mut samples: Vec<FlatSample> = (0..30).map(|k| planned(k as f64 * 0.01, [[0.2, 0.2], [0.1, 0.3], [0.0, 0.0]])).collect();
    // Free fall at samples 10..15: ÿ = -g e_z, the heading is undefined.
    for (k, s) in samples.iter_mut().enumerate().skip(10).take(5) {
        let t = k as f64 * 0.01;
        s.y = [Jet4::new([0.0; 5]), Jet4::from_derivatives(&[-4.905 * t * t, -9.81 * t, -9.81, 0.0, 0.0]), Jet4::new([0.0; 5])];
    }
    samples[20].y[0].c[1] = f64::NAN;
    samples.swap(24, 25);
    let lifted: Vec<LiftedSample> = lifter.lift(&samples, None);
    assert_eq!(lifted.len(), samples.len());
    for (k, l) in lifted.iter().enumerate() {
        let msg = l.message().unwrap_or_default();
        match k {
            10..=14 => assert!(!l.ok() && msg.contains("near-singular"), "{k}: {msg}"),
            20 => assert!(!l.ok() && msg.contains("not finite"), "{k}: {msg}"),
            25 => assert!(!l.ok() && msg.contains("increasing time"), "{k}: {msg}"),
            _ => assert!(l.ok(), "{k}: {msg}"),
        }
    }
}

#[test]
fn a_map_without_a_flat_output_is_refused() {
    let (_, ev) = solve(&cartpole_urdf(1.0, 0.2, 0.01, 0.5), CARTPOLE_PROBLEM);
    let e = Lifter::new(&ev, LiftOptions::default()).err().expect("refused");
    assert!(e.to_string().contains("no geometric flat output"), "{e}");
}

#[test]
fn simulator_conserves_energy_and_motion_jets_match_the_integrator() {
    let (urdf, problem) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&urdf, &problem);
    let b = &ev.bundle;
    let sim = Simulator::new(b);
    let x0 = State { t: 0.0, q: vec![0.1, 0.2, 0.3, 0.9], qd: vec![0.4, -0.2, 1.0, -2.0] };
    let energy = |x: &State| {
        let mut kin = b.model.kinematics(&x.q);
        let m = b.model.mass_matrix(&mut kin);
        let v = nalgebra::DVector::from_column_slice(&x.qd);
        0.5 * v.dot(&(&m * &v)) + b.model.potential(&kin, &b.gravity)
    };
    let traj = sim.simulate(&x0, 1e-3, 1000, &|_| vec![0.0; 3]).unwrap();
    let (e0, e1) = (energy(&traj[0]), energy(&traj[1000]));
    println!("energy drift over 1 s unforced: {:.2e} J (of {e0:.3} J)", e1 - e0);
    assert!((e1 - e0).abs() < 1e-9 * e0.abs().max(1.0));
    // Taylor expansion of the motion (q⃛, q⁗ from the jets) against differences of the integrator.
    let u = |t: f64| vec![12.0 + (3.0 * t).sin(), 0.1 * t.cos(), 0.2 * (2.0 * t).sin()];
    let uj =
        |t: Jet4| vec![Jet::constant(12.0) + (t * Jet::constant(3.0)).sin(), Jet::constant(0.1) * t.cos(), Jet::constant(0.2) * (t * Jet::constant(2.0)).sin()];
    let h = 1e-3;
    let traj = sim.simulate(&x0, h / 10.0, 40, &u).unwrap();
    let jet = sim.motion_jet(&x0.q, &x0.qd, &uj(Jet4::variable(0.0, 1.0))).unwrap();
    // The Taylor polynomial's error against the integrated q(t) is the fifth-order remainder: it
    // grows as t⁵ (halving t divides it by 32; a wrong fourth coefficient would give 16).
    for c in 0..b.nq() {
        let err = |k: usize| {
            let t = k as f64 * h / 10.0;
            let taylor: f64 = (0..5).map(|i| jet[c].c[i] * t.powi(i as i32)).sum();
            (taylor - traj[k].q[c]).abs()
        };
        let (e2, e4) = (err(20), err(40));
        let ratio = e4 / e2;
        println!("coordinate {c}: Taylor error {e2:.2e} at 2 ms, {e4:.2e} at 4 ms (ratio {ratio:.1})");
        assert!(e4 < 1e-8 && (24.0..44.0).contains(&ratio), "coordinate {c}: errors {e2:.3e}, {e4:.3e}, ratio {ratio:.2}");
    }
}
