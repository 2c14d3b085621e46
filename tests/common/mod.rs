#![allow(dead_code)]
//! Shared helpers: robot models written from physical parameters (independently of the shipped
//! files) and solving.

pub mod embedded;
pub mod flight;
pub mod netns;

use geoflat::map::{Evaluator, FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::Solver;

pub fn rocket_urdf(m: f64, j: f64, r: f64) -> String {
    format!(
        r#"<robot name="rocket">
  <link name="world"/><link name="x_link"/><link name="z_link"/>
  <link name="base_link"><inertial><origin xyz="0 0 0"/><mass value="{m}"/><inertia ixx="{j}" ixy="0" ixz="0" iyy="{j}" iyz="0" izz="{j}"/></inertial></link>
  <link name="thrust_point"/>
  <joint name="base_x" type="prismatic"><parent link="world"/><child link="x_link"/><axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="0" velocity="1"/></joint>
  <joint name="base_z" type="prismatic"><parent link="x_link"/><child link="z_link"/><axis xyz="0 0 1"/><limit lower="-100" upper="100" effort="0" velocity="1"/></joint>
  <joint name="base_pitch" type="continuous"><parent link="z_link"/><child link="base_link"/><axis xyz="0 1 0"/></joint>
  <joint name="mount" type="fixed"><parent link="base_link"/><child link="thrust_point"/><origin xyz="0 0 -{r}"/></joint>
</robot>"#
    )
}

pub fn rocket_problem(r: f64, elements: usize, reference: &str) -> String {
    format!(
        "base: {{joints: [base_x, base_z, base_pitch]}}\nsymmetry: [base_x, base_z]\nactuators:\n  - {{name: thrust, force: {{link: base_link, point: [0, 0, -{r}], directions: [[1, 0, 0], [0, 0, 1]]}}}}\nsolver: {{elements: {elements}, reference_link: {reference}}}\n"
    )
}

/// Aerial manipulator with a planar free-flyer base.
pub fn am_urdf(mq: f64, jq: f64, ma: f64, ja: f64, lq: f64, la: f64) -> String {
    format!(
        r#"<robot name="am">
  <link name="base_link"><inertial><origin xyz="0 0 0"/><mass value="{mq}"/><inertia ixx="{jq}" ixy="0" ixz="0" iyy="{jq}" iyz="0" izz="{jq}"/></inertial></link>
  <link name="arm_link"><inertial><origin xyz="0 0 -{la}"/><mass value="{ma}"/><inertia ixx="{ja}" ixy="0" ixz="0" iyy="{ja}" iyz="0" izz="{ja}"/></inertial></link>
  <joint name="arm_joint" type="continuous"><parent link="base_link"/><child link="arm_link"/><origin xyz="0 0 -{lq}"/><axis xyz="0 1 0"/></joint>
</robot>"#
    )
}

pub fn am_problem(elements: usize, cost: &str, reference: &str) -> String {
    format!(
        "base: {{free_flyer: planar}}\nsymmetry: rigid\nactuators:\n  - {{name: thrust, force: {{link: base_link, directions: [[0, 0, 1]]}}}}\n  - {{name: tau, torque: {{link: base_link, axes: [[0, 1, 0]]}}}}\n  - {{name: arm, joint: arm_joint}}\nsolver: {{elements: {elements}, cost: {cost}, reference_link: {reference}}}\n"
    )
}

pub fn cartpole_urdf(mc: f64, mp: f64, jp: f64, l: f64) -> String {
    format!(
        r#"<robot name="cartpole">
  <link name="world"/>
  <link name="cart"><inertial><origin xyz="0 0 0"/><mass value="{mc}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="pole"><inertial><origin xyz="0 0 {l}"/><mass value="{mp}"/><inertia ixx="{jp}" ixy="0" ixz="0" iyy="{jp}" iyz="0" izz="0.00001"/></inertial></link>
  <joint name="base_x" type="prismatic"><parent link="world"/><child link="cart"/><axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="1" velocity="1"/></joint>
  <joint name="pole_joint" type="continuous"><parent link="cart"/><child link="pole"/><axis xyz="0 1 0"/></joint>
</robot>"#
    )
}

pub const CARTPOLE_PROBLEM: &str = "base: {joints: [base_x]}\nsymmetry: [base_x]\nactuators:\n  - {name: push, joint: base_x}\n";

pub fn solve(urdf: &str, problem: &str) -> (FlatOutputMap, Evaluator) {
    let pr = Problem::parse(problem).expect("problem");
    let bundle = build_bundle(urdf, &pr).expect("bundle");
    let section = Solver::new(&bundle, &pr.solver).expect("solver").solve(&mut |_| {}).expect("solve");
    let map = FlatOutputMap::new(&bundle, &pr, urdf, section);
    let ev = map.evaluator().expect("evaluator");
    (map, ev)
}

/// Deterministic pseudo-random numbers in [-1, 1).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random 3-D tree: revolute, continuous and prismatic joints about random axes, random offsets,
/// rotations and inertias (the root link is the body).
pub fn spatial_tree(rng: &mut Lcg, n: usize) -> String {
    let inertial = |rng: &mut Lcg| {
        let a = [0.05 + 0.04 * rng.next(), 0.05 + 0.04 * rng.next(), 0.05 + 0.04 * rng.next()];
        format!(
            r#"<inertial><origin xyz="{} {} {}" rpy="{} {} {}"/><mass value="{}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial>"#,
            0.2 * rng.next(),
            0.2 * rng.next(),
            0.2 * rng.next(),
            rng.next(),
            rng.next(),
            rng.next(),
            1.0 + 0.5 * rng.next(),
            a[1] + a[2],
            a[0] + a[2],
            a[0] + a[1]
        )
    };
    let mut links = vec![format!(r#"<link name="base_link">{}</link>"#, inertial(rng))];
    let mut joints = Vec::new();
    for i in 0..n {
        let parent = if i == 0 { "base_link".to_string() } else { format!("l{}", (rng.next().abs() * i as f64) as usize) };
        let kind = ["revolute", "continuous", "prismatic"][((rng.next() + 1.0) * 1.5) as usize % 3];
        let lim = if kind == "continuous" { "" } else { r#"<limit lower="-3" upper="3" effort="1" velocity="1"/>"# };
        links.push(format!(r#"<link name="l{i}">{}</link>"#, inertial(rng)));
        joints.push(format!(
            r#"<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/><origin xyz="{} {} {}" rpy="{} {} {}"/><axis xyz="{} {} {}"/>{lim}</joint>"#,
            0.3 * rng.next(), 0.3 * rng.next(), 0.3 * rng.next(), rng.next(), rng.next(), rng.next(),
            rng.next(), rng.next(), 0.5 + rng.next()
        ));
    }
    format!("<robot name=\"spatial_tree\">{}{}</robot>", links.join(""), joints.join(""))
}
