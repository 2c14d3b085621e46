//! rosbag2 I/O (`geoflat::bag`) against the Python `rosbags` package: bags that rosbags writes
//! (MCAP and sqlite3) read back exactly; bags that BagWriter writes are read by rosbags exactly;
//! damaged input reads what is intact and warns, or fails with an error naming the file.
//! Needs GEOFLAT_PYTHON (a Python with `rosbags`, set by .ci/test); without it the tests that
//! need Python fail unless GEOFLAT_SKIP_BAGS=1 says to skip them.

use geoflat::bag::{self, BagError, BagReader, BagWriter, Qos, Storage, TopicInfo, schemas};
use geoflat::ros::msgs::{
    Covariance, Header, JointState, Odometry, Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, StringMsg, TfMessage, Time, Transform,
    TransformStamped, Twist, TwistWithCovariance, Vector3,
};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python with rosbags, or None when GEOFLAT_SKIP_BAGS=1 (never silently).
fn python() -> Option<String> {
    match std::env::var("GEOFLAT_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            if std::env::var("GEOFLAT_SKIP_BAGS").as_deref() == Ok("1") {
                eprintln!("skipped: GEOFLAT_SKIP_BAGS=1 (no Python with rosbags)");
                return None;
            }
            panic!(
                "GEOFLAT_PYTHON (a Python with the `rosbags` package) is not set: run `bash .ci/setup` and the \
                 README's test command, or set GEOFLAT_SKIP_BAGS=1 to skip the bag tests"
            );
        }
    }
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bags").join(name)
}

fn run_py(py: &str, args: &[&str]) -> String {
    let out = Command::new(py).args(args).output().unwrap_or_else(|e| panic!("cannot run {py}: {e}"));
    assert!(out.status.success(), "{py} {args:?} failed:\n{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// A fresh, not yet existing directory path for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("geoflat-bag-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
enum Msg {
    Str(StringMsg),
    Joint(JointState),
    Odom(Odometry),
    Pose(PoseStamped),
}

impl Msg {
    fn json(&self) -> Value {
        match self {
            Msg::Str(m) => serde_json::to_value(m),
            Msg::Joint(m) => serde_json::to_value(m),
            Msg::Odom(m) => serde_json::to_value(m),
            Msg::Pose(m) => serde_json::to_value(m),
        }
        .unwrap()
    }
    /// Decodes `data` as this message's type.
    fn decode_like(&self, data: &[u8]) -> Msg {
        match self {
            Msg::Str(_) => Msg::Str(bag::decode(data).unwrap()),
            Msg::Joint(_) => Msg::Joint(bag::decode(data).unwrap()),
            Msg::Odom(_) => Msg::Odom(bag::decode(data).unwrap()),
            Msg::Pose(_) => Msg::Pose(bag::decode(data).unwrap()),
        }
    }
}

const TOPICS: [(&str, &str); 4] = [
    ("/robot_description", "std_msgs/msg/String"),
    ("/joint_states", "sensor_msgs/msg/JointState"),
    ("/odom", "nav_msgs/msg/Odometry"),
    ("/goal_pose", "geometry_msgs/msg/PoseStamped"),
];

const T0: u64 = 1_700_000_000_123_456_789;

fn stamp(t: u64) -> Time {
    Time { sec: (t / 1_000_000_000) as i32, nanosec: (t % 1_000_000_000) as u32 }
}

fn urdf() -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"bot \u{e9}\u{2713}\">\n");
    for i in 0..200 {
        s += &format!("  <link name=\"l{i}\"><inertial><mass value=\"{}\"/></inertial></link>\n", 0.1 * i as f64);
    }
    s + "</robot>\n"
}

/// Floats that CDR and JSON must carry bit for bit.
const TRICKY: [f64; 8] = [0.1, -0.0, 1e-300, 5e-324, 1.7976931348623157e308, std::f64::consts::PI, -2.5, 123456789.125];

/// The spec messages in write order: (topic, log time, message). Times are not monotonic in
/// write order, and two topics share a time.
fn spec_messages() -> Vec<(String, u64, Msg)> {
    let mut v = Vec::new();
    v.push(("/robot_description".to_string(), T0 + 5_000, Msg::Str(StringMsg { data: urdf() })));
    let names: Vec<String> = ["base_x", "arm_joint", "gripper \u{3b1}"].iter().map(|s| s.to_string()).collect();
    for i in 0..40u64 {
        // 0, 39, 1, 38, ...: out of order on purpose
        let k = if i % 2 == 0 { i / 2 } else { 39 - i / 2 };
        let t = T0 + 1_000_000 * k;
        let f = |j: usize| {
            let x = TRICKY[(k as usize + j) % TRICKY.len()];
            if j == 1 || x.abs() > 1e300 { x } else { x * (k as f64 + 1.0) }
        };
        let js = JointState {
            header: Header { stamp: stamp(t), frame_id: if k % 3 == 0 { String::new() } else { format!("base_{k}") } },
            name: names.clone(),
            position: vec![f(0), f(1), f(2)],
            velocity: if k % 4 == 0 { vec![] } else { vec![f(3), f(4), f(5)] },
            effort: (0..(k % 5) as usize).map(f).collect(),
        };
        v.push(("/joint_states".to_string(), t, Msg::Joint(js)));
        if k % 4 == 1 {
            let mut cov = [0.0; 36];
            for (j, c) in cov.iter_mut().enumerate() {
                *c = if j % 7 == 0 { 0.01 * (j as f64 + 1.0) } else { TRICKY[j % TRICKY.len()] };
            }
            let od = Odometry {
                header: Header { stamp: stamp(t), frame_id: "odom".into() },
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point { x: f(0), y: -1.25 * k as f64, z: 1e-9 },
                        orientation: Quaternion { x: 0.0, y: (0.1 * k as f64).sin(), z: 0.0, w: (0.1 * k as f64).cos() },
                    },
                    covariance: Covariance(cov),
                },
                twist: TwistWithCovariance {
                    twist: Twist { linear: Vector3 { x: 0.5, y: f(6), z: -0.0 }, angular: Vector3 { x: 0.0, y: 0.25 * k as f64, z: 0.0 } },
                    covariance: Covariance([0.5; 36]),
                },
            };
            v.push(("/odom".to_string(), t, Msg::Odom(od)));
        }
    }
    for k in 0..5u64 {
        let t = T0 + 7_000_000 * k + 3; // k = 0 ties with nothing; later ones fall between joint states
        let p = PoseStamped {
            header: Header { stamp: stamp(t - 3), frame_id: "map".into() },
            pose: Pose { position: Point { x: 1.0 + k as f64, y: TRICKY[k as usize], z: 0.5 }, orientation: Quaternion::about_y(0.3 * k as f64) },
        };
        v.push(("/goal_pose".to_string(), t, Msg::Pose(p)));
    }
    // A tie: same log time as the first joint state, written later.
    v.push(("/goal_pose".to_string(), T0, Msg::Pose(PoseStamped { header: Header { stamp: stamp(T0), frame_id: "tie".into() }, pose: Pose::default() })));
    v
}

/// Spec messages sorted by log time, ties in write order (what BagReader::read must return).
fn expected_order(msgs: &[(String, u64, Msg)]) -> Vec<(String, u64, Msg)> {
    let mut e = msgs.to_vec();
    e.sort_by_key(|m| m.1);
    e
}

fn write_spec(dir: &Path, msgs: &[(String, u64, Msg)]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let spec = json!({
        "topics": TOPICS.iter().map(|(n, t)| json!({"name": n, "type": t, "latched": *n == "/robot_description"})).collect::<Vec<_>>(),
        "messages": msgs.iter().map(|(topic, t, m)| json!({"topic": topic, "time": t, "msg": m.json()})).collect::<Vec<_>>(),
    });
    let p = dir.join("spec.json");
    std::fs::write(&p, serde_json::to_string(&spec).unwrap()).unwrap();
    p
}

/// Writes the spec bag with rosbags in `storage`; returns the bag directory.
fn rosbags_bag(py: &str, work: &Path, storage: &str, msgs: &[(String, u64, Msg)]) -> PathBuf {
    let spec = write_spec(work, msgs);
    let bagdir = work.join(format!("bag_{storage}"));
    run_py(py, &[script("write_bag.py").to_str().unwrap(), spec.to_str().unwrap(), bagdir.to_str().unwrap(), "--storage", storage]);
    bagdir
}

fn check_messages(got: &[bag::BagMessage], want: &[(String, u64, Msg)]) {
    assert_eq!(got.len(), want.len(), "message count");
    for (i, (g, (topic, t, m))) in got.iter().zip(want).enumerate() {
        assert_eq!((&g.topic, g.log_time), (topic, *t), "message {i}: topic/time");
        assert_eq!(&g.data[..2], &[0, 1], "message {i}: CDR_LE encapsulation");
        let d = m.decode_like(&g.data);
        assert_eq!(&d, m, "message {i} on {topic}: decoded value differs");
    }
    assert!(got.windows(2).all(|w| w[0].log_time <= w[1].log_time), "not in log-time order");
}

fn sorted_topics(t: &[TopicInfo]) -> Vec<(String, String, u64)> {
    let mut v: Vec<_> = t.iter().map(|t| (t.name.clone(), t.msg_type.clone(), t.count)).collect();
    v.sort();
    v
}

fn expected_topics(msgs: &[(String, u64, Msg)]) -> Vec<(String, String, u64)> {
    let mut v: Vec<_> = TOPICS.iter().map(|(n, t)| (n.to_string(), t.to_string(), msgs.iter().filter(|m| m.0 == *n).count() as u64)).collect();
    v.sort();
    v
}

#[test]
fn reads_rosbags_bags_in_both_storages() {
    let Some(py) = python() else { return };
    let work = scratch("rosbags");
    let msgs = spec_messages();
    let want = expected_order(&msgs);
    for (storage, ext, kind) in [("mcap", "mcap", Storage::Mcap), ("sqlite3", "db3", Storage::Sqlite3)] {
        let dir = rosbags_bag(&py, &work, storage, &msgs);
        let file = dir.join(format!("{}.{ext}", dir.file_name().unwrap().to_str().unwrap()));
        assert!(file.is_file(), "{} missing", file.display());
        for path in [&dir, &file] {
            let r = BagReader::open(path).unwrap_or_else(|e| panic!("{storage}: {e}"));
            assert_eq!(r.storage(), kind);
            assert_eq!(sorted_topics(r.topics()), expected_topics(&msgs), "{storage} {}", path.display());
            let (got, warnings) = r.read(&[]);
            assert!(warnings.is_empty(), "{storage}: {warnings:?}");
            check_messages(&got, &want);
            // One topic, and a topic the bag does not have.
            let (js, warnings) = r.read(&["/joint_states", "/nope"]);
            let want_js: Vec<_> = want.iter().filter(|m| m.0 == "/joint_states").cloned().collect();
            check_messages(&js, &want_js);
            assert_eq!(warnings.len(), 1, "{warnings:?}");
            assert!(warnings[0].contains("/nope") && warnings[0].contains("not in the bag"), "{warnings:?}");
        }
        // The robot description came through whole.
        let r = BagReader::open(&dir).unwrap();
        let (rd, _) = r.read(&["/robot_description"]);
        assert_eq!(bag::decode::<StringMsg>(&rd[0].data).unwrap().data, urdf());
        // Without metadata.yaml the directory still reads, with a note.
        std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
        let r = BagReader::open(&dir).unwrap();
        let (got, warnings) = r.read(&[]);
        check_messages(&got, &want);
        assert!(warnings.len() == 1 && warnings[0].contains("no metadata.yaml"), "{warnings:?}");
    }
    let _ = std::fs::remove_dir_all(&work);
}

fn tf_messages(n: u64) -> Vec<(u64, TfMessage)> {
    (0..n)
        .map(|k| {
            let t = T0 + 10_000_000 * k + 1;
            let tr = |child: &str, x: f64| TransformStamped {
                header: Header { stamp: stamp(t), frame_id: "odom".into() },
                child_frame_id: child.into(),
                transform: Transform { translation: Vector3 { x, y: TRICKY[k as usize % 8], z: -0.0 }, rotation: Quaternion::about_y(0.01 * k as f64) },
            };
            (t, TfMessage { transforms: if k % 3 == 2 { vec![] } else { vec![tr("base_link", 0.1 * k as f64), tr("arm", 2.0)] } })
        })
        .collect()
}

fn pose_messages(n: u64) -> Vec<(u64, PoseStamped)> {
    (0..n)
        .map(|k| {
            let t = T0 + 10_000_000 * k + 5_000_000;
            (
                t,
                PoseStamped {
                    header: Header { stamp: stamp(t - 1_000), frame_id: format!("map{}", k % 2) },
                    pose: Pose {
                        position: Point { x: k as f64 * 0.1, y: -(k as f64), z: TRICKY[(k as usize + 3) % 8] },
                        orientation: Quaternion { x: 0.5, y: -0.5, z: 0.5, w: -0.5 },
                    },
                },
            )
        })
        .collect()
}

type Timed<T> = Vec<(u64, T)>;

/// A bag of /goal_pose (PoseStamped), /tf (TFMessage) and /tf_static (latched) by BagWriter.
fn write_our_bag(dir: &Path, n: u64) -> (Timed<PoseStamped>, Timed<TfMessage>) {
    let poses = pose_messages(n);
    let tfs = tf_messages(n);
    let mut w = BagWriter::create(dir).unwrap();
    let cp = w.add_topic("/goal_pose", "geometry_msgs/msg/PoseStamped", schemas::POSE_STAMPED).unwrap();
    let ct = w.add_topic("/tf", "tf2_msgs/msg/TFMessage", schemas::TF_MESSAGE).unwrap();
    let cs = w.add_topic_with_qos("/tf_static", "tf2_msgs/msg/TFMessage", schemas::TF_MESSAGE, Qos::latched()).unwrap();
    w.write_msg(cs, T0, &tfs[0].1).unwrap();
    for (p, t) in poses.iter().zip(&tfs) {
        w.write(ct, t.0, &bag::encode(&t.1).unwrap()).unwrap();
        w.write_msg(cp, p.0, &p.1).unwrap();
    }
    w.finish().unwrap();
    (poses, tfs)
}

#[test]
fn writer_bags_read_back_with_rosbags() {
    let Some(py) = python() else { return };
    let work = scratch("writer");
    let dir = work.join("my_bag");
    let (poses, tfs) = write_our_bag(&dir, 50);
    let mcap = dir.join("my_bag_0.mcap");
    assert!(mcap.is_file());

    let out = run_py(&py, &[script("read_bag.py").to_str().unwrap(), dir.to_str().unwrap()]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["storage"], "McapReader");
    assert_eq!(v["message_count"], 101);
    assert_eq!(v["start_time"], T0);
    let topics = v["topics"].as_array().unwrap();
    assert_eq!(topics.len(), 3);
    for (t, (name, ty, count, durability)) in topics.iter().zip([
        ("/goal_pose", "geometry_msgs/msg/PoseStamped", 50, "volatile"),
        ("/tf", "tf2_msgs/msg/TFMessage", 50, "volatile"),
        ("/tf_static", "tf2_msgs/msg/TFMessage", 1, "transient_local"),
    ]) {
        assert_eq!(t["name"], name);
        assert_eq!(t["type"], ty);
        assert_eq!(t["count"], count);
        assert_eq!(t["serialization_format"], "cdr");
        assert_eq!(t["digest"], schemas::type_hash(ty).unwrap(), "{name}: type_description_hash");
        assert_eq!(t["msgdef_format"], "msg", "{name}");
        assert_eq!(t["msgdef_parses"], true, "{name}: {}", t["msgdef_error"]);
        assert_eq!(t["msgdef_matches_typestore"], true, "{name}: schema text differs from the Jazzy definition");
        for key in ["qos", "storage_qos"] {
            let q = &t[key][0];
            assert_eq!(q["reliability"], "reliable", "{name} {key}");
            assert_eq!(q["durability"], durability, "{name} {key}");
            assert_eq!(q["deadline"], json!([9223372036u64, 854775807u64]), "{name} {key}");
        }
    }
    // Every message, in log-time order, equal to what was written.
    let mut want: Vec<(u64, &str, Value)> = vec![(T0, "/tf_static", serde_json::to_value(&tfs[0].1).unwrap())];
    want.extend(poses.iter().map(|(t, m)| (*t, "/goal_pose", serde_json::to_value(m).unwrap())));
    want.extend(tfs.iter().map(|(t, m)| (*t, "/tf", serde_json::to_value(m).unwrap())));
    want.sort_by_key(|w| w.0);
    let got = v["messages"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, (t, topic, m)) in got.iter().zip(&want) {
        assert_eq!(g["time"], *t);
        assert_eq!(g["topic"], *topic);
        assert_eq!(&g["msg"], m, "{topic} at {t}");
    }
    // A stamp, checked as numbers.
    assert_eq!(got[1]["msg"]["transforms"][0]["header"]["stamp"], json!({"sec": 1_700_000_000, "nanosec": 123_456_790}));

    // metadata.yaml as rosbag2 Jazzy writes it.
    let y: serde_yaml::Value = serde_yaml::from_str(&std::fs::read_to_string(dir.join("metadata.yaml")).unwrap()).unwrap();
    let info = &y["rosbag2_bagfile_information"];
    assert_eq!(info["version"], 9);
    assert_eq!(info["storage_identifier"], "mcap");
    assert_eq!(info["ros_distro"], "jazzy");
    assert_eq!(info["message_count"], 101);
    assert_eq!(info["starting_time"]["nanoseconds_since_epoch"], T0);
    assert_eq!(info["duration"]["nanoseconds"], want.last().unwrap().0 - T0);
    assert_eq!(info["relative_file_paths"][0], "my_bag_0.mcap");
    assert_eq!(info["files"][0]["path"], "my_bag_0.mcap");
    assert_eq!(info["files"][0]["message_count"], 101);
    let t0 = &info["topics_with_message_count"][0];
    assert_eq!(t0["message_count"], 50);
    assert_eq!(t0["topic_metadata"]["offered_qos_profiles"][0]["history"], "unknown");
    assert_eq!(info["compression_mode"], "");

    // The MCAP itself: ros2 profile, ros2msg schemas, channel metadata, rosbag2 metadata record.
    let bytes = std::fs::read(&mcap).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut chans: Vec<_> = summary.channels.values().collect();
    chans.sort_by_key(|c| c.id);
    assert_eq!(chans.len(), 3);
    for c in &chans {
        assert_eq!(c.message_encoding, "cdr");
        let s = c.schema.as_ref().unwrap();
        assert_eq!(s.encoding, "ros2msg");
        assert_eq!(std::str::from_utf8(&s.data).unwrap(), schemas::for_type(&s.name).unwrap());
        assert!(c.metadata["offered_qos_profiles"].starts_with("- history: unknown\n  depth: 0\n  reliability: reliable\n"));
        assert_eq!(c.metadata["topic_type_hash"], schemas::type_hash(&s.name).unwrap());
    }
    assert_eq!(summary.metadata_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes[0].name, "rosbag2");
    let md = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    let ser: serde_yaml::Value = serde_yaml::from_str(&md.metadata["serialized_metadata"]).unwrap();
    assert_eq!(ser["version"], 9);
    assert_eq!(ser["message_count"], 101);
    match mcap::read::LinearReader::new(&bytes).unwrap().next() {
        Some(Ok(mcap::records::Record::Header(h))) => assert_eq!(h.profile, "ros2"),
        other => panic!("first record: {other:?}"),
    }

    // And BagReader reads it back exactly, as directory and as file.
    for path in [&dir, &mcap] {
        let r = BagReader::open(path).unwrap();
        assert_eq!(
            sorted_topics(r.topics()),
            vec![
                ("/goal_pose".into(), "geometry_msgs/msg/PoseStamped".into(), 50),
                ("/tf".into(), "tf2_msgs/msg/TFMessage".into(), 50),
                ("/tf_static".into(), "tf2_msgs/msg/TFMessage".into(), 1),
            ]
        );
        let (got, warnings) = r.read(&["/tf"]);
        assert!(warnings.is_empty(), "{warnings:?}");
        let dec: Vec<(u64, TfMessage)> = got.iter().map(|m| (m.log_time, bag::decode(&m.data).unwrap())).collect();
        assert_eq!(dec, tfs);
    }
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn multi_file_bag_reads_every_file_in_time_order() {
    let work = scratch("multi");
    let (a, b) = (work.join("a"), work.join("b"));
    write_our_bag(&a, 3);
    write_our_bag(&b, 4);
    let dir = work.join("both");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(a.join("a_0.mcap"), dir.join("both_0.mcap")).unwrap();
    std::fs::copy(b.join("b_0.mcap"), dir.join("both_1.mcap")).unwrap();
    // Old rosbag2 versions wrote the bag name in front of the file names.
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 4\n  storage_identifier: mcap\n  relative_file_paths:\n    - both/both_0.mcap\n    - both_1.mcap\n",
    )
    .unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.files().len(), 2);
    assert_eq!(
        sorted_topics(r.topics()),
        vec![
            ("/goal_pose".into(), "geometry_msgs/msg/PoseStamped".into(), 7),
            ("/tf".into(), "tf2_msgs/msg/TFMessage".into(), 7),
            ("/tf_static".into(), "tf2_msgs/msg/TFMessage".into(), 2),
        ]
    );
    let (got, warnings) = r.read(&[]);
    assert!(warnings.is_empty(), "{warnings:?}");
    let mut want: Vec<(u64, String)> = Vec::new();
    for (bagdir, n) in [(&a, 3), (&b, 4)] {
        let r = BagReader::open(bagdir).unwrap();
        let (m, _) = r.read(&[]);
        assert_eq!(m.len(), 2 * n + 1);
        want.extend(m.into_iter().map(|m| (m.log_time, m.topic)));
    }
    want.sort_by_key(|w| w.0);
    assert_eq!(got.iter().map(|m| (m.log_time, m.topic.clone())).collect::<Vec<_>>(), want);
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn writer_misuse_is_an_error() {
    let work = scratch("misuse");
    let dir = work.join("b");
    let mut w = BagWriter::create(&dir).unwrap();
    let c = w.add_topic("/p", "geometry_msgs/msg/PoseStamped", schemas::POSE_STAMPED).unwrap();
    let e = w.add_topic("/p", "geometry_msgs/msg/PoseStamped", schemas::POSE_STAMPED).unwrap_err();
    assert!(e.to_string().contains("already added"), "{e}");
    let e = w.write(c + 7, 1, &bag::encode(&PoseStamped::default()).unwrap()).unwrap_err();
    assert!(e.to_string().contains("unknown channel"), "{e}");
    let e = w.write(c, 1, &[1, 2]).unwrap_err();
    assert!(e.to_string().contains("encapsulation header"), "{e}");
    w.finish().unwrap();
    // An existing non-empty directory is refused; an empty one is fine.
    let e = BagWriter::create(&dir).err().expect("refuses a non-empty dir");
    assert!(matches!(e, BagError::Write { .. }) && e.to_string().contains("not empty"), "{e}");
    let empty = work.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    BagWriter::create(&empty).unwrap().finish().unwrap();
    let r = BagReader::open(&empty).unwrap();
    assert!(r.topics().is_empty());
    let (m, w) = r.read(&[]);
    assert!(m.is_empty() && w.is_empty(), "{w:?}");
    let _ = std::fs::remove_dir_all(&work);
}

fn cut(src: &Path, dst: &Path, fraction: f64) -> usize {
    let b = std::fs::read(src).unwrap();
    let n = (b.len() as f64 * fraction) as usize;
    std::fs::write(dst, &b[..n]).unwrap();
    n
}

#[test]
fn truncated_mcap_reads_the_complete_part_and_warns() {
    // Many chunks (BagWriter), cut in the middle.
    let work = scratch("truncated");
    let dir = work.join("big");
    let (poses, _) = write_our_bag(&dir, 12_000);
    let full = BagReader::open(&dir).unwrap().read(&[]).0;
    assert_eq!(full.len(), 24_001);
    let cutfile = work.join("cut.mcap");
    cut(&dir.join("big_0.mcap"), &cutfile, 0.5);
    let r = BagReader::open(&cutfile).unwrap();
    assert_eq!(r.storage(), Storage::Mcap);
    let (got, warnings) = r.read(&[]);
    eprintln!("cut bag: read {} of 24001; warnings: {warnings:?}", got.len());
    assert!(got.len() > 5_000 && got.len() < 24_001, "read {} of 24001", got.len());
    assert_eq!(got[..], full[..got.len()], "the readable part must be the bag's first messages");
    assert!(warnings.iter().any(|w| w.contains("truncated") && w.contains("cut.mcap")), "{warnings:?}");
    let counted: u64 = r.topics().iter().map(|t| t.count).sum();
    assert_eq!(counted as usize, got.len(), "topics() counts what a scan can read");
    let p: Vec<PoseStamped> = got.iter().filter(|m| m.topic == "/goal_pose").map(|m| bag::decode(&m.data).unwrap()).collect();
    assert_eq!(p[..], poses.iter().map(|p| p.1.clone()).collect::<Vec<_>>()[..p.len()]);

    // The bag directory with its truncated file: the same, plus metadata.yaml disagreeing.
    std::fs::copy(&cutfile, dir.join("big_0.mcap")).unwrap();
    let r = BagReader::open(&dir).unwrap();
    let (got2, warnings) = r.read(&[]);
    eprintln!("cut bag dir: warnings: {warnings:?}");
    assert_eq!(got2, got);
    assert!(warnings.iter().any(|w| w.contains("metadata.yaml says topic")), "{warnings:?}");

    // Every cut point of a small bag: never a panic, always a prefix, a warning unless whole.
    let small = work.join("small");
    write_our_bag(&small, 20);
    let whole = std::fs::read(small.join("small_0.mcap")).unwrap();
    let all = BagReader::open(&small).unwrap().read(&[]).0;
    let f = work.join("c.mcap");
    for n in (0..whole.len()).step_by(7) {
        std::fs::write(&f, &whole[..n]).unwrap();
        match BagReader::open(&f) {
            Ok(r) => {
                let (got, warnings) = r.read(&[]);
                assert_eq!(got[..], all[..got.len()], "cut at {n}");
                assert!(!warnings.is_empty(), "cut at {n}: no warning");
            }
            Err(e) => assert!(n < 8 && e.to_string().contains("c.mcap"), "cut at {n}: {e}"),
        }
    }
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn truncated_rosbags_mcap_keeps_the_messages_before_the_cut() {
    // rosbags writes one uncompressed chunk here: a cut inside it keeps the complete records.
    let Some(py) = python() else { return };
    let work = scratch("truncated-rosbags");
    let msgs = spec_messages();
    let dir = rosbags_bag(&py, &work, "mcap", &msgs);
    let cutfile = work.join("half.mcap");
    cut(&dir.join("bag_mcap.mcap"), &cutfile, 0.6);
    let r = BagReader::open(&cutfile).unwrap();
    let (got, warnings) = r.read(&[]);
    eprintln!("cut rosbags bag: read {} of {}; warnings: {warnings:?}", got.len(), msgs.len());
    // In write (file) order the first messages are intact; read sorts them by time.
    let mut first: Vec<_> = msgs[..got.len()].to_vec();
    first.sort_by_key(|m| m.1);
    assert!(got.len() > 10 && got.len() < msgs.len(), "read {}", got.len());
    check_messages(&got, &first);
    assert!(warnings.iter().any(|w| w.contains("truncated") && w.contains("half.mcap")), "{warnings:?}");
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn damaged_mcap_bytes_never_panic() {
    let work = scratch("fuzz");
    let dir = work.join("f");
    write_our_bag(&dir, 10);
    let whole = std::fs::read(dir.join("f_0.mcap")).unwrap();
    let f = work.join("x.mcap");
    let mut seed = 0x2545F4914F6CDD1Du64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for round in 0..400 {
        let mut b = whole.clone();
        for _ in 0..1 + round % 4 {
            let i = (rnd() as usize) % b.len();
            b[i] = match round % 3 {
                0 => rnd() as u8,
                1 => 0xff,
                _ => b[i] ^ 0x80,
            };
        }
        std::fs::write(&f, &b).unwrap();
        if let Ok(r) = BagReader::open(&f) {
            let (msgs, _) = r.read(&[]);
            for m in msgs {
                let _ = bag::decode::<TfMessage>(&m.data);
                let _ = bag::decode::<PoseStamped>(&m.data);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn corrupt_sqlite_is_reported() {
    let Some(py) = python() else { return };
    let work = scratch("sqlite-corrupt");
    let mut msgs = spec_messages();
    for i in 0..300u64 {
        let js = JointState { name: vec!["j".repeat(50); 4], position: vec![i as f64; 4], ..Default::default() };
        msgs.push(("/joint_states".into(), T0 + 100_000_000 + i, Msg::Joint(js)));
    }
    let dir = rosbags_bag(&py, &work, "sqlite3", &msgs);
    let db = dir.join("bag_sqlite3.db3");
    let mut b = std::fs::read(&db).unwrap();
    assert!(b.len() > 20 * 4096, "{} bytes", b.len());
    let mid = b.len() / 2 / 4096 * 4096;
    for x in &mut b[mid..mid + 3 * 4096] {
        *x = 0xA5;
    }
    std::fs::write(&db, &b).unwrap();
    match BagReader::open(&dir) {
        Err(e) => {
            eprintln!("corrupt sqlite: {e}");
            assert!(e.to_string().contains("bag_sqlite3.db3"), "{e}")
        }
        Ok(r) => {
            let (got, warnings) = r.read(&[]);
            eprintln!("corrupt sqlite: read {} of {}; warnings: {warnings:?}", got.len(), msgs.len());
            assert!(got.len() < msgs.len(), "{} of {} read from a damaged file", got.len(), msgs.len());
            assert!(warnings.iter().any(|w| w.contains("bag_sqlite3.db3")), "{warnings:?}");
        }
    }
    // A .db3 that is sqlite but not a rosbag2 bag.
    let other = work.join("other.db3");
    {
        let c = rusqlite::Connection::open(&other).unwrap();
        c.execute_batch("CREATE TABLE t(x); INSERT INTO t VALUES (1);").unwrap();
    }
    let e = BagReader::open(&other).unwrap_err();
    assert!(e.to_string().contains("other.db3") && e.to_string().contains("not a rosbag2 sqlite3 bag"), "{e}");
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn bad_input_gives_clear_errors() {
    let work = scratch("errors");
    std::fs::create_dir_all(&work).unwrap();
    let err = |p: &Path| BagReader::open(p).err().unwrap_or_else(|| panic!("{} opened", p.display())).to_string();

    let missing = work.join("no_such_bag");
    let e = err(&missing);
    assert!(e.contains("no_such_bag") && e.contains("no such file"), "{e}");

    for (name, what) in [("garbage.mcap", "not an MCAP file"), ("garbage.db3", "not a sqlite3 database"), ("garbage.bin", "not a rosbag2 storage file")] {
        let p = work.join(name);
        std::fs::write(&p, b"this is not a bag at all, just some text\n").unwrap();
        let e = err(&p);
        eprintln!("{e}");
        assert!(e.contains(name) && e.contains(what), "{e}");
    }
    let p = work.join("empty.mcap");
    std::fs::write(&p, b"").unwrap();
    assert!(err(&p).contains("empty"), "{}", err(&p));

    let empty_dir = work.join("empty_dir");
    std::fs::create_dir_all(&empty_dir).unwrap();
    let e = err(&empty_dir);
    assert!(e.contains("empty_dir") && e.contains("no metadata.yaml"), "{e}");

    // metadata.yaml: not YAML, missing keys, an unknown storage, a missing file, compression.
    let bagdir = work.join("meta");
    write_our_bag(&bagdir, 2);
    let good = std::fs::read_to_string(bagdir.join("metadata.yaml")).unwrap();
    for (text, what) in [
        ("rosbag2_bagfile_information: [unclosed\n".to_string(), "not valid YAML"),
        ("something_else: 1\n".to_string(), "no rosbag2_bagfile_information"),
        (good.replace("  storage_identifier: mcap\n", ""), "no storage_identifier"),
        (good.replace("storage_identifier: mcap", "storage_identifier: rosbag_v1"), "storage_identifier 'rosbag_v1'"),
        (good.replace("  - meta_0.mcap", "  - gone_0.mcap"), "gone_0.mcap"),
        (good.replace("relative_file_paths:\n    - meta_0.mcap", "relative_file_paths: 3"), "relative_file_paths is not a list"),
        (good.replace("compression_mode: \"\"", "compression_mode: file"), "compressed bag"),
        (good.replace("storage_identifier: mcap", "storage_identifier: sqlite3"), "this is a mcap file"),
    ] {
        assert_ne!(text, good, "replacement for {what} did not apply");
        std::fs::write(bagdir.join("metadata.yaml"), &text).unwrap();
        let e = err(&bagdir);
        eprintln!("{e}");
        assert!(e.contains(what), "want '{what}' in: {e}");
        assert!(e.contains("meta"), "names the bag: {e}");
    }
    std::fs::write(bagdir.join("metadata.yaml"), &good).unwrap();
    BagReader::open(&bagdir).unwrap();
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn decode_of_the_wrong_type_is_a_schema_mismatch() {
    let od = Odometry { child_frame_id: "base".into(), ..Default::default() };
    let data = bag::encode(&od).unwrap();
    assert_eq!(&data[..4], &[0, 1, 0, 0]);
    assert_eq!(bag::decode::<Odometry>(&data).unwrap(), od);

    let e = bag::decode::<JointState>(&data).unwrap_err().to_string();
    assert!(e.contains("JointState") && e.contains("schema mismatch"), "{e}");
    let e = bag::decode::<Header>(&bag::encode(&PoseStamped::default()).unwrap()).unwrap_err().to_string();
    assert!(e.contains("Header") && e.contains("schema mismatch") && e.contains("left over"), "{e}");
    let e = bag::decode::<PoseStamped>(&bag::encode(&StringMsg { data: "hi".into() }).unwrap()).unwrap_err().to_string();
    assert!(e.contains("PoseStamped") && e.contains("schema mismatch"), "{e}");
    let e = bag::decode::<StringMsg>(&[0, 1]).unwrap_err().to_string();
    assert!(e.contains("too short"), "{e}");
    let e = bag::decode::<StringMsg>(&[0, 7, 0, 0, 1, 0, 0, 0, 0]).unwrap_err().to_string();
    assert!(e.contains("encapsulation 00 07"), "{e}");

    // CDR_BE, and the trailing alignment padding that DDS adds.
    let be = [0, 0, 0, 0, 0, 0, 0, 3, b'a', b'b', 0];
    assert_eq!(bag::decode::<StringMsg>(&be).unwrap().data, "ab");
    let mut padded = bag::encode(&StringMsg { data: "ab".into() }).unwrap();
    padded.push(0);
    assert_eq!(bag::decode::<StringMsg>(&padded).unwrap().data, "ab");

    // Round trips of every message struct used here.
    let js = JointState { name: vec!["a".into()], position: TRICKY.to_vec(), ..Default::default() };
    assert_eq!(bag::decode::<JointState>(&bag::encode(&js).unwrap()).unwrap(), js);
    let tf = tf_messages(2).remove(0).1;
    assert_eq!(bag::decode::<TfMessage>(&bag::encode(&tf).unwrap()).unwrap(), tf);
}

#[test]
fn reads_and_decodes_100k_joint_states() {
    let work = scratch("perf");
    let dir = work.join("perf");
    let names: Vec<String> = (0..6).map(|i| format!("joint_{i}")).collect();
    let mut w = BagWriter::create(&dir).unwrap();
    let c = w.add_topic("/joint_states", "sensor_msgs/msg/JointState", "").unwrap();
    let n = 100_000u64;
    for k in 0..n {
        let t = T0 + k * 1_000_000;
        let js = JointState {
            header: Header { stamp: stamp(t), frame_id: String::new() },
            name: names.clone(),
            position: (0..6).map(|j| (k + j) as f64 * 1e-3).collect(),
            velocity: vec![0.5; 6],
            effort: vec![],
        };
        w.write_msg(c, t, &js).unwrap();
    }
    w.finish().unwrap();
    let start = std::time::Instant::now();
    let r = BagReader::open(&dir).unwrap();
    let opened = start.elapsed();
    let (msgs, warnings) = r.read(&[]);
    let read = start.elapsed();
    let decoded: Vec<JointState> = msgs.iter().map(|m| bag::decode(&m.data).unwrap()).collect();
    let took = start.elapsed();
    eprintln!("open {opened:?}, read {:?}, decode {:?}", read - opened, took - read);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(decoded.len(), n as usize);
    assert_eq!(decoded[77].position[1], 78.0 * 1e-3);
    // Timing is the replay benchmark's (benches/replay.rs), not a test's: printed for the log only.
    eprintln!("read + decode of {n} JointState: {took:?}");
    let _ = std::fs::remove_dir_all(&work);
}
