//! Simulated flights of the shipped robots as rosbag2 bag specs for tests/bags/write_bag.py (the
//! `rosbags` package writes the bags): robot_description, joint states and, for a free-flyer,
//! odometry, stamped at the simulation times.
use super::Lcg;
use geoflat::map::Evaluator;
use geoflat::simulate::{Simulator, State};
use serde_json::{Value, json};

/// Epoch of the flights (ns): 2026-12-12.
pub const T0: i64 = 1_781_222_400_000_000_000;

/// One recorded configuration: stamp (ns), q and the velocity (velocity coordinates: a floating
/// base's body twist, linear then angular, in the body frame).
pub struct Recorded {
    pub stamp: i64,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
}

fn stamp(ns: i64) -> Value {
    json!({"sec": ns.div_euclid(1_000_000_000), "nanosec": ns.rem_euclid(1_000_000_000)})
}

/// Simulate `seconds` under hover-like smooth inputs from a random state and record at `rate` Hz.
pub fn fly(ev: &Evaluator, seed: u64, seconds: f64, rate: f64) -> Vec<Recorded> {
    let b = &ev.bundle;
    let mut rng = Lcg(seed);
    let sim = Simulator::new(b);
    let weight = b.model.total_mass() * 9.81;
    let n = b.n_inputs();
    // Inputs: the first generalized-force direction that lifts gets the weight; the rest small sines.
    let layout: Vec<(String, usize)> = b.input_layout().iter().map(|(a, k)| (a.to_string(), *k)).collect();
    let phases: Vec<f64> = (0..n).map(|_| 3.0 * rng.next()).collect();
    let u = move |t: f64| -> Vec<f64> {
        let mut v = vec![0.0; n];
        let mut k = 0;
        for (name, count) in &layout {
            for i in 0..*count {
                let lift = name == "thrust" && i + 1 == *count;
                v[k] = if lift { weight * (1.0 + 0.05 * (1.3 * t + phases[k]).sin()) } else { 0.02 * weight.min(1.0) * (2.1 * t + phases[k]).sin() };
                k += 1;
            }
        }
        v
    };
    let q0: Vec<f64> = (0..b.nq()).map(|_| 0.3 * rng.next()).collect();
    let qd0: Vec<f64> = (0..b.nq()).map(|_| 0.2 * rng.next()).collect();
    let dt = 1e-3;
    let every = (1.0 / (rate * dt)).round() as usize;
    let steps = (seconds / dt).round() as usize;
    let traj = sim.simulate(&State { t: 0.0, q: q0, qd: qd0 }, dt, steps, &u).expect("simulation");
    traj.iter().step_by(every).map(|x| Recorded { stamp: T0 + (x.t * 1e9).round() as i64, q: x.q.clone(), v: x.qd.clone() }).collect()
}

/// The bag spec: robot_description (latched, at `description_at` ns), joint states (log time
/// stamp + 0.5 ms; free-flyer joints excluded, an extra unknown joint included) and odometry
/// for a free-flyer (log time stamp + 0.3 ms).
pub fn spec(ev: &Evaluator, urdf: &str, flight: &[Recorded], description_at: Option<i64>) -> Value {
    let m = &ev.bundle.model;
    let free_flyer = m.has_free_flyer();
    let joints = m.joint_coords();
    let mut names: Vec<String> = joints.iter().map(|&c| m.coord_name(c).to_string()).collect();
    names.push("camera_tilt".into());
    let mut topics = vec![json!({"name": "/joint_states", "type": "sensor_msgs/msg/JointState"})];
    let mut messages = Vec::new();
    if let Some(at) = description_at {
        topics.push(json!({"name": "/robot_description", "type": "std_msgs/msg/String", "latched": true}));
        messages.push((at, json!({"topic": "/robot_description", "time": at, "msg": {"data": urdf}})));
    }
    if free_flyer {
        topics.push(json!({"name": "/odom", "type": "nav_msgs/msg/Odometry"}));
    }
    for r in flight {
        let mut pos: Vec<f64> = joints.iter().map(|&c| r.q[c]).collect();
        pos.push(0.25);
        messages.push((
            r.stamp + 500_000,
            json!({"topic": "/joint_states", "time": r.stamp + 500_000,
            "msg": {"header": {"stamp": stamp(r.stamp), "frame_id": ""}, "name": names, "position": pos}}),
        ));
        if let Some(j) = m.joints.iter().find(|j| j.kind == geoflat::model::JointKind::Floating) {
            // a spatial free-flyer: the full pose, and the body twist in the child (body) frame
            let (q, v) = (&r.q[j.idx_q..j.idx_q + 7], &r.v[j.idx_v..j.idx_v + 6]);
            messages.push((
                r.stamp + 300_000,
                json!({"topic": "/odom", "time": r.stamp + 300_000,
                "msg": {"header": {"stamp": stamp(r.stamp), "frame_id": "world"}, "child_frame_id": "base_link",
                        "pose": {"pose": {"position": {"x": q[0], "y": q[1], "z": q[2]},
                                          "orientation": {"x": q[3], "y": q[4], "z": q[5], "w": q[6]}}},
                        "twist": {"twist": {"linear": {"x": v[0], "y": v[1], "z": v[2]}, "angular": {"x": v[3], "y": v[4], "z": v[5]}}}}}),
            ));
        } else if free_flyer {
            let a = r.q[2];
            messages.push((
                r.stamp + 300_000,
                json!({"topic": "/odom", "time": r.stamp + 300_000,
                "msg": {"header": {"stamp": stamp(r.stamp), "frame_id": "world"}, "child_frame_id": "base_link",
                        "pose": {"pose": {"position": {"x": r.q[0], "y": 0.0, "z": r.q[1]},
                                          "orientation": geoflat::ros::msgs::Quaternion::about_y(a)}}}}),
            ));
        }
    }
    messages.sort_by_key(|(t, _)| *t);
    json!({"topics": topics, "messages": messages.into_iter().map(|(_, m)| m).collect::<Vec<_>>()})
}

/// A simulated flight of a spatial robot by an independent simulator (tests/spatial_truth.py
/// `fly`: Pinocchio ABA + RK4; q and v in geoflat's order), stamped from [`T0`], with the samples
/// as the script wrote them (COM, link poses, ...). None when GEOFLAT_PYTHON is not set.
pub fn spatial_fly(urdf: &str, yaml: &str, seconds: f64, rate: f64, seed: u64) -> Option<(Vec<Recorded>, Vec<Value>)> {
    let py = std::env::var("GEOFLAT_PYTHON").ok().filter(|p| !p.is_empty())?;
    let args = ["tests/spatial_truth.py", "fly", urdf, yaml, "--seconds", &seconds.to_string(), "--rate", &rate.to_string(), "--seed", &seed.to_string()];
    let out = std::process::Command::new(py).args(args).output().expect("python");
    assert!(out.status.success(), "spatial_truth.py {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let samples = v["samples"].as_array().expect("samples").clone();
    let floats = |x: &Value| -> Vec<f64> { x.as_array().expect("array").iter().map(|y| y.as_f64().expect("number")).collect() };
    let rec =
        samples.iter().map(|s| Recorded { stamp: T0 + (s["t"].as_f64().unwrap() * 1e9).round() as i64, q: floats(&s["q"]), v: floats(&s["v"]) }).collect();
    Some((rec, samples))
}
