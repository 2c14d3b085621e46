//! Real robot descriptions: URDF quirks that do not touch the dynamics are read (and give the same
//! model and flat output as the clean file); what the dynamics cannot use is refused with a
//! message that names the element and its line.
mod common;
use common::*;
use geoflat::io::urdf::{BaseRequest, FreeFlyer, parse, read};
use geoflat::map::build_bundle;
use geoflat::model::Model;
use geoflat::problem::Problem;
use std::process::Command;

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("tests/data/urdf/{name}")).unwrap()
}

/// The error message of a URDF read.
fn urdf_error(text: &str, request: BaseRequest) -> String {
    match read(text, request) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn expect_all(msg: &str, needles: &[&str]) {
    for n in needles {
        assert!(msg.contains(n), "expected '{n}' in: {msg}");
    }
    assert!(!msg.contains("custom:") && !msg.contains("(all)") && !msg.contains("(model)"), "{msg}");
}

/// Every link's mass, COM, inertia and every joint's kind, axis, origin, limits, by name.
fn same_model(a: &Model, b: &Model) {
    assert_eq!(a.links.len(), b.links.len());
    assert_eq!(a.joints.len(), b.joints.len());
    assert_eq!(a.coords.len(), b.coords.len());
    for (x, y) in a.links.iter().zip(&b.links) {
        assert_eq!(x.name, y.name);
        assert_eq!((x.mass, x.com, x.inertia, x.parent_joint), (y.mass, y.com, y.inertia, y.parent_joint), "link {}", x.name);
    }
    for (x, y) in a.joints.iter().zip(&b.joints) {
        assert_eq!(x.name, y.name);
        assert_eq!((x.kind, x.parent, x.child, x.coord(), x.is_virtual), (y.kind, y.parent, y.child, y.coord(), y.is_virtual), "joint {}", x.name);
        assert_eq!((x.origin_rot, x.origin_pos, x.axis, x.limits), (y.origin_rot, y.origin_pos, y.axis, y.limits), "joint {}", x.name);
    }
    assert_eq!(a.support, b.support);
}

/// The aerial manipulator of the closed-form tests with visual / material / Gazebo noise.
fn noisy_am(extra_root_joint: &str) -> String {
    am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25)
        .replace(
            r#"<robot name="am">"#,
            &format!(
                r#"<robot name="am" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <gazebo reference="base_link"><material>Gazebo/Blue</material><plugin name="p" filename="libp.so"><a><b><c>1</c></b></a></plugin></gazebo>
  <transmission name="t"><type>transmission_interface/SimpleTransmission</type><joint name="arm_joint"/></transmission>
  <frame name="camera" link="base_link" xyz="0 0 0.1"/>
  {extra_root_joint}"#
            ),
        )
        .replace(
            r#"<link name="arm_link">"#,
            r#"<link name="arm_link"><visual><geometry><mesh filename="package://am/arm.dae" scale=".00254"/></geometry><material><color rgba="1 0 0 1"/></material></visual><collision><geometry><box size="0.1 0.1 0.5"/></geometry></collision>"#,
        )
}

#[test]
fn visual_material_gazebo_quirks_are_ignored() {
    let clean = parse(&am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25), Some(FreeFlyer::Planar)).unwrap();
    let noisy = read(&noisy_am(""), BaseRequest::FreeFlyer(FreeFlyer::Planar)).unwrap();
    same_model(&clean, &noisy.model);
    assert!(noisy.warnings.is_empty(), "{:?}", noisy.warnings);
}

#[test]
fn floating_root_joint_is_the_free_flyer() {
    let clean = parse(&am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25), Some(FreeFlyer::Planar)).unwrap();
    // world is never declared (Drake / ROS style) and the joint is floating.
    let floating = noisy_am(r#"<joint name="floating_base" type="floating"><parent link="world"/><child link="base_link"/></joint>"#);
    let u = read(&floating, BaseRequest::FreeFlyer(FreeFlyer::Planar)).unwrap();
    same_model(&clean, &u.model);
    assert_eq!(u.root_joint.as_deref(), Some("floating_base"));
    // The same flat output as the clean robot, solved end to end.
    let problem = am_problem(4, "momentum", "auto");
    let (a, ea) = solve(&am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25), &problem);
    let (b, eb) = solve(&floating, &problem);
    assert_eq!(a.section.verdict.verdict, b.section.verdict.verdict);
    assert_eq!(a.section.verdict.cost, b.section.verdict.cost);
    for s in [0.0, 1.0, 2.5] {
        let c: geoflat::map::ConfigurationInput = serde_json::from_value(
            serde_json::json!({"base": {"position": [0.3, 0.0, 1.0], "orientation": [0.0, 0.2f64.sin(), 0.0, 0.2f64.cos()]}, "joints": {"arm_joint": s}}),
        )
        .unwrap();
        let (ya, yb) = (ea.evaluate(&c).unwrap(), eb.evaluate(&c).unwrap());
        assert_eq!(serde_json::to_value(ya).unwrap(), serde_json::to_value(yb).unwrap());
    }
    // Without a base in the problem, a floating joint is the spatial free-flyer (nq = nv + 1: the
    // unit quaternion), the same model as `base: {free_flyer: spatial}` gives.
    let spatial = read(&floating, BaseRequest::FromUrdf).unwrap().model;
    let declared = read(&floating, BaseRequest::FreeFlyer(FreeFlyer::Spatial)).unwrap().model;
    assert_eq!((spatial.nq(), spatial.nv()), (declared.nq(), declared.nv()));
    assert_eq!(spatial.nq(), spatial.nv() + 1);
    assert!(spatial.joints.iter().any(|j| j.kind == geoflat::model::JointKind::Floating));
    // A problem that lists base joints contradicts a floating root.
    let msg = urdf_error(&floating, BaseRequest::Joints);
    expect_all(&msg, &["joint 'floating_base'", "free_flyer: planar"]);
}

#[test]
fn planar_root_joint_is_a_planar_free_flyer_without_a_problem_base() {
    let planar = noisy_am(r#"<joint name="plane" type="planar"><parent link="world"/><child link="base_link"/><axis xyz="0 1 0"/></joint>"#);
    let clean = parse(&am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25), Some(FreeFlyer::Planar)).unwrap();
    let u = read(&planar, BaseRequest::FromUrdf).unwrap();
    assert_eq!(u.free_flyer, Some(FreeFlyer::Planar));
    same_model(&clean, &u.model);
    // A problem without `base` solves it.
    let problem = am_problem(4, "momentum", "arm_link").replace("base: {free_flyer: planar}\n", "");
    let pr = Problem::parse(&problem).unwrap();
    assert!(pr.base.free_flyer.is_none() && pr.base.joints.is_none());
    let (m, _) = solve(&planar, &problem);
    assert_eq!(m.section.verdict.verdict, geoflat::section::VerdictKind::Flat);
    // A planar joint whose plane is not x–z is refused, named.
    let tilted = planar.replace(r#"<axis xyz="0 1 0"/></joint>"#, r#"<axis xyz="0 0 1"/></joint>"#);
    let msg = urdf_error(&tilted, BaseRequest::FromUrdf);
    expect_all(&msg, &["joint 'plane' (line", "planar with normal", "along y"]);
    // A problem without base for a fixed-root URDF says what to write.
    let e = build_bundle(
        &rocket_urdf(1.0, 0.1, 0.3),
        &Problem::parse(&rocket_problem(0.3, 4, "auto").replace("base: {joints: [base_x, base_z, base_pitch]}\n", "")).unwrap(),
    );
    expect_all(&e.err().map(|e| e.to_string()).unwrap_or_default(), &["no `base`", "base: {joints: [...]}"]);
}

#[test]
fn undeclared_world_and_unlimited_prismatic_joints() {
    let clean = rocket_urdf(2.0, 0.3, 0.4);
    let drake = clean.replace(r#"<link name="world"/>"#, "").replace(r#"<limit lower="-100" upper="100" effort="0" velocity="1"/>"#, "");
    let a = parse(&clean, None).unwrap();
    let b = parse(&drake, None).unwrap();
    assert_eq!(b.links[0].name, "world");
    assert_eq!(b.joints[0].limits, None);
    assert_eq!(a.joints[0].limits, Some((-100.0, 100.0)));
    // Limits of symmetry joints play no part: the same flat output.
    let problem = rocket_problem(0.4, 4, "auto");
    let (ma, _) = solve(&clean, &problem);
    let (mb, _) = solve(&drake, &problem);
    assert_eq!(ma.section.coefficients, mb.section.coefficients);
    // `<limit effort velocity>` alone (urdfdom's lower = upper = 0) bounds nothing either.
    let effort_only = clean.replace(r#"<limit lower="-100" upper="100" effort="0" velocity="1"/>"#, r#"<limit effort="10" velocity="1"/>"#);
    assert_eq!(parse(&effort_only, None).unwrap().joints[0].limits, None);
    // A shape coordinate on an interval needs its limits, and says so.
    let slider = r#"<robot name="slider">
  <link name="world"/><link name="cart"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="bob"><inertial><mass value="0.2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="base_x" type="prismatic"><parent link="world"/><child link="cart"/><axis xyz="1 0 0"/></joint>
  <joint name="lift" type="prismatic"><parent link="cart"/><child link="bob"/><axis xyz="0 0 1"/></joint>
</robot>"#;
    let pr = Problem::parse("base: {joints: [base_x]}\nsymmetry: [base_x]\nactuators:\n  - {name: push, joint: base_x}\n").unwrap();
    let msg = build_bundle(slider, &pr).err().map(|e| e.to_string()).unwrap_or_default();
    expect_all(&msg, &["shape joint 'lift'", "line 5", "<limit lower", "upper"]);
}

#[test]
fn planar_robots_with_offsets_along_y_are_planar() {
    let acrobot = parse(&fixture("acrobot_drake_style.urdf"), None).unwrap();
    assert_eq!(acrobot.planarity(), Ok(()));
    assert_eq!(acrobot.nq(), 2);
    let glider = read(&fixture("glider_offplane_com.urdf"), BaseRequest::FromUrdf).unwrap();
    assert_eq!(glider.model.planarity(), Ok(()));
    assert_eq!(glider.free_flyer, Some(FreeFlyer::Planar));
    assert_eq!(glider.root_joint.as_deref(), Some("planar_base"));
    let names: Vec<&str> = (0..glider.model.nq()).map(|c| glider.model.coord_name(c)).collect();
    assert_eq!(names, ["free_flyer_x", "free_flyer_z", "free_flyer_pitch", "elevator_pin", "trim"]);
    // The joint that leaves the plane is named, with its line and axis.
    let bad = fixture("acrobot_drake_style.urdf").replacen(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0.6 0.8"/>"#, 1);
    let msg = parse(&bad, None).unwrap().planarity().unwrap_err();
    expect_all(&msg, &["joint 'shoulder' (line 46)", "revolute", "(0.000, 0.600, 0.800)", "along ±y"]);
    let bad = fixture("glider_offplane_com.urdf").replace(r#"<origin xyz="0.05 -0.002 0"/>"#, r#"<origin xyz="0.05 -0.002 0" rpy="0.3 0 0"/>"#);
    let msg = parse(&bad, None).unwrap().planarity().unwrap_err();
    expect_all(&msg, &["joint 'trim' (line 40)", "y axis"]);
    let bad = fixture("glider_offplane_com.urdf").replace(r#"<axis xyz="1 0 0"/>"#, r#"<axis xyz="0 1 0"/>"#);
    let msg = parse(&bad, None).unwrap().planarity().unwrap_err();
    expect_all(&msg, &["joint 'trim'", "prismatic", "perpendicular to y"]);
}

#[test]
fn a_symmetry_that_gravity_breaks_is_refused() {
    let acrobot = fixture("acrobot_drake_style.urdf");
    let problem = "base: {joints: [shoulder]}\nsymmetry: [shoulder]\nactuators:\n  - {name: elbow, joint: elbow}\n";
    let msg = build_bundle(&acrobot, &Problem::parse(problem).unwrap()).err().map(|e| e.to_string()).unwrap_or_default();
    expect_all(&msg, &["the symmetry is not one", "'shoulder'", "potential"]);
    // Without gravity the same rotation is a symmetry (and then the group is what is unsupported).
    let msg = build_bundle(&acrobot, &Problem::parse(&format!("gravity: [0, 0, 0]\n{problem}")).unwrap()).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(!msg.contains("symmetry is not one"), "{msg}");
    // Gravity out of the plane of a planar robot.
    let msg = build_bundle(&rocket_urdf(1.0, 0.1, 0.3), &Problem::parse(&format!("gravity: [0, -9.81, 0]\n{}", rocket_problem(0.3, 4, "auto"))).unwrap())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    expect_all(&msg, &["gravity", "along y", "x–z plane"]);
    // Zero or upward gravity: accepted, with a warning.
    let rocket = rocket_urdf(1.0, 0.1, 0.3);
    for (g, needle) in [("[0, 0, 0]", "gravity is zero"), ("[0, 0, 9.81]", "points up")] {
        let b = build_bundle(&rocket, &Problem::parse(&format!("gravity: {g}\n{}", rocket_problem(0.3, 4, "auto"))).unwrap()).unwrap();
        assert!(b.warnings.iter().any(|w| w.contains(needle)), "{g}: {:?}", b.warnings);
    }
    // Gravity along a translation of G is absorbed (the cart-pole: along none, and invariant).
    assert!(build_bundle(&cartpole_urdf(1.0, 0.1, 0.008, 0.5), &Problem::parse(CARTPOLE_PROBLEM).unwrap()).is_ok());
    // The actuation must be G-equivariant: a push along a world axis with a rotation in G.
    let problem = am_problem(4, "momentum", "auto") + "";
    let problem = problem.replace("  - {name: arm, joint: arm_joint}\n", "  - {name: arm, joint: arm_joint}\n  - {name: side, joint: free_flyer_x}\n");
    let msg = build_bundle(&am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25), &Problem::parse(&problem).unwrap()).err().map(|e| e.to_string()).unwrap_or_default();
    expect_all(&msg, &["actuator 'side'", "'free_flyer_x'", "'free_flyer_pitch'", "not G-equivariant"]);
}

#[test]
fn refusals_name_the_element_and_line() {
    let r = BaseRequest::FromUrdf;
    let rocket = rocket_urdf(1.0, 0.1, 0.3);
    // No inertials at all.
    let msg = urdf_error(
        r#"<robot name="ghost"><link name="a"/><link name="b"/><joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/></joint></robot>"#,
        r,
    );
    expect_all(&msg, &["no link has a mass", "<inertial>", "massless here: a, b"]);
    // Masses and inertias.
    let msg = urdf_error(&rocket.replace(r#"<mass value="1"/>"#, r#"<mass value="1e-300"/>"#), r);
    expect_all(&msg, &["link 'base_link'", "1e-300", "line 3"]);
    let msg = urdf_error(&rocket.replace(r#"<mass value="1"/>"#, r#"<mass value="-2"/>"#), r);
    expect_all(&msg, &["link 'base_link'", "negative"]);
    let msg = urdf_error(&rocket.replace(r#"ixx="0.1" ixy="0""#, r#"ixx="-0.1" ixy="0""#), r);
    expect_all(&msg, &["link 'base_link'", "not positive semidefinite", "line 3"]);
    let msg = urdf_error(&rocket.replace(r#"<mass value="1"/>"#, r#"<mass/>"#), r);
    expect_all(&msg, &["link 'base_link' (line 3)", "<mass> has no value attribute"]);
    let msg = urdf_error(&rocket.replace(r#"<mass value="1"/>"#, ""), r);
    expect_all(&msg, &["link 'base_link' (line 3)", "no <mass>"]);
    // Origins and axes.
    let msg = urdf_error(&rocket.replace(r#"<origin xyz="0 0 -0.3"/>"#, r#"<origin xyz="0 0 -0.3" rpy="1e308 0 0"/>"#), r);
    expect_all(&msg, &["joint 'mount' (line 8)", "rpy", "100 rad"]);
    let msg = urdf_error(&rocket.replace(r#"<origin xyz="0 0 -0.3"/>"#, r#"<origin xyz="0 0"/>"#), r);
    expect_all(&msg, &["joint 'mount' (line 8)", "needs 3 numbers, found 2"]);
    let msg = urdf_error(&rocket.replace(r#"<origin xyz="0 0 -0.3"/>"#, r#"<origin xyz="0 0 nan"/>"#), r);
    expect_all(&msg, &["joint 'mount' (line 8)", "finite"]);
    let msg = urdf_error(&rocket.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#), r);
    expect_all(&msg, &["joint 'base_pitch' (line 7)", "zero"]);
    // Tree structure.
    let msg = urdf_error(&rocket.replace(r#"<parent link="z_link"/>"#, r#"<parent link="zlink"/>"#), r);
    expect_all(&msg, &["unknown parent link 'zlink'", "joint 'base_pitch' (line 7)", "known: world"]);
    let msg = urdf_error(&rocket.replace(r#"<link name="thrust_point"/>"#, r#"<link name="thrust_point"/><link name="x_link"/>"#), r);
    expect_all(&msg, &["link 'x_link' is defined twice", "lines 2 and 4"]);
    let msg = urdf_error(&rocket.replace(r#"<link name="thrust_point"/>"#, r#"<link name="thrust_point"/><link name="loose"/>"#), r);
    expect_all(&msg, &["not one tree", "link 'loose' (line 4)"]);
    let msg = urdf_error(&rocket.replace(r#"<link name="thrust_point"/>"#, r#"<link/>"#), r);
    expect_all(&msg, &["<link> at line 4 has no name"]);
    let msg = urdf_error(&rocket.replace(r#"type="fixed""#, r#"type="weld""#), r);
    expect_all(&msg, &["joint 'mount' (line 8)", "'weld' is not a URDF joint type"]);
    let msg = urdf_error(&rocket.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 1 0"/><mimic joint="base_x"/>"#), r);
    expect_all(&msg, &["joint 'base_pitch' (line 7)", "mimics joint 'base_x'"]);
    let msg = urdf_error(&rocket.replace(r#"type="fixed""#, r#"type="floating""#), r);
    expect_all(&msg, &["joint 'mount' (line 8)", "only the base may float"]);
    // Documents that are not one URDF.
    let msg = urdf_error(&rocket.replace("<robot ", "<robott ").replace("</robot>", "</robott>"), r);
    expect_all(&msg, &["root element is <robott> (line 1)", "<robot>"]);
    let msg = urdf_error(&format!("{rocket}\n{rocket}"), r);
    expect_all(&msg, &["not well formed", "10:"]);
    let msg = urdf_error(&format!("<robot name='x'>{}{}</robot>", "<a>".repeat(100_000), "</a>".repeat(100_000)), r);
    expect_all(&msg, &["nested more than 256 deep"]);
    let msg = urdf_error(r#"<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="m" value="1"/><link name="a"/></robot>"#, r);
    expect_all(&msg, &["<xacro:property> at line 1", "expand the file first"]);
}

#[test]
fn accepted_with_a_warning() {
    let rocket = rocket_urdf(1.0, 0.1, 0.3);
    let unit = parse(&rocket, None).unwrap();
    let u = read(&rocket.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 2 0"/>"#), BaseRequest::FromUrdf).unwrap();
    same_model(&unit, &u.model);
    assert!(u.warnings.iter().any(|w| w.contains("joint 'base_pitch' (line 7)") && w.contains("not a unit vector")), "{:?}", u.warnings);
    let u = read(
        &rocket.replace(r#"ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1""#, r#"ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.5""#),
        BaseRequest::FromUrdf,
    )
    .unwrap();
    assert!(u.warnings.iter().any(|w| w.contains("link 'base_link' (line 3)") && w.contains("triangle inequality")), "{:?}", u.warnings);
    let u =
        read(&rocket.replace("<link name=\"thrust_point\"/>", "<link name=\"thrust_point\"/><sensor name=\"imu\"/><camera/>"), BaseRequest::FromUrdf).unwrap();
    assert_eq!(u.warnings, ["ignored unknown elements <sensor>, <camera> in <robot>"]);
    // A world weld with an offset gives way to a declared free-flyer, whose coordinates are the
    // body's pose in the world.
    let am = am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25);
    let welded = am.replace(
        r#"<robot name="am">"#,
        r#"<robot name="am"><joint name="weld" type="fixed"><parent link="world"/><child link="base_link"/><origin xyz="0 0 1"/></joint>"#,
    );
    let u = read(&welded, BaseRequest::FreeFlyer(FreeFlyer::Planar)).unwrap();
    same_model(&parse(&am, Some(FreeFlyer::Planar)).unwrap(), &u.model);
    assert!(u.warnings.iter().any(|w| w.contains("joint 'weld' (line 1) welds 'base_link' to the world")), "{:?}", u.warnings);
    assert!(u.warnings.iter().any(|w| w.contains("<origin> is ignored")), "{:?}", u.warnings);
    // A world root holding the robot by a joint is no free-flyer body.
    let held = am.replace(
        r#"<robot name="am">"#,
        r#"<robot name="am"><joint name="pin" type="continuous"><parent link="world"/><child link="base_link"/><axis xyz="0 1 0"/></joint>"#,
    );
    let msg = urdf_error(&held, BaseRequest::FreeFlyer(FreeFlyer::Planar));
    expect_all(&msg, &["link 'world'", "a free-flyer needs the robot's body as the root"]);
}

#[test]
fn a_long_chain_of_fixed_links_reads_in_linear_time() {
    let n = 50_000;
    let mut s = String::from(
        r#"<robot name="chain"><link name="l0"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#,
    );
    for i in 1..n {
        s += &format!(r#"<link name="l{i}"/><joint name="j{i}" type="fixed"><parent link="l{}"/><child link="l{i}"/><origin xyz="0 0 0.001"/></joint>"#, i - 1);
    }
    s += "</robot>";
    let m = parse(&s, Some(FreeFlyer::Planar)).unwrap();
    assert_eq!(m.links.len(), n + 3);
    assert!(m.support[3..].iter().all(|s| s == &[0, 1, 2]));
}

/// `solve --json` answers a failure on stdout too.
#[test]
fn solve_json_failure_is_json() {
    let dir = std::env::temp_dir().join(format!("geoflat-urdf-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (u, p) = (dir.join("r.urdf"), dir.join("p.yaml"));
    std::fs::write(&u, rocket_urdf(1.0, 0.1, 0.3).replace("<robot ", "<robott ").replace("</robot>", "</robott>")).unwrap();
    std::fs::write(&p, rocket_problem(0.3, 4, "auto")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_geoflat")).args(["solve", u.to_str().unwrap(), p.to_str().unwrap(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(v["kind"], "urdf");
    assert!(v["error"].as_str().unwrap().contains("<robott>"), "{v}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("geoflat: error: malformed URDF"));
    // Success carries the reader's warnings.
    std::fs::write(&u, rocket_urdf(1.0, 0.1, 0.3).replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 3 0"/>"#)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_geoflat")).args(["solve", u.to_str().unwrap(), p.to_str().unwrap(), "--json"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert!(v["warnings"][0].as_str().unwrap().contains("not a unit vector"), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

mod noise {
    //! Property: a random valid URDF tree with random lenient noise (visuals, collisions, unnamed
    //! materials, Gazebo and transmission blocks, Drake frames, comments, unknown elements and
    //! attributes) gives exactly the model of the clean file.
    use super::*;
    use proptest::prelude::*;

    #[derive(Clone, Debug)]
    struct Body {
        parent: usize,
        kind: usize,
        mass: f64,
        moments: [f64; 3],
        com: [f64; 3],
        rpy: [f64; 3],
        xyz: [f64; 3],
        axis: [f64; 3],
    }

    fn body() -> impl Strategy<Value = Body> {
        (
            any::<prop::sample::Index>(),
            0usize..4,
            0.1f64..3.0,
            prop::array::uniform3(0.01f64..0.2),
            prop::array::uniform3(-0.3f64..0.3),
            prop::array::uniform3(-1.0f64..1.0),
            prop::array::uniform3(-0.5f64..0.5),
            prop::array::uniform3(-1.0f64..1.0),
        )
            .prop_map(|(p, kind, mass, a, com, rpy, xyz, axis)| Body {
                parent: p.index(1 << 20),
                kind,
                mass,
                // Physical principal moments from three positive numbers.
                moments: [a[1] + a[2], a[0] + a[2], a[0] + a[1]],
                com,
                rpy,
                xyz,
                axis: if axis.iter().map(|x| x * x).sum::<f64>() < 1e-2 { [0.0, 1.0, 0.0] } else { axis },
            })
    }

    /// Noise snippets that carry nothing for the dynamics.
    const INSIDE_LINK: &[&str] = &[
        r#"<visual><origin xyz="0 0 0.1"/><geometry><mesh filename="package://r/m.dae" scale=".00254"/></geometry><material><color rgba="1 0 0 1"/></material></visual>"#,
        r#"<collision name="c"><geometry><box size="0.1 0.2 0.3"/></geometry></collision>"#,
        r#"<visual><geometry><cylinder radius="0.1" length="0.2"/></geometry><material name=""/></visual>"#,
        "<!-- a comment with <link name=\"fake\"/> inside -->",
        r#"<self_collision_checking/>"#,
    ];
    const INSIDE_JOINT: &[&str] = &[
        r#"<dynamics damping="0.7" friction="0.1"/>"#,
        r#"<safety_controller k_velocity="10" soft_lower_limit="-1" soft_upper_limit="1"/>"#,
        r#"<calibration rising="0.0"/>"#,
        "<!-- calibrated 2019 -->",
    ];
    const TOP: &[&str] = &[
        r#"<material name="orange"><color rgba="1 0.5 0 1"/></material>"#,
        r#"<gazebo reference="l0"><material>Gazebo/Orange</material><mu1>0.2</mu1></gazebo>"#,
        r#"<transmission name="t"><type>transmission_interface/SimpleTransmission</type><joint name="j0"><hardwareInterface>EffortJointInterface</hardwareInterface></joint></transmission>"#,
        r#"<frame name="tool" link="l0" xyz="0 0 0.2" rpy="0 0 0"/>"#,
        "<!-- top-level comment -->",
    ];

    fn urdf(bodies: &[Body], noise: &[usize]) -> String {
        let mut k = 0usize;
        let mut pick = |set: &[&'static str]| -> &'static str {
            k += 1;
            match noise.get(k) {
                Some(&n) if n % 3 != 0 => set[n % set.len()],
                _ => "",
            }
        };
        let num = |v: &[f64; 3]| format!("{} {} {}", v[0], v[1], v[2]);
        let mut s =
            format!("<?xml version=\"1.0\"?>\n<robot name=\"random\" {}>\n", if noise.first().is_some_and(|n| n % 2 == 1) { "version=\"1.0\"" } else { "" });
        s += &format!("  <link name=\"world\">{}</link>\n", pick(INSIDE_LINK));
        for (i, b) in bodies.iter().enumerate() {
            let extra_attr = if noise.get(i + 7).is_some_and(|n| n % 2 == 1) { " gazebo_id=\"7\"" } else { "" };
            s += &format!(
                "  {}<link name=\"l{i}\"{extra_attr}>{}<inertial><origin xyz=\"{}\" rpy=\"{}\"/><mass value=\"{}\"/><inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/></inertial>{}</link>\n",
                pick(TOP),
                pick(INSIDE_LINK),
                num(&b.com),
                num(&b.rpy),
                b.mass,
                b.moments[0],
                b.moments[1],
                b.moments[2],
                pick(INSIDE_LINK)
            );
        }
        for (i, b) in bodies.iter().enumerate() {
            let parent = if i == 0 { "world".to_string() } else { format!("l{}", b.parent % i) };
            let kind = ["revolute", "continuous", "prismatic", "fixed"][b.kind];
            let limit = if kind == "revolute" || kind == "prismatic" { r#"<limit lower="-2" upper="2" effort="5" velocity="3"/>"# } else { "" };
            s += &format!(
                "  <joint name=\"j{i}\" type=\"{kind}\">{}<parent link=\"{parent}\"/><child link=\"l{i}\"/><origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"{}\"/>{limit}{}</joint>\n{}",
                pick(INSIDE_JOINT),
                num(&b.xyz),
                num(&b.rpy),
                num(&b.axis),
                pick(INSIDE_JOINT),
                pick(TOP)
            );
        }
        s + "</robot>\n"
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        #[test]
        fn lenient_noise_leaves_the_model_unchanged(bodies in prop::collection::vec(body(), 1..7), noise in prop::collection::vec(0usize..1000, 40)) {
            let clean = urdf(&bodies, &[]);
            let noisy = urdf(&bodies, &noise);
            let a = read(&clean, BaseRequest::FromUrdf).map_err(|e| TestCaseError::fail(format!("{e}\n{clean}")))?;
            let b = read(&noisy, BaseRequest::FromUrdf).map_err(|e| TestCaseError::fail(format!("{e}\n{noisy}")))?;
            same_model(&a.model, &b.model);
            prop_assert_eq!(a.warnings, b.warnings);
        }
    }
}

/// Massless welded leaves (sensor and tool frames) carry no dynamics: the bundle's model leaves
/// them out unless the problem names them, so 50,000 of them solve like none.
#[test]
fn massless_welded_leaves_are_pruned_unless_named() {
    let am = am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25);
    let mut chain = String::new();
    for i in 0..50_000 {
        let parent = if i == 0 { "arm_link".to_string() } else { format!("c{}", i - 1) };
        chain += &format!(
            r#"<link name="c{i}"/><joint name="cj{i}" type="fixed"><parent link="{parent}"/><child link="c{i}"/><origin xyz="0 0 -0.00001"/></joint>"#
        );
    }
    let long = am.replace("</robot>", &format!("{chain}</robot>"));
    let problem = am_problem(4, "momentum", "auto");
    let clean = build_bundle(&am, &Problem::parse(&problem).unwrap()).unwrap();
    let pruned = build_bundle(&long, &Problem::parse(&problem).unwrap()).unwrap();
    same_model(&clean.model, &pruned.model);
    let (a, _) = solve(&am, &problem);
    let (b, _) = solve(&long, &problem);
    assert_eq!(a.section.coefficients, b.section.coefficients);
    // A named link stays, with the welded links above it.
    let named = problem.replace("reference_link: auto", "reference_link: c9");
    let kept = build_bundle(&long, &Problem::parse(&named).unwrap()).unwrap();
    assert_eq!(kept.model.links.len(), clean.model.links.len() + 10);
    assert!(kept.model.link_index("c9").is_some() && kept.model.link_index("c10").is_none());
}
