//! The ROS 2 node (`geoflat node`) against an independent DDS peer: tests/ros/harness.py (Cyclone
//! DDS Python, the types generated from msg/), each scenario in its own private network namespace
//! (tests/ros/run_in_netns.sh: `unshare -n`, `lo` only, ROS_DOMAIN_ID 42), so discovery never leaves
//! the test and parallel scenarios cannot see each other.
//!
//! Needs root (for `unshare -n`) and `GEOFLAT_PYTHON`: a Python with `cyclonedds` (.ci/test sets it
//! to the venv of .ci/setup). `GEOFLAT_SKIP_ROS=1` skips these tests.
//! Benchmark: `cargo test --release --test ros_node -- --ignored --nocapture bench`.
mod common;
use std::process::Command;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(120);

fn python() -> Option<String> {
    if std::env::var("GEOFLAT_SKIP_ROS").as_deref() == Ok("1") {
        eprintln!("GEOFLAT_SKIP_ROS=1: ROS 2 node tests skipped");
        return None;
    }
    match std::env::var("GEOFLAT_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => panic!(
            "GEOFLAT_PYTHON is not set: the ROS 2 node tests need a Python with cyclonedds==11.0.1 \
             (run `bash .ci/setup`, then `GEOFLAT_PYTHON=$PWD/.venv/bin/python cargo test`, as .ci/test does), \
             or set GEOFLAT_SKIP_ROS=1 to skip them"
        ),
    }
}

/// Runs the harness for `scenario` in a fresh network namespace; panics with its whole output on
/// failure or after TIMEOUT.
fn harness(scenario: &str) {
    let Some(py) = python() else { return };
    common::netns::run_harness(&py, &[scenario], TIMEOUT, &format!("scenario {scenario}"));
}

#[test]
fn a_latched_description_before_the_node_and_late_map_subscriber() {
    harness("a");
}

#[test]
fn b_to_flat_output_batches_agree_with_geoflat_eval() {
    harness("b");
}

#[test]
fn c_lift_trajectory_agrees_with_geoflat_lift() {
    harness("c");
}

#[test]
fn d_robot_swap_under_load_never_mixes_maps() {
    harness("d");
}

#[test]
fn e_bad_requests_no_map_yet_and_cartpole() {
    harness("e");
}

#[test]
fn f_sigterm_and_sigint_exit_cleanly() {
    harness("f");
}

#[test]
fn g_parameters_problem_text_world_frame_bad_problem_file() {
    harness("g");
}

/// Replies of 1 KB, 100 KB, 1 MB, 10 MB and 64 MB decoded exactly; a 64 MiB URDF's map to a late
/// joiner; a reply over `max_reply_bytes` refused by name; a vanished client; then 100 good calls.
#[test]
fn i_large_replies_and_map_no_wedged_service() {
    harness("i");
}

/// Undecodable requests (truncated, huge counts, invalid UTF-8, header only) answered with the
/// reason and logged rate-limited; a header-less request logged; max_batch / max_lift_points
/// refusals naming the limit; a 10^6 batch refused under the default max_batch.
#[test]
fn j_every_request_answered_limits_named() {
    harness("j");
}

/// Soak (issue 13 item 6): 3 clients calling back to back, a 4th sending undecodable and oversized
/// requests, the robot swapped every 2 s, client processes killed with SIGKILL mid-reply; every
/// answer checked against `geoflat eval` of the map it names, and every call of a live client
/// answered within 10 s. `GEOFLAT_SOAK_SECONDS` (default 20). It used to lose calls that RustDDS
/// had acknowledged: vendor/rustdds/PATCHES.md, patches 6 and 7.
#[test]
fn k_soak_several_clients_swaps_bad_requests_kill_9() {
    harness("k");
}

/// A client keeping 50 requests outstanding beside 3 calling one at a time: every call of the 3
/// answered (RustDDS's reliable reader served the writer with the lowest GUID first, and the
/// others' requests were evicted unread: vendor/rustdds/PATCHES.md, patch 6).
#[test]
fn m_a_busy_client_does_not_starve_the_others() {
    harness("m");
}

/// A request written before the node has matched the client's reply reader (the reader created
/// 250 ms after the request) is answered once the reader is matched, not written to nobody.
#[test]
fn n_a_reply_waits_for_the_clients_reply_reader() {
    harness("n");
}

/// A spatial robot (issue 10): the tilt-limited aerial manipulator (SE(3), S = S¹ × [0.2, π − 0.2])
/// served at 4 elements from its robot_description: the map's shape dimension, joints, winding and
/// (empty) singular set against map_json; 40 ToFlatOutput configurations of any attitude against
/// `geoflat eval` (1e-12); a 3-D LiftTrajectory (hover with yaw and a 3-D wobble, every world
/// derivative given) against `geoflat lift`'s 3-D samples (1e-9; the base's world twist from the
/// CLI's body twist by the harness's own rotation), its round trip through `geoflat eval`, and
/// bad points (non-unit quaternion, missing velocity, NaN) flagged by reason. The live stream and
/// /tf from /joint_states + 3-D /odom: tests/bag_live.rs `spatial_aerial_manipulator_with_3d_odometry_mcap`.
#[test]
fn s_spatial_robot_map_and_both_services() {
    harness("s");
}

#[test]
#[ignore = "benchmark: cargo test --release --test ros_node -- --ignored --nocapture bench"]
fn bench_to_flat_output_round_trip() {
    harness("bench");
}

#[test]
#[ignore = "benchmark: cargo test --release --test ros_node -- --ignored --nocapture bench_large"]
fn bench_large_replies_and_map() {
    harness("bench_large");
}

/// The same scenarios with real rclpy (ROS 2 Kilted wheels, default RMW Fast DDS), plus the mixed
/// test (a Fast DDS and a Cyclone DDS client, 1000 calls each at once) and nothing lost at
/// discovery (latched description before the node, bursts from new writers) and the parameter
/// services (from rclpy, and get_parameters from a Cyclone client) and the REP-2011 type hashes
/// of every endpoint (equal to rclpy's own endpoints' of the same types): tests/ros/test_rclpy.py
/// with the Python `GEOFLAT_RCLPY_PYTHON` and geoflat_msgs under `GEOFLAT_RCLPY_PREFIX`, both
/// made by tests/ros/build_rclpy_env.sh (.ci/test sets them). Prints how many checks ran.
#[test]
fn rclpy_fast_dds_scenarios_and_mixed_clients() {
    if std::env::var("GEOFLAT_SKIP_ROS").as_deref() == Ok("1") || std::env::var("GEOFLAT_SKIP_RCLPY").as_deref() == Ok("1") {
        eprintln!("rclpy scenarios skipped (GEOFLAT_SKIP_ROS / GEOFLAT_SKIP_RCLPY)");
        return;
    }
    let (Ok(py), Ok(prefix)) = (std::env::var("GEOFLAT_RCLPY_PYTHON"), std::env::var("GEOFLAT_RCLPY_PREFIX")) else {
        panic!(
            "GEOFLAT_RCLPY_PYTHON / GEOFLAT_RCLPY_PREFIX are not set: run `bash tests/ros/build_rclpy_env.sh` and set them \
             to .venv-rclpy/bin/python and target/rclpy_msgs (as .ci/test does), or set GEOFLAT_SKIP_RCLPY=1"
        )
    };
    let envs = [("LD_LIBRARY_PATH", format!("{prefix}/lib")), ("PYTHONPATH", format!("{prefix}/lib/python3.11/site-packages"))];
    let out = common::netns::run_script(
        &py,
        "tests/ros/test_rclpy.py",
        &["all", "mixed", "discovery", "params", "type_hashes"],
        &envs,
        Duration::from_secs(600),
        "rclpy scenarios",
    );
    // The whole suite skips with a line "skipped: ..." (no rclpy, no messages); a scenario that
    // needs what this transport lacks (raw-byte calls: i, j, k, m, n) says so indented, and scenario l
    // covers large replies through rclpy's own client.
    assert!(!out.lines().any(|l| l.starts_with("skipped")), "the rclpy suite did not run:\n{out}");
    let checks = out.lines().filter(|l| l.starts_with("ok ")).count();
    // "=== NAME: 4.5 s" closes each scenario that ran
    let scenarios: Vec<&str> = out
        .lines()
        .filter_map(|l| {
            let (name, rest) = l.strip_prefix("=== ")?.split_once(": ")?;
            rest.strip_suffix(" s")?.parse::<f64>().ok().map(|_| name)
        })
        .collect();
    let summary = format!("rclpy suite (ROS 2 Kilted rclpy, Fast DDS): {} scenarios run ({}), {checks} checks passed", scenarios.len(), scenarios.join(" "));
    println!("{summary}");
    // .ci/test prints it after the run (cargo test hides a passing test's output)
    let _ = std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/target/rclpy_suite_summary.txt"), format!("{summary}\n"));
    assert_eq!(scenarios, ["a", "b", "c", "d", "e", "f", "g", "i", "j", "k", "l", "m", "n", "s", "mixed", "discovery", "params", "type_hashes"], "{out}");
    assert!(out.lines().any(|l| l.starts_with("ok   [l] typed reply of 10 MB")), "large replies to rclpy not checked:\n{out}");
    assert!(checks >= 300, "only {checks} checks ran:\n{out}");
}

/// Parameters with bad values stop the node at start with a message naming them (exit code 2).
/// Run in a private network namespace too, in case a participant were ever started first.
#[test]
fn bad_parameters_are_refused_at_start() {
    if std::env::var("GEOFLAT_SKIP_ROS").as_deref() == Ok("1") {
        return;
    }
    let repo = env!("CARGO_MANIFEST_DIR");
    for (param, needle) in [
        ("input_reliability:=maybe", "`input_reliability` is 'maybe'"),
        ("base_pose_type:=imu", "`base_pose_type` is 'imu'"),
        ("pairing_tolerance:=-1.0", "`pairing_tolerance` must be a non-negative number"),
        ("world_frame:=[1, 2]", "`world_frame` must be a string"),
        ("max_batch:=0", "`max_batch` must be an integer in 1..="),
        ("max_lift_points:=many", "`max_lift_points` must be an integer in 1..="),
        ("max_reply_bytes:=1.5", "`max_reply_bytes` must be an integer in 1..="),
    ] {
        let out = Command::new("bash")
            .args([
                "tests/ros/run_in_netns.sh",
                env!("CARGO_BIN_EXE_geoflat"),
                "node",
                "--ros-args",
                "-p",
                "problem_file:=robots/planar_rocket.yaml",
                "-p",
                param,
            ])
            .current_dir(repo)
            .env_remove("GEOFLAT_IN_NETNS")
            .output()
            .expect("bash");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{param}: {err}");
        assert!(err.contains(needle), "{param}: expected '{needle}' in: {err}");
    }
}

/// Quiet and honest logs: with `--urdf` and every current `ROS_DISTRO` (and none), the node
/// serves, exits 0 on SIGTERM, logs no ERROR line, and never says it waits for /robot_description.
#[test]
fn clean_logs_for_every_ros_distro_and_urdf_flag() {
    if std::env::var("GEOFLAT_SKIP_ROS").as_deref() == Ok("1") {
        return;
    }
    let repo = env!("CARGO_MANIFEST_DIR");
    // inside the namespace: start the node, wait until it serves, SIGTERM it, print its log and code
    let script = r#"log=$(mktemp); "$0" node --urdf robots/planar_rocket.urdf --ros-args -p problem_file:=robots/planar_rocket.yaml 2>"$log" & p=$!
        for _ in $(seq 100); do grep -q "serving 'planar_rocket'" "$log" && break; sleep 0.1; done
        kill -TERM $p; wait $p; rc=$?; cat "$log"; rm -f "$log"; echo "exit=$rc""#;
    for distro in [None, Some("humble"), Some("jazzy"), Some("kilted"), Some("rolling")] {
        let mut cmd = Command::new("bash");
        cmd.args(["tests/ros/run_in_netns.sh", "bash", "-c", script, env!("CARGO_BIN_EXE_geoflat")]).current_dir(repo).env_remove("GEOFLAT_IN_NETNS");
        match distro {
            Some(d) => cmd.env("ROS_DISTRO", d),
            None => cmd.env_remove("ROS_DISTRO"),
        };
        let out = cmd.output().expect("bash");
        let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(text.contains("serving 'planar_rocket'"), "ROS_DISTRO={distro:?}: never served:\n{text}");
        assert!(text.contains("exit=0"), "ROS_DISTRO={distro:?}: exit code not 0:\n{text}");
        assert!(!text.contains("ERROR"), "ROS_DISTRO={distro:?}: an ERROR line:\n{text}");
        assert!(!text.contains("waiting for"), "ROS_DISTRO={distro:?}: --urdf given, yet 'waiting for':\n{text}");
    }
}
