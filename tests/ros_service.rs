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

mod spatial {
    //! The services, the map message and the live stream on a spatial robot (issue 10): the shipped
    //! tilt-limited aerial manipulator (G = SE(3), S = S¹ × [0.2, π − 0.2]) solved at 4 elements,
    //! against the library (`Evaluator::evaluate`, which `geoflat eval` prints, and
    //! `Lifter::lift_motions`, which `geoflat lift` runs) and, for the base's world-frame motion and
    //! the round trip, against nalgebra directly.
    use super::*;
    use geoflat::lift::MotionSample;
    use geoflat::map::ConfigurationInput;
    use geoflat::stream::{BaseSample, FlatOutputStream, JointSample, StreamEvent};
    use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};
    use std::sync::OnceLock;

    pub fn served() -> &'static Served {
        static S: OnceLock<Served> = OnceLock::new();
        S.get_or_init(|| {
            let (u, p) = shipped("spatial_aerial_manipulator_tilt_limited");
            let (map, _) = solve(&u, &p.replace("elements: 8", "elements: 4"));
            Served::new(2, map, "world")
        })
    }

    fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
        Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
    }

    fn pose(p: [f64; 3], q: &UnitQuaternion<f64>) -> Pose {
        Pose { position: Point::from_array(p), orientation: quat(q) }
    }

    /// A random attitude (any axis, up to 1.2 rad), position and shape inside S.
    fn random_configuration(rng: &mut Lcg) -> (Pose, [f64; 2]) {
        let q = UnitQuaternion::from_scaled_axis(V3::new(rng.next(), rng.next(), rng.next()) * 0.7);
        (pose([2.0 * rng.next(), 2.0 * rng.next(), 1.0 + rng.next()], &q), [3.0 * rng.next(), std::f64::consts::FRAC_PI_2 + 1.2 * rng.next()])
    }

    #[test]
    fn the_map_message_carries_the_shape_space_winding_and_singular_set() {
        let s = served();
        let m = s.map_msg();
        assert_eq!((m.group.as_str(), m.verdict.as_str(), m.shape_dimension), ("SE3", "flat", 2));
        assert_eq!(m.shape_joints, ["pan_joint", "tilt_joint"]);
        assert_eq!(m.coordinates[..7], ["free_flyer_x", "free_flyer_y", "free_flyer_z", "free_flyer_qx", "free_flyer_qy", "free_flyer_qz", "free_flyer_qw"]);
        assert_eq!((&m.winding_turns, m.winding_axis), (&s.map.section.winding.turns, s.map.section.winding.axis));
        assert_eq!(m.winding_turns.len(), 2);
        assert!((m.winding_axis.iter().map(|a| a * a).sum::<f64>() - 1.0).abs() < 1e-12, "{:?}", m.winding_axis);
        assert!(m.singular_fraction == 0.0 && m.singular_points.is_empty() && m.singular_min_regularity_elsewhere.is_nan());
        assert!(m.min_regularity >= 0.1, "{}", m.min_regularity);
        // flat_except: the T² robot's singular set, flattened (2 values per point)
        let (u, p) = shipped("spatial_aerial_manipulator");
        let (map, _) = solve(&u, &p.replace("elements: 8", "elements: 4"));
        let set = map.section.verdict.singular_set.clone().expect("the T² robot has a singular set");
        let winding = map.section.winding.clone();
        let served = Served::new(1, map, "world");
        // to_flat_output refuses a configuration inside the singular set, naming it; serves one
        // well inside the regular region (pan 1, tilt 1.5).
        let identity = pose([0.0, 0.0, 1.0], &UnitQuaternion::identity());
        let at = |sh: &[f64]| ToFlatOutputRequest { configurations: vec![config(&["pan_joint", "tilt_joint"], sh)], base_poses: vec![identity] };
        let r = served.to_flat_output(&at(&set.points[0].0));
        assert!(!r.success && r.message.contains("configuration 0") && r.message.contains("singular"), "{}", r.message);
        let r = served.to_flat_output(&at(&[1.0, 1.5]));
        assert!(r.success && r.flat_outputs.len() == 1, "{}", r.message);
        let m = served.map_msg();
        assert_eq!(m.verdict, "flat_except");
        assert_eq!((&m.winding_turns, m.winding_axis), (&winding.turns, winding.axis));
        assert_eq!(m.singular_fraction, set.fraction);
        assert!(m.singular_fraction > 0.0 && m.singular_fraction <= 0.05, "{}", m.singular_fraction);
        assert_eq!(m.singular_points.len(), 2 * set.points.len());
        assert_eq!(m.singular_points[2..4], set.points[1].0[..]);
        assert_eq!(
            (m.singular_min_regularity_elsewhere, m.singular_median_regularity_elsewhere),
            (set.min_regularity_elsewhere, set.median_regularity_elsewhere)
        );
        // the message round-trips through CDR with the fixed float64[3]
        use rustdds::RepresentationIdentifier as Rep;
        let mut b = Vec::new();
        rustdds::serialization::to_writer_with_rep_id(&mut b, &m, Rep::CDR_LE).unwrap();
        let (back, _) = rustdds::serialization::deserialize_from_cdr_with_rep_id::<FlatOutputMapMsg>(&b, Rep::CDR_LE).unwrap();
        assert_eq!((back.winding_axis, back.singular_points.len(), back.shape_dimension), (m.winding_axis, m.singular_points.len(), 2));
    }

    #[test]
    fn to_flat_output_gives_full_poses_equal_to_eval_and_refuses_bad_quaternions() {
        let s = served();
        let ev = s.map.evaluator().unwrap();
        let mut rng = Lcg(11);
        let mut req = ToFlatOutputRequest::default();
        for _ in 0..50 {
            let (b, sh) = random_configuration(&mut rng);
            req.configurations.push(config(&["tilt_joint", "pan_joint"], &[sh[1], sh[0]]));
            req.base_poses.push(b);
        }
        let r = s.to_flat_output(&req);
        assert!(r.success, "{}", r.message);
        let mut worst: f64 = 0.0;
        for (i, p) in r.flat_outputs.iter().enumerate() {
            let c = &req.configurations[i];
            let input = ConfigurationInput {
                base: Some(req.base_poses[i].into()),
                joints: c.name.iter().cloned().zip(c.position.iter().copied()).collect(),
                ..Default::default()
            };
            let e = ev.evaluate(&input).unwrap();
            let (a, b) = (UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)), {
                let o = e.orientation;
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[3], o[0], o[1], o[2]))
            });
            worst = worst.max((V3::from(p.position.to_array()) - V3::from(e.position)).amax()).max(a.angle_to(&b));
        }
        assert!(worst <= 1e-12, "{worst:e}");
        // a spatial flat output leaves the x–z plane
        assert!(r.flat_outputs.iter().any(|p| p.position.y.abs() > 0.1));
        let refuse = |b: Pose, needle: &str| {
            let r = s.to_flat_output(&ToFlatOutputRequest { configurations: vec![config(&["pan_joint", "tilt_joint"], &[0.1, 1.0])], base_poses: vec![b] });
            assert!(!r.success && r.message.contains(needle) && r.message.contains("configuration 0"), "expected '{needle}': {}", r.message);
        };
        let mut b = req.base_poses[0];
        b.orientation.w *= 1.01;
        refuse(b, "a unit quaternion is required");
        b.orientation = Quaternion { x: f64::NAN, y: 0.0, z: 0.0, w: 1.0 };
        refuse(b, "not finite");
        // a tilted (non-planar) orientation is fine here; a unit quaternion within 1e-3 is normalized
        let mut b = req.base_poses[0];
        b.orientation = Quaternion { x: b.orientation.x * 1.0005, y: b.orientation.y * 1.0005, z: b.orientation.z * 1.0005, w: b.orientation.w * 1.0005 };
        let one = ToFlatOutputRequest { configurations: vec![req.configurations[0].clone()], base_poses: vec![b] };
        let r = s.to_flat_output(&one);
        assert!(r.success && (r.flat_outputs[0].position.x - s.to_flat_output(&req).flat_outputs[0].position.x).abs() < 1e-12, "{}", r.message);
    }

    /// Hover with yaw: the flat output of a level configuration at rest, translated along a smooth
    /// 3-D curve and turned about world z: (position and 4 derivatives, orientation, ω and 3
    /// derivatives) at t.
    pub fn hover_yaw(y0: &geoflat::lie::Motion<f64>, t: f64) -> ([V3<f64>; 5], Matrix3<f64>, [V3<f64>; 4]) {
        let w = [1.1, 0.9, 1.3];
        let a = [0.05, 0.04, 0.03];
        let ph = [0.0, 0.3, 0.6];
        let pos: [V3<f64>; 5] = std::array::from_fn(|k| {
            V3::from_fn(|i, _| {
                let (s, c) = (w[i] * t + ph[i]).sin_cos();
                let d = [s, c, -s, -c][k % 4];
                if k == 0 { y0.t[i] + a[i] * (s - ph[i].sin()) } else { a[i] * w[i].powi(k as i32) * d }
            })
        });
        // θ = 0.2 sin(0.7 t): ω = θ' e_z
        let (aw, ww) = (0.2, 0.7);
        let th: [f64; 5] = std::array::from_fn(|k| {
            let (s, c) = (ww * t).sin_cos();
            aw * ww.powi(k as i32) * [s, c, -s, -c][k % 4]
        });
        let r = *nalgebra::Rotation3::from_axis_angle(&V3::z_axis(), th[0]).matrix() * y0.r;
        (pos, r, std::array::from_fn(|k| V3::new(0.0, 0.0, th[k + 1])))
    }

    fn twist(l: V3<f64>, a: V3<f64>) -> Twist {
        Twist { linear: Point::from_array(l.into()), angular: Point::from_array(a.into()) }
    }

    /// The request of `hover_yaw` at `n` points, 20 ms apart, and the library's samples.
    pub fn hover_request(y0: &geoflat::lie::Motion<f64>, n: usize) -> (LiftTrajectoryRequest, Vec<MotionSample>) {
        let mut req = LiftTrajectoryRequest::default();
        let mut samples = Vec::new();
        for k in 0..n {
            let t = 0.02 * k as f64;
            let (p, r, w) = hover_yaw(y0, t);
            samples.push(MotionSample::from_world_derivatives(t, &p, &r, &w));
            let q = UnitQuaternion::from_matrix(&r);
            req.trajectory.points.push(MultiDofJointTrajectoryPoint {
                transforms: vec![Transform { translation: Point::from_array(p[0].into()), rotation: quat(&q) }],
                velocities: vec![twist(p[1], w[0])],
                accelerations: vec![twist(p[2], w[1])],
                time_from_start: Time::from_nanos(20_000_000 * k as i64),
            });
            req.jerks.push(twist(p[3], w[2]));
            req.snaps.push(twist(p[4], w[3]));
        }
        (req, samples)
    }

    #[test]
    fn lift_trajectory_returns_the_full_motion_equal_to_the_library_and_flags_bad_points() {
        let s = served();
        let ev = s.map.evaluator().unwrap();
        let m = &ev.bundle.model;
        // the flat output of a level hover at pan 0.4, tilt 1.2
        let mut q0 = vec![0.0; m.nq()];
        (q0[2], q0[6], q0[7], q0[8]) = (1.0, 1.0, 0.4, 1.2);
        let y0 = ev.flat_output(&q0);
        let (mut req, samples) = hover_request(&y0, 50);
        req.seed = config(&["pan_joint", "tilt_joint"], &[0.4, 1.2]);
        let r = s.lift_trajectory(&req);
        assert!(r.success, "{}", r.message);
        assert_eq!(r.input_names, ["thrust[0]", "body_torque[0]", "body_torque[1]", "body_torque[2]", "pan[0]", "tilt[0]"]);
        assert_eq!(r.joint_trajectory.joint_names, ["pan_joint", "tilt_joint"]);
        assert_eq!(r.base_trajectory.joint_names, ["base_link"]);
        let lib = Lifter::new(&ev, LiftOptions::default()).unwrap().lift_motions(&samples, Some(vec![0.4, 1.2]));
        let (mut worst_lib, mut worst_trip, mut worst_twist) = (0.0f64, 0.0f64, 0.0f64);
        for (k, l) in lib.iter().enumerate() {
            let st = l.state.as_ref().unwrap();
            assert!(r.points[k].ok && l.ok(), "{k}: {}", r.points[k].message);
            let jp = &r.joint_trajectory.points[k];
            for (i, c) in [7usize, 8].into_iter().enumerate() {
                worst_lib = worst_lib
                    .max((jp.positions[i] - st.q[c]).abs())
                    .max((jp.velocities[i] - st.qd[c - 1]).abs())
                    .max((jp.accelerations[i] - st.qdd[c - 1]).abs());
            }
            for (a, b) in r.points[k].inputs.iter().zip(&st.inputs) {
                worst_lib = worst_lib.max((a - b).abs() / (1.0 + b.abs()));
            }
            // the base in the world frame: R v_body, R ω_body, R (v̇ + ω × v), by nalgebra
            let bp = &r.base_trajectory.points[k];
            let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(st.q[6], st.q[3], st.q[4], st.q[5]));
            let tr = bp.transforms[0];
            worst_lib = worst_lib.max((V3::from(tr.translation.to_array()) - V3::new(st.q[0], st.q[1], st.q[2])).amax());
            let (v, w) = (V3::new(st.qd[0], st.qd[1], st.qd[2]), V3::new(st.qd[3], st.qd[4], st.qd[5]));
            let (dv, dw) = (V3::new(st.qdd[0], st.qdd[1], st.qdd[2]), V3::new(st.qdd[3], st.qdd[4], st.qdd[5]));
            let (bv, ba) = (bp.velocities[0], bp.accelerations[0]);
            worst_twist = worst_twist
                .max((V3::from(bv.linear.to_array()) - rot * v).amax())
                .max((V3::from(bv.angular.to_array()) - rot * w).amax())
                .max((V3::from(ba.linear.to_array()) - rot * (dv + w.cross(&v))).amax())
                .max((V3::from(ba.angular.to_array()) - rot * dw).amax());
            // round trip: the lifted configuration's flat output is the requested pose
            let mut q = vec![tr.translation.x, tr.translation.y, tr.translation.z, tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w];
            q.extend_from_slice(&jp.positions);
            let y = ev.flat_output(&q);
            let (p, rr, _) = hover_yaw(&y0, 0.02 * k as f64);
            worst_trip = worst_trip.max((y.t - p[0]).amax()).max((y.r - rr).amax());
        }
        println!("spatial lift service: vs library {worst_lib:.1e}, base world twist {worst_twist:.1e}, round trip {worst_trip:.1e}");
        assert!(worst_lib <= 1e-9, "{worst_lib:e}");
        assert!(worst_twist <= 1e-12, "{worst_twist:e}");
        assert!(worst_trip <= 1e-9, "{worst_trip:e}");
        // the base's world velocity is the derivative of its position (central differences, 20 ms)
        let bx = |k: usize| V3::from(r.base_trajectory.points[k].transforms[0].translation.to_array());
        let fd = (bx(21) - bx(19)) / 0.04;
        let v = V3::from(r.base_trajectory.points[20].velocities[0].linear.to_array());
        assert!((fd - v).amax() < 1e-3 * (1.0 + v.amax()), "{fd} vs {v}");
        // the shape moved, and the yaw turned the base
        let pans: Vec<f64> = r.joint_trajectory.points.iter().map(|p| p.positions[0]).collect();
        assert!(pans.iter().any(|p| (p - pans[0]).abs() > 1e-3));
        // point-level problems flag the point only
        let mut bad = req.clone();
        bad.trajectory.points[5].transforms[0].rotation.w *= 1.1;
        bad.trajectory.points[9].transforms[0].translation.y = f64::NAN;
        bad.trajectory.points[12].accelerations[0].angular.x = f64::NAN;
        bad.trajectory.points[15].velocities.clear();
        bad.trajectory.points[20].time_from_start = Time::from_secs(0.1);
        let r = s.lift_trajectory(&bad);
        assert!(r.success, "{}", r.message);
        for (k, p) in r.points.iter().enumerate() {
            match k {
                5 => assert!(!p.ok && p.message.contains("point 5") && p.message.contains("a unit quaternion is required"), "{}", p.message),
                9 => assert!(!p.ok && p.message.contains("point 9") && p.message.contains("not finite"), "{}", p.message),
                12 => assert!(!p.ok && p.message.contains("point 12: acceleration is not finite"), "{}", p.message),
                15 => assert!(!p.ok && p.message.contains("velocity is missing") && p.message.contains("no spline in 3-D"), "{}", p.message),
                20 => assert!(!p.ok && p.message.contains("increasing time"), "{}", p.message),
                _ => assert!(p.ok, "{k}: {}", p.message),
            }
            assert_eq!(r.joint_trajectory.points[k].positions.is_empty(), [5, 9, 12, 15, 20].contains(&k), "{k}");
        }
    }

    #[test]
    fn the_live_stream_pairs_joint_states_with_3d_base_poses_and_equals_eval() {
        let s = served();
        let ev = s.map.evaluator().unwrap();
        let mut stream = FlatOutputStream::new(&ev, 0.005);
        assert!(stream.needs_base());
        let mut rng = Lcg(5);
        let mut expected = Vec::new();
        let mut events = Vec::new();
        for k in 0..30i64 {
            let (b, sh) = random_configuration(&mut rng);
            let stamp = 1_000_000_000 + 10_000_000 * k;
            let bs = BaseSample { stamp: stamp + 1_000_000, position: b.position.to_array(), orientation: b.orientation.to_array() };
            events.extend(stream.push_base(&ev, bs));
            events.extend(stream.push_joints(
                &ev,
                JointSample { stamp, names: vec!["camera".into(), "tilt_joint".into(), "pan_joint".into()], positions: vec![9.0, sh[1], sh[0]], tag: k as u64 },
            ));
            let input = ConfigurationInput {
                base: Some(b.into()),
                joints: [("pan_joint".to_string(), sh[0]), ("tilt_joint".to_string(), sh[1])].into(),
                ..Default::default()
            };
            expected.push(ev.evaluate(&input).unwrap());
        }
        // a non-unit base quaternion drops that joint state with the reason
        let bad = BaseSample { stamp: 2_000_000_000, position: [0.0; 3], orientation: [0.0, 0.0, 0.5, 0.5] };
        events.extend(stream.push_base(&ev, bad));
        events.extend(
            stream.push_joints(
                &ev,
                JointSample { stamp: 2_000_000_000, names: vec!["pan_joint".into(), "tilt_joint".into()], positions: vec![0.0, 1.0], tag: 99 },
            ),
        );
        events.extend(stream.flush(&ev));
        let outputs: Vec<_> = events.iter().filter_map(|e| if let StreamEvent::Output(y) = e { Some(*y) } else { None }).collect();
        let dropped: Vec<_> = events.iter().filter_map(|e| if let StreamEvent::Dropped(d) = e { Some(d.reason.clone()) } else { None }).collect();
        assert_eq!(outputs.len(), 30);
        assert!(dropped.len() == 1 && dropped[0].contains("a unit quaternion is required"), "{dropped:?}");
        for (y, e) in outputs.iter().zip(&expected) {
            assert_eq!((y.position, y.orientation), (e.position, e.orientation));
        }
        // /tf carries the same full pose
        let (p, tf) = flat_output_messages(&outputs[3], "world", "flat_output");
        assert_eq!(tf.transforms[0].transform.rotation, p.pose.orientation);
        assert_eq!(p.pose.position.to_array(), expected[3].position);
    }
}
