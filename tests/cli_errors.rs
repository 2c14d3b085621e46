//! Bad input: each gets its own clear message and exit code 2, never a panic.
use std::process::Command;

fn run(urdf: &str, problem: &str) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("geoflat-err-{}-{}", std::process::id(), rand_tag(urdf, problem)));
    std::fs::create_dir_all(&dir).unwrap();
    let (u, p) = (dir.join("r.urdf"), dir.join("p.yaml"));
    std::fs::write(&u, urdf).unwrap();
    std::fs::write(&p, problem).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_geoflat")).args(["solve", u.to_str().unwrap(), p.to_str().unwrap(), "-q"]).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).to_string())
}

fn rand_tag(a: &str, b: &str) -> u64 {
    a.bytes().chain(b.bytes()).fold(1469598103934665603u64, |h, c| (h ^ c as u64).wrapping_mul(1099511628211))
}

fn rocket() -> String {
    std::fs::read_to_string("robots/planar_rocket.urdf").unwrap()
}
fn rocket_problem() -> String {
    std::fs::read_to_string("robots/planar_rocket.yaml").unwrap()
}

fn expect(urdf: &str, problem: &str, needle: &str) {
    let (code, err) = run(urdf, problem);
    assert_eq!(code, 2, "exit code for '{needle}': {err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn malformed_urdf() {
    expect("<robot name='x'><link name='a'>", &rocket_problem(), "malformed URDF");
    expect("", &rocket_problem(), "URDF is empty");
}

#[test]
fn unknown_joint_in_symmetry() {
    expect(&rocket(), &rocket_problem().replace("symmetry: [base_x, base_z]", "symmetry: [base_x, base_q]"), "unknown joint 'base_q'");
}

#[test]
fn joint_missing_from_base() {
    expect(
        &rocket(),
        &rocket_problem().replace("base: {joints: [base_x, base_z, base_pitch]}", "base: {joints: [base_x, base_pitch]}"),
        "missing from base.joints",
    );
}

#[test]
fn rank_mismatch() {
    let p = rocket_problem().replace("directions: [[1, 0, 0], [0, 0, 1]]", "directions: [[0, 0, 1]]");
    expect(&rocket(), &p, "rank F = 1 but dim G = 2");
    // an out-of-plane direction contributes nothing
    let p = rocket_problem().replace("directions: [[1, 0, 0], [0, 0, 1]]", "directions: [[0, 1, 0], [0, 0, 1]]");
    expect(&rocket(), &p, "rank F = 1 but dim G = 2");
}

#[test]
fn unknown_link_in_actuator() {
    expect(&rocket(), &rocket_problem().replace("link: base_link", "link: nozzle"), "unknown link 'nozzle'");
}

#[test]
fn spatial_free_flyer_shape_space_cannot_be_meshed() {
    let am = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").unwrap();
    let p = "base: {free_flyer: spatial}\nsymmetry: translation\nactuators:\n  - {name: t, joint: arm_joint}\n";
    expect(&am, p, "SO(3)");
}

#[test]
fn zero_inertia() {
    let u = rocket()
        .replace("<mass value=\"0.5\"/>", "<mass value=\"0\"/>")
        .replace("ixx=\"0.015\" ixy=\"0\" ixz=\"0\" iyy=\"0.015\" iyz=\"0\" izz=\"0.015\"", "ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"");
    expect(&u, &rocket_problem(), "no link has a mass");
    let u = rocket().replace("ixx=\"0.015\" ixy=\"0\" ixz=\"0\" iyy=\"0.015\"", "ixx=\"0.015\" ixy=\"0\" ixz=\"0\" iyy=\"-0.015\"");
    expect(&u, &rocket_problem(), "not positive semidefinite");
    let u = rocket().replace("iyy=\"0.015\"", "iyy=\"0\"").replace("ixx=\"0.015\"", "ixx=\"0\"").replace("izz=\"0.015\"", "izz=\"0\"");
    expect(&u, &rocket_problem(), "mass matrix is singular");
}

#[test]
fn bad_problem_file() {
    expect(&rocket(), "base: {joints: [base_x]}\nsymmetry: [base_x]\nactuators: []\n", "no actuators");
    expect(&rocket(), &rocket_problem().replace("elements: 8", "elments: 8"), "unknown field `elments`");
    expect(&rocket(), &rocket_problem().replace("cost: momentum", "cost: speed"), "malformed problem file");
}

#[test]
fn eval_bad_lines_keep_the_stream_going() {
    let dir = std::env::temp_dir().join(format!("geoflat-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let map = dir.join("map.json");
    let st = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["solve", "robots/planar_rocket.urdf", "robots/planar_rocket.yaml", "-q", "--out", map.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success());
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoflat"))
        .args(["eval", map.to_str().unwrap()])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"{\"joints\": {\"base_x\": 1, \"base_z\": 2, \"base_pitch\": 0}}\nnot json\n{\"joints\": {\"base_x\": 1}}\n{\"joints\": {\"base_x\": 1, \"base_z\": 2, \"base_pitch\": 0, \"arm\": 1}}\n{\"joints\": {\"base_x\": 0, \"base_z\": 0, \"base_pitch\": 1.5707963267948966}}\n{\"joints\": {\"base_x\": 1, \"base_z\": 2, \"base_pitch\": 0}, \"joint_velocities\": {\"base_pitchh\": 1}}\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 6);
    let p = lines[0]["position"].as_array().unwrap();
    assert!((p[0].as_f64().unwrap() - 1.0).abs() < 1e-6 && (p[2].as_f64().unwrap() - 2.1).abs() < 1e-6, "{p:?}");
    assert!(lines[1]["error"].as_str().unwrap().contains("bad configuration"));
    assert!(lines[2]["error"].as_str().unwrap().contains("missing joint position(s): base_z, base_pitch"));
    assert!(lines[3]["error"].as_str().unwrap().contains("unknown joint 'arm'"));
    let p = lines[4]["position"].as_array().unwrap();
    assert!((p[0].as_f64().unwrap() - 0.1).abs() < 1e-6 && p[2].as_f64().unwrap().abs() < 1e-6, "{p:?}");
    // An unknown rate names the known ones (the same parser as a spatial map's, rates not given 0).
    let e = lines[5]["error"].as_str().unwrap();
    assert!(e.contains("unknown rate 'base_pitchh'") && e.contains("base_pitch"), "{e}");
}
