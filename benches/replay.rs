//! Bench binary (`cargo bench --bench replay`): offline replay of a bag with 100 000 joint-state
//! messages (planar rocket, 1 kHz, MCAP), from reading to flat outputs; and writing them out.
use geoflat::bag::{BagReader, BagWriter};
use geoflat::problem::Problem;
use geoflat::replay::{ReplayOptions, replay, write_bag};
use geoflat::ros::msgs::{Header, JointState, StringMsg, Time};
use std::time::Instant;

const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

fn main() {
    let urdf = std::fs::read_to_string("robots/planar_rocket.urdf").expect("run from the repository root");
    let problem = Problem::parse(&std::fs::read_to_string("robots/planar_rocket.yaml").unwrap()).unwrap();
    let dir = std::env::temp_dir().join(format!("geoflat-bench-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let n = 100_000u64;
    let t0 = 1_781_222_400_000_000_000u64;
    let bag = dir.join("in");
    let mut w = BagWriter::create(&bag).unwrap();
    let d = w.add_topic("/robot_description", "std_msgs/msg/String", "string data\n").unwrap();
    let j = w.add_topic("/joint_states", "sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
    w.write_msg(d, t0, &StringMsg { data: urdf.clone() }).unwrap();
    for k in 0..n {
        let t = k as f64 * 1e-3;
        let ns = t0 + k * 1_000_000;
        let msg = JointState {
            header: Header { stamp: Time::from_nanos(ns as i64), frame_id: String::new() },
            name: vec!["base_x".into(), "base_z".into(), "base_pitch".into()],
            position: vec![t.sin(), 0.5 * t, 0.3 * (2.0 * t).sin()],
            ..Default::default()
        };
        w.write_msg(j, ns + 500_000, &msg).unwrap();
    }
    w.finish().unwrap();
    let reader = BagReader::open(&bag).unwrap();
    let opts = ReplayOptions::default();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..5 {
        let t = Instant::now();
        let mut solve_ms = 0.0;
        let mut started = None;
        let r = replay(&reader, None, &problem, &opts, &mut |p| match p {
            geoflat::replay::ReplayProgress::Solving { .. } => started = Some(Instant::now()),
            geoflat::replay::ReplayProgress::Streaming { done: 0, .. } => {
                if let Some(s) = started.take() {
                    solve_ms = s.elapsed().as_secs_f64() * 1e3;
                }
            }
            _ => {}
        })
        .unwrap();
        times.push((t.elapsed().as_secs_f64() * 1e3, solve_ms));
        last = Some(r);
    }
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (total, solve) = times[times.len() / 2];
    let r = last.unwrap();
    println!("replay 100k joint states (planar rocket): median {total:.0} ms total, of which solve {solve:.0} ms; {} flat outputs", r.outputs.len());
    let t = Instant::now();
    write_bag(&dir.join("out"), &r, &opts).unwrap();
    println!("write 100k PoseStamped + 100k TFMessage (MCAP): {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    let _ = std::fs::remove_dir_all(&dir);
}
