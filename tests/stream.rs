//! Pairing joint states with base poses: nearest stamp within the tolerance, independent of how the
//! topics interleave; never a stale pose; drops with reasons.
mod common;
use common::*;
use geoflat::stream::*;

fn shipped(name: &str) -> (String, String) {
    (std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap(), std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap())
}

const MS: i64 = 1_000_000;

fn joints(t: i64, arm: f64) -> JointSample {
    JointSample { stamp: t, names: vec!["arm_joint".into(), "gripper".into()], positions: vec![arm, 0.0], tag: t as u64 }
}

fn base(t: i64, x: f64, a: f64) -> BaseSample {
    BaseSample { stamp: t, position: [x, 0.0, 1.0], orientation: [0.0, (0.5 * a).sin(), 0.0, (0.5 * a).cos()] }
}

fn outputs(ev: &geoflat::map::Evaluator, order: &[(bool, usize)], js: &[JointSample], bs: &[BaseSample]) -> (Vec<FlatOutputSample>, Vec<Dropped>) {
    let mut s = FlatOutputStream::new(ev, 0.005);
    let mut events = Vec::new();
    for &(is_joint, k) in order {
        events.extend(if is_joint { s.push_joints(ev, js[k].clone()) } else { s.push_base(ev, bs[k]) });
    }
    events.extend(s.flush(ev));
    let mut out = Vec::new();
    let mut dropped = Vec::new();
    for e in events {
        match e {
            StreamEvent::Output(y) => out.push(y),
            StreamEvent::Dropped(d) => dropped.push(d),
        }
    }
    (out, dropped)
}

#[test]
fn free_flyer_pairs_nearest_within_tolerance_in_any_interleaving() {
    let (u, p) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&u, &p);
    // Joint states every 10 ms; base poses every 10 ms offset by 2 ms, plus a decoy 4.9 ms away.
    let js: Vec<JointSample> = (0..50).map(|k| joints(k * 10 * MS, 0.01 * k as f64)).collect();
    let mut bs: Vec<BaseSample> = (0..50).map(|k| base(k * 10 * MS + 2 * MS, 0.1 * k as f64, 0.02 * k as f64)).collect();
    bs.push(base(20 * 10 * MS - 4 * MS, 99.0, 0.0)); // nearer to joint state 20's window edge than the true one? no: 4 ms > 2 ms
    // In order, base first, joints first, and all joints before all bases.
    let n = js.len();
    let a: Vec<(bool, usize)> = (0..n).flat_map(|k| [(false, k), (true, k)]).chain([(false, n)]).collect();
    let b: Vec<(bool, usize)> = (0..n).flat_map(|k| [(true, k), (false, k)]).chain([(false, n)]).collect();
    let c: Vec<(bool, usize)> = (0..n).map(|k| (true, k)).chain((0..=n).map(|k| (false, k))).collect();
    let (oa, da) = outputs(&ev, &a, &js, &bs);
    let (ob, db) = outputs(&ev, &b, &js, &bs);
    let (oc, dc) = outputs(&ev, &c, &js, &bs);
    // Base poses running ahead of the joint states (all of them first).
    let d: Vec<(bool, usize)> = (0..=n).map(|k| (false, k)).chain((0..n).map(|k| (true, k))).collect();
    let (od, dd) = outputs(&ev, &d, &js, &bs);
    assert!(dd.is_empty(), "{dd:?}");
    assert_eq!(oa, od);
    assert_eq!(oa.len(), n);
    assert!(da.is_empty() && db.is_empty() && dc.is_empty(), "{da:?}");
    assert_eq!(oa, ob);
    assert_eq!(oa, oc);
    for (k, y) in oa.iter().enumerate() {
        assert_eq!(y.stamp, js[k].stamp);
        let q = [bs[k].position[0], bs[k].position[2], 0.02 * k as f64, 0.01 * k as f64];
        let want = ev.flat_output(&q).planar();
        assert!((y.position[0] - want.t[0]).abs() < 1e-12 && (y.position[2] - want.t[1]).abs() < 1e-12, "{k}");
    }
}

#[test]
fn stale_missing_and_out_of_order_are_dropped_with_reasons() {
    let (u, p) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&u, &p);
    // t = 0: paired; 0.1: paired (2 ms); 0.05: out of order; 0.15: the only pose is 10 ms away
    // (stale); 0.2: lacks arm_joint.
    let js = vec![
        joints(0, 0.1),
        joints(100 * MS, 0.2),
        joints(50 * MS, 0.3),
        joints(150 * MS, 0.3),
        JointSample { names: vec!["gripper".into()], positions: vec![0.0], ..joints(200 * MS, 0.0) },
    ];
    let bs = vec![base(0, 0.0, 0.0), base(98 * MS, 0.0, 0.0), base(50 * MS, 0.0, 0.0), base(140 * MS, 0.0, 0.0), base(200 * MS, 0.0, 0.0)];
    let order = [(false, 0), (true, 0), (false, 1), (true, 1), (false, 2), (true, 2), (false, 3), (true, 3), (false, 4), (true, 4)];
    let (out, dropped) = outputs(&ev, &order, &js, &bs);
    assert_eq!(out.iter().map(|y| y.stamp).collect::<Vec<_>>(), vec![0, 100 * MS]);
    assert_eq!(dropped.len(), 3, "{dropped:?}");
    let reasons: Vec<&str> = dropped.iter().map(|d| d.reason.as_str()).collect();
    assert!(reasons.iter().any(|r| r.contains("no base pose within 0.005 s") && r.contains("t = 0.15")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("out of order")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("lacks arm_joint")), "{reasons:?}");
}

#[test]
fn joint_base_needs_no_pose_and_ignores_unknown_joints() {
    let (u, p) = shipped("planar_rocket");
    let (_, ev) = solve(&u, &p);
    let mut s = FlatOutputStream::new(&ev, 0.005);
    assert!(!s.needs_base());
    let j = JointSample {
        stamp: 5,
        names: vec!["base_x".into(), "base_z".into(), "base_pitch".into(), "camera_tilt".into()],
        positions: vec![1.0, 2.0, 0.3, 9.0],
        tag: 7,
    };
    let e = s.push_joints(&ev, j);
    let StreamEvent::Output(y) = &e[0] else { panic!("{e:?}") };
    let want = ev.flat_output(&[1.0, 2.0, 0.3]).planar();
    assert_eq!((y.stamp, y.tag), (5, 7));
    assert!((y.position[0] - want.t[0]).abs() < 1e-15 && (y.position[2] - want.t[1]).abs() < 1e-15);
}
