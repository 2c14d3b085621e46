//! The node's live flat-output stream against `geoflat replay`: a simulated flight of each shipped
//! flat robot is written as a rosbag2 bag by an independent implementation (tests/bags/write_bag.py,
//! the `rosbags` package), played into `geoflat node` (started without `--urdf`: the
//! robot_description comes from the bag, at its recorded time) by a Cyclone DDS Python stand-in for
//! `ros2 bag play` (tests/ros/bag_player.py), and the recorded /geoflat/flat_output and /tf are
//! compared message for message with `geoflat replay` of the same bag (tests/ros/scenarios.py,
//! scenario `bag_live`). Every DDS participant runs in a private network namespace of its own
//! (tests/ros/run_in_netns.sh: `unshare -n`, `lo` only, ROS_DOMAIN_ID 42).
//!
//! Needs root (for `unshare -n`) and `GEOFLAT_PYTHON`: a Python with `cyclonedds` and `rosbags`.
//! `GEOFLAT_SKIP_ROS=1` skips these tests.
mod common;
use common::flight::{T0, fly, spec};
use common::solve;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(90);

fn python() -> Option<String> {
    if std::env::var("GEOFLAT_SKIP_ROS").as_deref() == Ok("1") {
        eprintln!("GEOFLAT_SKIP_ROS=1: live bag tests skipped");
        return None;
    }
    match std::env::var("GEOFLAT_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => panic!(
            "GEOFLAT_PYTHON is not set: the live bag tests need a Python with cyclonedds==11.0.1 and rosbags \
             (run `bash .ci/setup`, then `GEOFLAT_PYTHON=$PWD/.venv/bin/python cargo test`), or set GEOFLAT_SKIP_ROS=1 to skip them"
        ),
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("geoflat-bag-live-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A ~2 s flight of `robot` at 100 Hz as a bag; the robot_description `description_offset` ns
/// after the first joint state's stamp (negative: before); joint states logged `js_lag` ns later
/// than flight::spec logs them (0.5 ms after their stamp; odometry 0.3 ms after).
fn flight_bag(py: &str, work: &Path, robot: &str, seed: u64, description_offset: i64, js_lag: i64, storage: &str) -> (PathBuf, usize) {
    let urdf = std::fs::read_to_string(format!("robots/{robot}.urdf")).unwrap();
    let problem = std::fs::read_to_string(format!("robots/{robot}.yaml")).unwrap();
    let (_, ev) = solve(&urdf, &problem);
    let flight = fly(&ev, seed, 2.0, 100.0);
    let mut s = spec(&ev, &urdf, &flight, Some(T0 + description_offset));
    if js_lag != 0 {
        let msgs = s["messages"].as_array_mut().unwrap();
        for m in msgs.iter_mut().filter(|m| m["topic"] == "/joint_states") {
            m["time"] = (m["time"].as_i64().unwrap() + js_lag).into();
        }
        msgs.sort_by_key(|m| m["time"].as_i64().unwrap());
    }
    let spec_path = work.join("spec.json");
    std::fs::write(&spec_path, s.to_string()).unwrap();
    let bag = work.join(format!("{robot}-{storage}"));
    let out = Command::new(py).args(["tests/bags/write_bag.py", spec_path.to_str().unwrap(), bag.to_str().unwrap(), "--storage", storage]).output().unwrap();
    assert!(out.status.success(), "write_bag.py: {}", String::from_utf8_lossy(&out.stderr));
    (bag, flight.len())
}

/// Runs scenario bag_live on `bag` in a fresh network namespace; panics with its whole output on
/// failure or after TIMEOUT.
fn bag_live(py: &str, bag: &Path, problem: &str, extra: &[&str]) -> String {
    let mut args: Vec<&str> = vec!["bag_live", "--problem", problem];
    args.extend_from_slice(extra);
    args.push(bag.to_str().unwrap());
    common::netns::run_harness(py, &args, TIMEOUT, &format!("bag_live {}", bag.display()))
}

fn case(robot: &str, seed: u64, description_offset: i64, storage: &str, extra: &[&str]) {
    lagging_case(robot, seed, description_offset, 0, storage, extra);
}

fn lagging_case(robot: &str, seed: u64, description_offset: i64, js_lag: i64, storage: &str, extra: &[&str]) {
    let Some(py) = python() else { return };
    let work = scratch(&format!("{robot}-{storage}-{seed}-lag{js_lag}"));
    let (bag, n) = flight_bag(&py, &work, robot, seed, description_offset, js_lag, storage);
    let out = bag_live(&py, &bag, &format!("robots/{robot}.yaml"), extra);
    // The comparisons ran (not just an early, passing exit), on the whole flight.
    for topic in ["/geoflat/flat_output", "/tf"] {
        let want = format!(" {topic}: every message equal to `geoflat replay`'s");
        assert!(out.lines().any(|l| l.starts_with("ok   [bag_live]") && l.contains(&want)), "no passing comparison for {topic}:\n{out}");
    }
    let replayed = format!("geoflat replay: {n} PoseStamped, {n} TFMessage");
    assert!(out.contains(&replayed), "expected {n} flat outputs (one per joint state) from the replay:\n{out}");
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn planar_rocket_description_after_the_first_joint_states_mcap() {
    // joint base; robot_description 0.2 s after the first joint state: ~20 buffered
    case("planar_rocket", 5, 200_000_000, "mcap", &[]);
}

#[test]
fn planar_aerial_manipulator_with_odometry_mcap() {
    // free-flyer with /odom; robot_description before the flight
    case("planar_aerial_manipulator", 7, -300_000_000, "mcap", &[]);
}

#[test]
fn planar_aerial_manipulator_description_late_sqlite3_decoded() {
    // free-flyer, robot_description 0.2 s after the first joint state (joint states and odometry
    // buffered), sqlite3 storage, messages published through the ros_types dataclasses
    case("planar_aerial_manipulator", 11, 200_000_000, "sqlite3", &["--mode", "decoded"]);
}

#[test]
/// Messages buffered before the map are replayed as soon as it is ready, even when nothing follows.
fn planar_rocket_description_after_the_last_joint_state() {
    // the last joint state is logged at T0 + 2 s + 0.5 ms; the description 1 ms later
    case("planar_rocket", 13, 2_001_500_000, "mcap", &[]);
}

#[test]
/// Joint states that arrive after the next base pose still find their own.
fn planar_aerial_manipulator_joint_states_lagging_their_odometry() {
    // The same flight, joint states logged 12 ms later: one flat output per joint state expected.
    lagging_case("planar_aerial_manipulator", 7, -300_000_000, 12_000_000, "mcap", &[]);
}

/// A spatial robot (issue 10): a Pinocchio flight (tests/spatial_truth.py `fly`, 2 s at 50 Hz) of
/// the tilt-limited aerial manipulator (SE(3), solved at 4 elements) as a bag with /joint_states
/// and a 3-D /odom (full pose and body twist), played live: /geoflat/flat_output and /tf equal
/// `geoflat replay` (which tests/replay.rs `spatial_aerial_manipulator_flight` holds equal to
/// `geoflat eval`).
#[test]
fn spatial_aerial_manipulator_with_3d_odometry_mcap() {
    let Some(py) = python() else { return };
    let work = scratch("spatial");
    let urdf_path = "robots/spatial_aerial_manipulator_tilt_limited.urdf";
    let urdf = std::fs::read_to_string(urdf_path).unwrap();
    let problem = std::fs::read_to_string("robots/spatial_aerial_manipulator_tilt_limited.yaml").unwrap().replace("elements: 8", "elements: 4");
    let problem_path = work.join("problem.yaml");
    std::fs::write(&problem_path, &problem).unwrap();
    let (flight, _) = common::flight::spatial_fly(urdf_path, problem_path.to_str().unwrap(), 2.0, 50.0, 5).expect("GEOFLAT_PYTHON");
    let (_, ev) = solve(&urdf, &problem);
    let s = spec(&ev, &urdf, &flight, Some(T0 - 300_000_000));
    let spec_path = work.join("spec.json");
    std::fs::write(&spec_path, s.to_string()).unwrap();
    let bag = work.join("spatial-mcap");
    let out = Command::new(&py).args(["tests/bags/write_bag.py", spec_path.to_str().unwrap(), bag.to_str().unwrap(), "--storage", "mcap"]).output().unwrap();
    assert!(out.status.success(), "write_bag.py: {}", String::from_utf8_lossy(&out.stderr));
    // the solve takes ~6 s (more under load), past the end of playback: the buffered joint states
    // come out once it is done
    let out = bag_live(&py, &bag, problem_path.to_str().unwrap(), &["--quiet", "15"]);
    for topic in ["/geoflat/flat_output", "/tf"] {
        let want = format!(" {topic}: every message equal to `geoflat replay`'s");
        assert!(out.lines().any(|l| l.starts_with("ok   [bag_live]") && l.contains(&want)), "no passing comparison for {topic}:\n{out}");
    }
    let n = flight.len();
    assert!(out.contains(&format!("geoflat replay: {n} PoseStamped, {n} TFMessage")), "expected {n} flat outputs:\n{out}");
    let _ = std::fs::remove_dir_all(&work);
}
