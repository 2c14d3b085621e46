//! A hand-built orthogonal flat-output map of a spatial robot (shared by tests/lift_spatial.rs and
//! benches/lift.rs, included with `#[path]`): the shipped tilt-limited aerial manipulator with the
//! pan joint made revolute on [−2, 2] (S = [−2, 2] × [0.2, π − 0.2], a box), and
//! y(q) = (R_arm(q) R_z(−pan), COM(q)): reference link arm_link, reference point the COM, section
//! ζ(s) = (0, 0, 0, 0, 0, pan) on a 2 × 2 mesh (exact: ζ is linear), gauge identity. Δ is the
//! translations, so any rotation-valued section with the origin at the COM is orthogonal; the lift
//! is regular where sin(tilt) ≠ 0 (the thrust axis in the flat output's frame is
//! R_z(pan) R_y(−tilt) e_z, spherical coordinates of S²). With zero coefficients no link gives a
//! regular lift on this robot: the thrust axis in the base or pan frame is constant, in the arm
//! frame it depends on the tilt alone.
#![allow(dead_code)]
use geoflat::map::{Evaluator, FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::Section;
use serde_json::{Value, json};

pub const URDF: &str = "robots/spatial_aerial_manipulator_tilt_limited.urdf";
pub const YAML: &str = "robots/spatial_aerial_manipulator_tilt_limited.yaml";

/// The robot's URDF text (pan revolute on [−2, 2]) and problem.
pub fn robot() -> (String, Problem) {
    let text = std::fs::read_to_string(URDF).expect("run from the repository root");
    let pan = text.replace(r#"<joint name="pan_joint" type="continuous">"#, r#"<joint name="pan_joint" type="revolute">"#).replacen(
        r#"<limit effort="2.0" velocity="6.0"/>"#,
        r#"<limit lower="-2.0" upper="2.0" effort="2.0" velocity="6.0"/>"#,
        1,
    );
    assert!(pan.contains(r#"<joint name="pan_joint" type="revolute">"#) && pan.contains(r#"lower="-2.0""#), "the pan joint was not rewritten");
    let problem = Problem::parse(&std::fs::read_to_string(YAML).unwrap()).unwrap();
    (pan, problem)
}

/// The map's evaluator (the section's other fields from a planar map file as a template).
pub fn evaluator(urdf: &str, problem: &Problem) -> Evaluator {
    map(urdf, problem).evaluator().unwrap()
}

/// The map (see [`evaluator`]).
pub fn map(urdf: &str, problem: &Problem) -> FlatOutputMap {
    let mut problem = problem.clone();
    problem.solver.reference_link = "arm_link".into();
    let bundle = build_bundle(urdf, &problem).unwrap();
    assert_eq!(bundle.shape_names(), ["pan_joint", "tilt_joint"]);
    let template: Value = serde_json::from_str(&std::fs::read_to_string("tests/data/maps/aerial_manipulator_v0.2.json").unwrap()).unwrap();
    let mut section = template["section"].clone();
    section["reference_link"] = json!("arm_link");
    section["winding"] = json!([0, 0]);
    section["mesh"] = json!({"domains": serde_json::to_value(bundle.space.factors()).unwrap(), "elements": 2});
    section["gauge"] = json!({"rotation": [0.0, 0.0, 0.0, 1.0], "translation": [0.0, 0.0, 0.0]});
    section["candidates"] = json!([]);
    section["error_estimate"] = Value::Null;
    section["verdict"]["reason"] = json!("hand-built orthogonal section (test)");
    let mut section: Section = serde_json::from_value(section).unwrap();
    let mesh = section.mesh.tensor();
    let mut w = vec![0.0; mesh.nodes() * mesh.per_node() * 6];
    for n in 0..mesh.nodes() {
        w[mesh.dof(n, &[0, 0]) * 6 + 5] = mesh.node_position(n)[0];
        w[mesh.dof(n, &[1, 0]) * 6 + 5] = 1.0;
    }
    section.coefficients = w;
    FlatOutputMap::new(&bundle, &problem, urdf, section)
}
