//! `geoflat replay` on bags written by an independent implementation (the `rosbags` package, both
//! storages) from simulated flights of every shipped flat robot: the flat outputs equal the map's
//! evaluation of the recorded configurations to 1e-12 and the closed forms to the solver's
//! tolerance; `rosbags` reads the output bag back with the right types and stamps; damaged and
//! unsuitable bags each get their own message.
mod common;
use common::flight::{Recorded, fly, spec};
use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Option<String> {
    match std::env::var("GEOFLAT_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ if std::env::var("GEOFLAT_SKIP_BAGS").as_deref() == Ok("1") => None,
        _ => panic!("GEOFLAT_PYTHON (a Python with `rosbags`) is not set: run `bash .ci/setup` and the README's test command, or set GEOFLAT_SKIP_BAGS=1"),
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("geoflat-replay-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shipped(name: &str) -> (String, String) {
    (std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap(), std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap())
}

fn write_bag(py: &str, work: &Path, spec: &Value, storage: &str) -> PathBuf {
    let spec_path = work.join(format!("spec-{storage}.json"));
    std::fs::write(&spec_path, spec.to_string()).unwrap();
    let bag = work.join(format!("flight-{storage}"));
    let out = Command::new(py).args(["tests/bags/write_bag.py", spec_path.to_str().unwrap(), bag.to_str().unwrap(), "--storage", storage]).output().unwrap();
    assert!(out.status.success(), "write_bag.py: {}", String::from_utf8_lossy(&out.stderr));
    bag
}

fn replay(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_geoflat")).arg("replay").args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

fn read_bag(py: &str, bag: &Path) -> Value {
    let out = Command::new(py).args(["tests/bags/read_bag.py", bag.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "read_bag.py: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Replay a flight of `robot` in both storages; check against eval and `closed_form`.
fn check_robot(robot: &str, closed_form: &dyn Fn(&[f64], &Value) -> f64, closed_tol: f64) {
    let Some(py) = python() else { return };
    let (urdf, problem) = shipped(robot);
    let (_, ev) = solve(&urdf, &problem);
    let flight: Vec<Recorded> = fly(&ev, 9, 2.0, 100.0);
    let work = scratch(robot);
    let problem_path = format!("robots/{robot}.yaml");
    for storage in ["mcap", "sqlite3"] {
        let bag = write_bag(&py, &work, &spec(&ev, &urdf, &flight, Some(common::flight::T0 - 1_000_000_000)), storage);
        let out = work.join(format!("out-{storage}"));
        let (code, err) = replay(&[bag.to_str().unwrap(), "--problem", &problem_path, "--out", out.to_str().unwrap(), "-q"]);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains(&format!("{} flat outputs", flight.len())), "{err}");
        let back = read_bag(&py, &out);
        let types: Vec<(String, String)> =
            back["topics"].as_array().unwrap().iter().map(|t| (t["name"].as_str().unwrap().to_string(), t["type"].as_str().unwrap().to_string())).collect();
        assert!(
            types.contains(&("/geoflat/flat_output".into(), "geometry_msgs/msg/PoseStamped".into()))
                && types.contains(&("/tf".into(), "tf2_msgs/msg/TFMessage".into())),
            "{types:?}"
        );
        let poses: Vec<&Value> = back["messages"].as_array().unwrap().iter().filter(|m| m["topic"] == "/geoflat/flat_output").collect();
        let tfs: Vec<&Value> = back["messages"].as_array().unwrap().iter().filter(|m| m["topic"] == "/tf").collect();
        assert_eq!((poses.len(), tfs.len()), (flight.len(), flight.len()));
        let (mut worst_eval, mut worst_closed) = (0.0f64, 0.0f64);
        for ((r, p), tf) in flight.iter().zip(&poses).zip(&tfs) {
            let msg = &p["msg"];
            let ns = msg["header"]["stamp"]["sec"].as_i64().unwrap() * 1_000_000_000 + msg["header"]["stamp"]["nanosec"].as_i64().unwrap();
            assert_eq!(ns, r.stamp, "stamp");
            assert_eq!(msg["header"]["frame_id"], "world");
            let tr = &tf["msg"]["transforms"][0];
            assert_eq!(tr["child_frame_id"], "flat_output");
            assert_eq!(tr["header"]["stamp"], msg["header"]["stamp"]);
            let y = ev.flat_output(&r.q).planar();
            let pos = &msg["pose"]["position"];
            let (x, z) = (pos["x"].as_f64().unwrap(), pos["z"].as_f64().unwrap());
            assert_eq!(tr["transform"]["translation"]["x"].as_f64().unwrap(), x);
            worst_eval = worst_eval.max((x - y.t[0]).abs()).max((z - y.t[1]).abs());
            if ev.bundle.group.has_rotation() {
                let o = &msg["pose"]["orientation"];
                let a = 2.0 * o["y"].as_f64().unwrap().atan2(o["w"].as_f64().unwrap());
                worst_eval = worst_eval.max(geoflat::real::wrap_angle(a - y.angle).abs());
            }
            worst_closed = worst_closed.max(closed_form(&r.q, msg));
        }
        println!("{robot} ({storage}): {} flat outputs; vs eval {worst_eval:.1e}; vs closed form {worst_closed:.1e}", flight.len());
        assert!(worst_eval <= 1e-12, "{worst_eval:e}");
        assert!(worst_closed <= closed_tol, "{worst_closed:e}");
        // CSV carries the same numbers.
        let csv = work.join(format!("out-{storage}.csv"));
        let (code, err) = replay(&[bag.to_str().unwrap(), "--problem", &problem_path, "--csv", csv.to_str().unwrap(), "-q"]);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(&csv).unwrap();
        assert_eq!(text.lines().count(), flight.len() + 1);
        let first: Vec<f64> = text.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(first[2], poses[0]["msg"]["pose"]["position"]["x"].as_f64().unwrap());
    }
}

#[test]
fn planar_rocket_flight() {
    // Centre of oscillation: COM + J/(m r) b, b = (sin θ, cos θ) (J = 0.015, m = 0.5, r = 0.3).
    let d = 0.015 / (0.5 * 0.3);
    check_robot(
        "planar_rocket",
        &|q, msg| {
            let p = &msg["pose"]["position"];
            let (ex, ez) = (q[0] + d * q[2].sin(), q[1] + d * q[2].cos());
            (p["x"].as_f64().unwrap() - ex).hypot(p["z"].as_f64().unwrap() - ez)
        },
        1e-6 * d,
    );
}

#[test]
fn planar_aerial_manipulator_flight() {
    // The momentum-cost flat output's origin is the centre of mass.
    let (urdf, problem) = shipped("planar_aerial_manipulator");
    let (_, ev) = solve(&urdf, &problem);
    let model = ev.bundle.model.clone();
    check_robot(
        "planar_aerial_manipulator",
        &move |q, msg| {
            let c = model.com(&model.kinematics(q));
            let p = &msg["pose"]["position"];
            (p["x"].as_f64().unwrap() - c.x).hypot(p["z"].as_f64().unwrap() - c.z)
        },
        1e-7,
    );
}

#[test]
fn description_after_the_joint_states_and_damaged_or_unsuitable_bags() {
    let Some(py) = python() else { return };
    let (urdf, problem) = shipped("planar_rocket");
    let (_, ev) = solve(&urdf, &problem);
    let flight = fly(&ev, 3, 1.0, 100.0);
    let work = scratch("bad");
    // robot_description recorded after the first joint states: still used for all of them.
    let late = write_bag(&py, &work, &spec(&ev, &urdf, &flight, Some(flight[20].stamp + 1)), "mcap");
    let (code, err) = replay(&[late.to_str().unwrap(), "--problem", "robots/planar_rocket.yaml", "--csv", work.join("late.csv").to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains(&format!("{} flat outputs", flight.len())), "{err}");
    // No robot_description: its own message; --urdf mends it.
    let none = work.join("none");
    std::fs::create_dir_all(&none).unwrap();
    let nodesc = write_bag(&py, &none, &spec(&ev, &urdf, &flight, None), "sqlite3");
    let (code, err) = replay(&[nodesc.to_str().unwrap(), "--problem", "robots/planar_rocket.yaml", "--csv", work.join("n.csv").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("has no /robot_description message") && err.contains("--urdf"), "{err}");
    let (code, err) = replay(&[
        nodesc.to_str().unwrap(),
        "--problem",
        "robots/planar_rocket.yaml",
        "--urdf",
        "robots/planar_rocket.urdf",
        "--csv",
        work.join("n.csv").to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    // A truncated MCAP file: a warning, and what could be read is replayed.
    let good = write_bag(&py, &scratch("trunc"), &spec(&ev, &urdf, &flight, Some(common::flight::T0 - 1)), "mcap");
    let file = std::fs::read_dir(&good).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let cut = work.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let (code, err) = replay(&[cut.to_str().unwrap(), "--problem", "robots/planar_rocket.yaml", "--csv", work.join("cut.csv").to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning"), "{err}");
    let n: usize = err.split(" flat outputs").next().unwrap().rsplit(' ').next().unwrap().parse().unwrap();
    assert!(n > 10 && n < flight.len(), "{n} of {}: {err}", flight.len());
    // The joint-state topic with another type: named.
    let mut s = spec(&ev, &urdf, &flight[..5], Some(common::flight::T0 - 1));
    s["topics"][0]["type"] = "std_msgs/msg/String".into();
    for m in s["messages"].as_array_mut().unwrap() {
        if m["topic"] == "/joint_states" {
            m["msg"] = serde_json::json!({"data": "not a joint state"});
        }
    }
    let wrong = write_bag(&py, &scratch("wrong"), &s, "mcap");
    let (code, err) = replay(&[wrong.to_str().unwrap(), "--problem", "robots/planar_rocket.yaml", "--csv", work.join("w.csv").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("topic /joint_states has type std_msgs/msg/String, expected sensor_msgs/msg/JointState"), "{err}");
    // Not a bag at all.
    let junk = work.join("junk.mcap");
    std::fs::write(&junk, b"this is not a bag").unwrap();
    let (code, err) = replay(&[junk.to_str().unwrap(), "--problem", "robots/planar_rocket.yaml", "--csv", work.join("j.csv").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// The tilt-limited spatial aerial manipulator (G = SE(3)) solved at 4 elements: its problem file
/// with `elements: 4`, written to `work`.
pub fn spatial_problem(work: &Path) -> (String, PathBuf) {
    let text = std::fs::read_to_string("robots/spatial_aerial_manipulator_tilt_limited.yaml").unwrap().replace("elements: 8", "elements: 4");
    assert!(text.contains("elements: 4"));
    let path = work.join("spatial_tilt_limited_m4.yaml");
    std::fs::write(&path, &text).unwrap();
    (text, path)
}

/// A 3-D flight simulated by Pinocchio (tests/spatial_truth.py `fly`: ABA + RK4, 2 s at 50 Hz,
/// the attitude wobbling, the pan winding, the tilt swinging) recorded as a bag (joint states +
/// nav_msgs/Odometry with the full 3-D pose and body twist), replayed: the flat outputs equal
/// `geoflat eval` of the same map (`geoflat solve --out` of the same URDF and problem) on the
/// recorded configurations, and their origin is the system COM that Pinocchio computed.
#[test]
fn spatial_aerial_manipulator_flight() {
    let Some(py) = python() else { return };
    let urdf_path = "robots/spatial_aerial_manipulator_tilt_limited.urdf";
    let urdf = std::fs::read_to_string(urdf_path).unwrap();
    let work = scratch("spatial");
    let (problem, problem_path) = spatial_problem(&work);
    let (flight, truth) = common::flight::spatial_fly(urdf_path, problem_path.to_str().unwrap(), 2.0, 50.0, 3).expect("GEOFLAT_PYTHON");
    let (_, ev) = solve(&urdf, &problem);
    let tilts: Vec<f64> = flight.iter().map(|r| r.q[8]).collect();
    assert!(tilts.iter().all(|t| *t > 0.2 && *t < std::f64::consts::PI - 0.2), "the flight leaves S");
    // the map `geoflat eval` uses, and its answers on the recorded configurations
    let map = work.join("map.json");
    let out = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["solve", urdf_path, problem_path.to_str().unwrap(), "-q", "--out", map.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: String = flight
        .iter()
        .map(|r| {
            serde_json::json!({"base": {"position": &r.q[0..3], "orientation": &r.q[3..7]}, "joints": {"pan_joint": r.q[7], "tilt_joint": r.q[8]}}).to_string()
                + "\n"
        })
        .collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["eval", map.to_str().unwrap()])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(lines.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    let eval: Vec<Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(eval.len(), flight.len());
    let floats = |v: &Value| -> Vec<f64> { v.as_array().unwrap_or_else(|| panic!("{v}")).iter().map(|x| x.as_f64().unwrap()).collect() };
    for storage in ["mcap", "sqlite3"] {
        let bag = write_bag(&py, &work, &spec(&ev, &urdf, &flight, Some(common::flight::T0 - 1_000_000_000)), storage);
        let out = work.join(format!("out-{storage}"));
        let (code, err) = replay(&[bag.to_str().unwrap(), "--problem", problem_path.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains(&format!("{} flat outputs", flight.len())), "{err}");
        let back = read_bag(&py, &out);
        let msgs = back["messages"].as_array().unwrap();
        let poses: Vec<&Value> = msgs.iter().filter(|m| m["topic"] == "/geoflat/flat_output").collect();
        let tfs: Vec<&Value> = msgs.iter().filter(|m| m["topic"] == "/tf").collect();
        assert_eq!((poses.len(), tfs.len()), (flight.len(), flight.len()));
        let (mut worst_eval, mut worst_com, mut off_plane) = (0.0f64, 0.0f64, 0.0f64);
        for (k, ((r, p), tf)) in flight.iter().zip(&poses).zip(&tfs).enumerate() {
            let msg = &p["msg"];
            let ns = msg["header"]["stamp"]["sec"].as_i64().unwrap() * 1_000_000_000 + msg["header"]["stamp"]["nanosec"].as_i64().unwrap();
            assert_eq!(ns, r.stamp, "stamp");
            let tr = &tf["msg"]["transforms"][0];
            assert_eq!((tr["child_frame_id"].as_str(), tr["header"]["stamp"].clone()), (Some("flat_output"), msg["header"]["stamp"].clone()));
            let pos = [
                msg["pose"]["position"]["x"].as_f64().unwrap(),
                msg["pose"]["position"]["y"].as_f64().unwrap(),
                msg["pose"]["position"]["z"].as_f64().unwrap(),
            ];
            let o = &msg["pose"]["orientation"];
            let quat = [o["x"].as_f64().unwrap(), o["y"].as_f64().unwrap(), o["z"].as_f64().unwrap(), o["w"].as_f64().unwrap()];
            let tq = &tr["transform"]["rotation"];
            assert_eq!((tr["transform"]["translation"]["y"].as_f64(), tq["w"].as_f64(), tq["x"].as_f64()), (Some(pos[1]), Some(quat[3]), Some(quat[0])));
            let (ep, eq) = (floats(&eval[k]["position"]), floats(&eval[k]["orientation"]));
            let dq = (0..4).map(|i| (quat[i] - eq[i]).abs()).fold(0.0, f64::max).min((0..4).map(|i| (quat[i] + eq[i]).abs()).fold(0.0, f64::max));
            worst_eval = worst_eval.max((0..3).map(|i| (pos[i] - ep[i]).abs()).fold(dq, f64::max));
            let com = floats(&truth[k]["com"]["position"]);
            worst_com = worst_com.max((0..3).map(|i| (pos[i] - com[i]).abs()).fold(0.0, f64::max));
            off_plane = off_plane.max(pos[1].abs()).max(quat[0].abs());
        }
        println!(
            "spatial_aerial_manipulator_tilt_limited ({storage}): {} flat outputs; vs geoflat eval {worst_eval:.1e}; origin vs Pinocchio's COM {worst_com:.1e}",
            flight.len()
        );
        assert!(worst_eval <= 1e-12, "{worst_eval:e}");
        assert!(worst_com <= 1e-9, "{worst_com:e}");
        assert!(off_plane > 1e-3, "the flight stayed planar ({off_plane:e}): not a 3-D test");
    }
}
