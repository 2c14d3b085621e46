//! Bench binary (`cargo bench --bench services`): the node-side time of one `~/to_flat_output`
//! call with a 100-configuration batch (planar aerial manipulator), without DDS: the request
//! decoded from its wire bytes in each service mapping (src/ros/rpc.rs), answered
//! (src/ros/service.rs) and the reply encoded. The DDS round trips, from rclpy (Fast DDS) and from
//! Cyclone DDS Python, are measured by tests/ros/bench_services.sh.
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::ros::msgs::*;
use geoflat::ros::rpc::{CycloneHeader, Payload, RawRequest, decode_request, encode_reply};
use geoflat::ros::service::Served;
use geoflat::section::Solver;
use rustdds::rpc::SampleIdentity;
use rustdds::{GUID, RepresentationIdentifier, SequenceNumber, bytes::Bytes};
use std::time::Instant;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

fn cdr<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut b = Vec::new();
    rustdds::serialization::to_writer_with_rep_id(&mut b, v, RepresentationIdentifier::CDR_LE).expect("CDR");
    b
}

fn main() {
    let name = "planar_aerial_manipulator";
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).expect("run from the repository root");
    let pr = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    let bundle = build_bundle(&urdf, &pr).unwrap();
    let section = Solver::new(&bundle, &pr.solver).unwrap().solve(&mut |_| {}).unwrap();
    let served = Served::new(1, FlatOutputMap::new(&bundle, &pr, &urdf, section), "world");
    // 100 configurations spread over the shape space and the plane
    let req = ToFlatOutputRequest {
        configurations: (0..100).map(|k| JointState { name: vec!["arm_joint".into()], position: vec![-3.0 + 0.06 * k as f64], ..Default::default() }).collect(),
        base_poses: (0..100)
            .map(|k| Pose { position: Point { x: 0.1 * k as f64, y: 0.0, z: -0.05 * k as f64 }, orientation: Quaternion::about_y(0.03 * k as f64) })
            .collect(),
    };
    let body = cdr(&req);
    let mut cyclone = cdr(&CycloneHeader { client: 0x0110_2233_4455_6677, sequence: 1 });
    cyclone.extend_from_slice(&body);
    let fast_writer = GUID::from_bytes([0x01, 0x0f, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 0, 0, 1, 0x03]);
    let fast_reader = GUID::from_bytes([0x01, 0x0f, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 0, 0, 2, 0x04]);
    let cases = [
        (
            "Cyclone",
            RawRequest {
                payload: Payload { bytes: Bytes::from(cyclone), encoding: RepresentationIdentifier::CDR_LE },
                writer: GUID::from_bytes([0x01, 0x10, 9, 9, 9, 9, 9, 9, 9, 9, 9, 9, 0, 0, 1, 0x03]),
                sequence_number: SequenceNumber::from(1i64),
                related: None,
            },
        ),
        (
            "Fast DDS",
            RawRequest {
                payload: Payload { bytes: Bytes::from(body), encoding: RepresentationIdentifier::CDR_LE },
                writer: fast_writer,
                sequence_number: SequenceNumber::from(1i64),
                related: Some(SampleIdentity { writer_guid: fast_reader, sequence_number: SequenceNumber::UNKNOWN }),
            },
        ),
    ];
    for (mapping, raw) in &cases {
        let mut decode = Vec::new();
        let mut answer = Vec::new();
        let mut total = Vec::new();
        for _ in 0..2000 {
            let t0 = Instant::now();
            let (m, r) = decode_request::<ToFlatOutputRequest>(raw).expect("decodes");
            let t1 = Instant::now();
            let resp = served.to_flat_output(&r);
            let t2 = Instant::now();
            let (p, _) = encode_reply(&m, &resp).expect("encodes");
            let t3 = Instant::now();
            assert!(resp.success && resp.flat_outputs.len() == 100 && !p.bytes.is_empty(), "{}", resp.message);
            decode.push((t1 - t0).as_secs_f64() * 1e3);
            answer.push((t2 - t1).as_secs_f64() * 1e3);
            total.push((t3 - t0).as_secs_f64() * 1e3);
        }
        println!(
            "services {mapping}: to_flat_output, 100 configurations, node side (decode + answer + encode): median {:.3} ms, p99 {:.3} ms (decode {:.3}, answer {:.3})",
            percentile(&mut total.clone(), 0.5),
            percentile(&mut total, 0.99),
            percentile(&mut decode, 0.5),
            percentile(&mut answer, 0.5)
        );
    }
}
