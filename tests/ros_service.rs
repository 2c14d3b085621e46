//! The node's answers as pure functions of a map snapshot (the DDS side is tested against Cyclone
//! DDS in tests/ros_node.rs): agreement with the library, refusals with messages.
mod common;
use common::*;
use geoflat::lift::{FlatSample, LiftOptions, Lifter};
use geoflat::ros::msgs::*;
use geoflat::ros::service::Served;

fn shipped(name: &str) -> (String, String) {
    (std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap(), std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap())
}

fn am() -> Served {
    let (u, p) = shipped("planar_aerial_manipulator");
    let (map, _) = solve(&u, &p);
    Served::new(3, map, "world")
}

fn config(names: &[&str], pos: &[f64]) -> JointState {
    JointState { name: names.iter().map(|s| s.to_string()).collect(), position: pos.to_vec(), ..Default::default() }
}

fn base(x: f64, z: f64, a: f64) -> Pose {
    Pose { position: Point { x, y: 0.0, z }, orientation: Quaternion::about_y(a) }
}

#[test]
fn to_flat_output_agrees_with_the_evaluator_and_refuses_bad_configurations() {
    let s = am();
    let ev = s.map.evaluator().unwrap();
    let mut rng = Lcg(4);
    let mut req = ToFlatOutputRequest::default();
    for _ in 0..100 {
        req.configurations.push(config(&["arm_joint"], &[3.0 * rng.next()]));
        req.base_poses.push(base(rng.next(), rng.next(), 3.0 * rng.next()));
    }
    let r = s.to_flat_output(&req);
    assert!(r.success, "{}", r.message);
    assert_eq!((r.robot.as_str(), r.generation, r.frame_id.as_str()), ("planar_aerial_manipulator", 3, "world"));
    for (i, p) in r.flat_outputs.iter().enumerate() {
        let b = req.base_poses[i];
        let a = 2.0 * b.orientation.y.atan2(b.orientation.w);
        let y = ev.flat_output(&[b.position.x, b.position.z, a, req.configurations[i].position[0]]).planar();
        assert!((p.position.x - y.t[0]).abs() < 1e-12 && (p.position.z - y.t[1]).abs() < 1e-12);
        assert!(
            (2.0 * p.orientation.y.atan2(p.orientation.w) - y.angle).abs() < 1e-9
                || (geoflat::real::wrap_angle(2.0 * p.orientation.y.atan2(p.orientation.w) - y.angle)).abs() < 1e-9
        );
    }
    let refuse = |req: &ToFlatOutputRequest, needle: &str| {
        let r = s.to_flat_output(req);
        assert!(!r.success && r.message.contains(needle), "expected '{needle}': {}", r.message);
    };
    let one = |c: JointState, b: Vec<Pose>| ToFlatOutputRequest { configurations: vec![c], base_poses: b };
    refuse(&one(config(&["elbow"], &[0.1]), vec![base(0.0, 0.0, 0.0)]), "unknown joint 'elbow'");
    refuse(&one(config(&[], &[]), vec![base(0.0, 0.0, 0.0)]), "missing joint position(s): arm_joint");
    refuse(&one(config(&["arm_joint"], &[0.1, 0.2]), vec![base(0.0, 0.0, 0.0)]), "1 joint names but 2 positions");
    refuse(&one(config(&["arm_joint"], &[f64::NAN]), vec![base(0.0, 0.0, 0.0)]), "not finite");
    refuse(&one(config(&["arm_joint"], &[0.1]), vec![]), "base_poses needs one pose per configuration");
    let mut tilted = base(0.0, 0.0, 0.0);
    tilted.orientation = Quaternion { x: 0.2, y: 0.0, z: 0.0, w: 1.0 };
    refuse(&one(config(&["arm_joint"], &[0.1]), vec![tilted]), "not a rotation about +y");
}

#[test]
fn lift_agrees_with_the_library_and_flags_bad_points() {
    let s = am();
    let ev = s.map.evaluator().unwrap();
    let mut req = LiftTrajectoryRequest::default();
    let mut samples = Vec::new();
    for k in 0..40 {
        let t = k as f64 * 0.05;
        let d = [
            [0.3 * t, 1.0 + 0.1 * t.sin(), 0.2 * t.sin()],
            [0.3, 0.1 * t.cos(), 0.2 * t.cos()],
            [0.0, -0.1 * t.sin(), -0.2 * t.sin()],
            [0.0, -0.1 * t.cos(), -0.2 * t.cos()],
            [0.0, 0.1 * t.sin(), 0.2 * t.sin()],
        ];
        samples.push(FlatSample::from_derivatives(t, &d));
        req.trajectory.points.push(MultiDofJointTrajectoryPoint {
            transforms: vec![Transform { translation: Vector3 { x: d[0][0], y: 0.0, z: d[0][1] }, rotation: Quaternion::about_y(d[0][2]) }],
            velocities: vec![Twist::planar(d[1])],
            accelerations: vec![Twist::planar(d[2])],
            time_from_start: Time::from_secs(t),
        });
        req.jerks.push(Twist::planar(d[3]));
        req.snaps.push(Twist::planar(d[4]));
    }
    let r = s.lift_trajectory(&req);
    assert!(r.success, "{}", r.message);
    assert_eq!(r.input_names, ["thrust[0]", "body_torque[0]", "arm[0]"]);
    assert_eq!(r.joint_trajectory.joint_names, ["arm_joint"]);
    let lib = Lifter::new(&ev, LiftOptions::default()).unwrap().lift(&samples, None);
    for (k, l) in lib.iter().enumerate() {
        let st = l.state.as_ref().unwrap();
        assert!(r.points[k].ok && l.ok());
        assert!((r.joint_trajectory.points[k].positions[0] - st.q[3]).abs() < 1e-12);
        assert!((r.joint_trajectory.points[k].accelerations[0] - st.qdd[3]).abs() < 1e-9);
        assert!((r.base_trajectory.points[k].transforms[0].translation.x - st.q[0]).abs() < 1e-12);
        for (a, b) in r.points[k].inputs.iter().zip(&st.inputs) {
            assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()));
        }
    }
    // Point-level problems flag the point; request-level ones refuse.
    let mut bad = req.clone();
    bad.trajectory.points[5].transforms[0].translation.x = f64::NAN;
    bad.trajectory.points[9].time_from_start = Time::from_secs(0.1);
    bad.trajectory.points[12].velocities[0].linear.z = f64::INFINITY;
    let r = s.lift_trajectory(&bad);
    assert!(r.success);
    for (k, p) in r.points.iter().enumerate() {
        match k {
            5 => assert!(!p.ok && p.message.contains("not finite"), "{}", p.message),
            9 => assert!(!p.ok && p.message.contains("increasing time"), "{}", p.message),
            12 => assert!(!p.ok && p.message.contains("velocity is not finite"), "{}", p.message),
            _ => assert!(p.ok, "{k}: {}", p.message),
        }
    }
    let mut bad = req.clone();
    bad.jerks.pop();
    let r = s.lift_trajectory(&bad);
    assert!(!r.success && r.message.contains("jerks has 39 entries"), "{}", r.message);
    let mut bad = req.clone();
    bad.seed = config(&["wrist"], &[0.0]);
    let r = s.lift_trajectory(&bad);
    assert!(!r.success && r.message.contains("unknown joint 'wrist'"), "{}", r.message);
}

#[test]
fn a_robot_without_a_flat_output_is_published_and_refused() {
    let (u, p) = shipped("cartpole");
    let (map, _) = solve(&u, &p);
    let s = Served::new(1, map, "world");
    let m = s.map_msg();
    assert_eq!(m.verdict, "none");
    assert!(!m.reason.is_empty());
    let r = s.to_flat_output(&ToFlatOutputRequest { configurations: vec![config(&["base_x", "pole_joint"], &[0.0, 0.1])], base_poses: vec![] });
    assert!(!r.success && r.message.contains("no geometric flat output"), "{}", r.message);
    let r = s.lift_trajectory(&LiftTrajectoryRequest::default());
    assert!(!r.success && r.message.contains("no geometric flat output"), "{}", r.message);
}

/// Requests decode as `Decoded`, never failing: a truncated payload, a count past the end or a
/// name of invalid UTF-8 becomes `Undecodable` with the decoder's reason; limits and the reply
/// size refuse with the limit named; the log limiter lets one line a second through.
#[test]
fn requests_always_decode_and_limits_refuse_by_name() {
    use geoflat::ros::service::{Decoded, Limits, LogLimiter, ServiceReply, admit, fit_reply, reply_bytes};
    use rustdds::RepresentationIdentifier as Rep;
    use rustdds::serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id};
    let req = ToFlatOutputRequest {
        configurations: (0..5).map(|k| config(&["arm_joint"], &[0.1 * k as f64])).collect(),
        base_poses: (0..5).map(|k| base(k as f64, 1.0, 0.2)).collect(),
    };
    let mut bytes = Vec::new();
    to_writer_with_rep_id(&mut bytes, &req, Rep::CDR_LE).unwrap();
    let decode = |b: &[u8]| deserialize_from_cdr_with_rep_id::<Decoded<ToFlatOutputRequest>>(b, Rep::CDR_LE).map(|(d, _)| d);
    assert_eq!(decode(&bytes).unwrap(), Decoded::Request(req.clone()));
    for cut in [0, 3, 4, 17, bytes.len() / 2, bytes.len() - 1] {
        match decode(&bytes[..cut]) {
            Ok(Decoded::Undecodable(e)) => assert!(e.contains("end of input"), "cut {cut}: {e}"),
            other => panic!("cut {cut}: {other:?}"),
        }
    }
    let mut huge = bytes.clone();
    huge[..4].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(decode(&huge), Ok(Decoded::Undecodable(_))));
    let mut bad = ToFlatOutputRequest { configurations: vec![config(&["arm_joinX"], &[0.0])], base_poses: vec![] };
    bad.configurations[0].header.frame_id.clear();
    let mut b = Vec::new();
    to_writer_with_rep_id(&mut b, &bad, Rep::CDR_LE).unwrap();
    let at = b.windows(9).position(|w| w == b"arm_joinX").unwrap();
    b[at + 8] = 0xff;
    match decode(&b) {
        Ok(Decoded::Undecodable(e)) => assert!(e.contains("UTF-8"), "{e}"),
        other => panic!("{other:?}"),
    }

    let small = Limits { max_batch: 4, max_lift_points: 3, max_reply_bytes: 200 };
    let r: Result<ToFlatOutputRequest, ToFlatOutputResponse> = admit(Decoded::Request(req.clone()), &small);
    let refusal = r.unwrap_err();
    assert!(!refusal.success && refusal.message.contains("max_batch = 4") && refusal.message.contains('5'), "{}", refusal.message);
    let r: Result<ToFlatOutputRequest, ToFlatOutputResponse> = admit(Decoded::Undecodable("unexpected end of input".into()), &small);
    assert_eq!(r.unwrap_err().message, "undecodable request: unexpected end of input");
    let lift = LiftTrajectoryRequest { jerks: vec![Default::default(); 4], ..Default::default() };
    let r: Result<LiftTrajectoryRequest, LiftTrajectoryResponse> = admit(Decoded::Request(lift), &small);
    assert!(r.unwrap_err().message.contains("max_lift_points = 3"));
    assert!(admit::<_, ToFlatOutputResponse>(Decoded::Request(req.clone()), &Limits::default()).is_ok());

    let resp = am().to_flat_output(&req);
    assert!(resp.success, "{}", resp.message);
    let mut wire = Vec::new();
    to_writer_with_rep_id(&mut wire, &resp, Rep::CDR_LE).unwrap();
    assert_eq!(reply_bytes(&resp).unwrap(), 4 + 16 + wire.len());
    assert_eq!(fit_reply(resp.clone(), &Limits { max_reply_bytes: 20 + wire.len(), ..small }), resp);
    let cut = fit_reply(resp.clone(), &small);
    assert!(!cut.success && cut.message.contains("max_reply_bytes = 200") && cut.message.contains(&format!("{}", 20 + wire.len())), "{}", cut.message);
    assert_eq!(ServiceReply::message(&cut), cut.message);

    let t0 = std::time::Instant::now();
    let mut log = LogLimiter::new(std::time::Duration::from_secs(1));
    assert_eq!(log.allow(t0), Some(0));
    for k in 1..=9 {
        assert_eq!(log.allow(t0 + std::time::Duration::from_millis(100 * k)), None);
    }
    assert_eq!(log.allow(t0 + std::time::Duration::from_millis(1001)), Some(9));
    assert_eq!(log.allow(t0 + std::time::Duration::from_millis(1500)), None);
}

mod payload_fuzz {
    //! Property (issue 13 item 6, the DDS request surface): any mutation of a valid request
    //! payload, decoded as the node decodes it, admitted under the limits and answered by the pure
    //! handlers, gives an answer (never a panic): the right answer, or success = false with a reason.
    use super::*;
    use geoflat::ros::service::{Decoded, Limits, admit, fit_reply};
    use proptest::prelude::*;
    use rustdds::RepresentationIdentifier as Rep;
    use rustdds::serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id};
    use std::sync::OnceLock;

    fn served() -> &'static Served {
        static S: OnceLock<Served> = OnceLock::new();
        S.get_or_init(am)
    }

    fn mutate(mut b: Vec<u8>, ops: &[(f64, u8, u8)]) -> Vec<u8> {
        for &(at, byte, op) in ops {
            if b.is_empty() {
                break;
            }
            let i = ((at * b.len() as f64) as usize).min(b.len() - 1);
            match op % 4 {
                0 => b[i] = byte,
                1 => b.truncate(i),
                2 => b.insert(i, byte),
                _ => b[i] ^= 1 << (byte % 8),
            }
        }
        b
    }

    /// `req` encoded, mutated by `ops`, decoded as the node decodes requests, admitted under the
    /// default limits and answered by `handler` (or refused).
    fn answer_mutated<Req, Resp>(req: &Req, ops: &[(f64, u8, u8)], handler: impl Fn(&Req) -> Resp) -> Resp
    where
        Req: serde::Serialize + serde::de::DeserializeOwned + geoflat::ros::service::ServiceRequest,
        Resp: geoflat::ros::service::ServiceReply,
    {
        let limits = Limits::default();
        let mut bytes = Vec::new();
        to_writer_with_rep_id(&mut bytes, req, Rep::CDR_LE).unwrap();
        let b = mutate(bytes, ops);
        let d = deserialize_from_cdr_with_rep_id::<Decoded<Req>>(&b, Rep::CDR_LE).map(|(d, _)| d).unwrap_or_else(|e| Decoded::Undecodable(e.to_string()));
        match admit::<Req, Resp>(d, &limits) {
            Ok(r) => fit_reply(handler(&r), &limits),
            Err(refusal) => refusal,
        }
    }

    fn cases() -> u32 {
        std::env::var("GEOFLAT_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]
        #[test]
        fn mutated_requests_are_answered(n in 1usize..6, ops in prop::collection::vec((0.0..1.0f64, any::<u8>(), any::<u8>()), 1..5), lift in any::<bool>()) {
            let (success, message) = if lift {
                let traj = LiftTrajectoryRequest { jerks: vec![Default::default(); n], ..Default::default() };
                let r: LiftTrajectoryResponse = answer_mutated(&traj, &ops, |req| served().lift_trajectory(req));
                (r.success, r.message)
            } else {
                let req = ToFlatOutputRequest { configurations: (0..n).map(|k| config(&["arm_joint"], &[0.3 * k as f64])).collect(), base_poses: (0..n).map(|k| base(k as f64, 1.0, 0.2)).collect() };
                let r: ToFlatOutputResponse = answer_mutated(&req, &ops, |req| served().to_flat_output(req));
                prop_assert!(!r.success || r.flat_outputs.iter().all(|p| p.position.x.is_finite() && p.position.z.is_finite()));
                (r.success, r.message)
            };
            prop_assert!(success || !message.is_empty(), "a refusal without a reason");
        }
    }
}
