//! `geoflat mass-matrix`: the model's mass matrix and inverse dynamics for configurations on stdin (cross-checks).

use super::read;
use geoflat::error::ShellError;
use std::io::Write;

#[derive(clap::Args)]
pub struct Args {
    pub urdf: String,
    /// Attach a planar free-flyer (virtual joints free_flyer_x/z/pitch) to the URDF root (a planar
    /// root joint with normal +y is one without this flag).
    #[arg(long, conflicts_with = "spatial_free_flyer")]
    pub planar_free_flyer: bool,
    /// Attach a spatial free-flyer (one floating joint `free_flyer`: q = position and unit
    /// quaternion [qx, qy, qz, qw], v = linear and angular velocity in the body frame) to the URDF
    /// root.
    #[arg(long)]
    pub spatial_free_flyer: bool,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { urdf, planar_free_flyer, spatial_free_flyer } = a;
    use geoflat::io::urdf::{BaseRequest, FreeFlyer};
    let text = read(&urdf)?;
    let u = if spatial_free_flyer {
        geoflat::io::urdf::read_spatial(&text)?
    } else {
        geoflat::io::urdf::read(&text, if planar_free_flyer { BaseRequest::FreeFlyer(FreeFlyer::Planar) } else { BaseRequest::FromUrdf })?
    };
    for w in &u.warnings {
        eprintln!("geoflat: warning: {w}");
    }
    let model = u.model;
    let names: Vec<&str> = (0..model.nq()).map(|c| model.coord_name(c)).collect();
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", serde_json::json!({"coordinates": names, "velocities": velocity_names(&model)}))
        .and_then(|_| out.flush())
        .map_err(|e| ShellError::Write { path: "stdout".into(), source: e })?;
    geoflat::io::lines::serve_lines(&mut std::io::stdin().lock(), &mut out, |line| geoflat::io::lines::mass_matrix_line(&model, line))?;
    Ok(())
}

/// Names of the velocity coordinates, in the order of qd, qdd, M and τ: a one-coordinate joint's
/// name; a floating joint's `NAME_vx, _vy, _vz, _wx, _wy, _wz` (body frame); a planar joint's
/// `NAME_vx, _vz, _wy`.
fn velocity_names(model: &geoflat::model::Model) -> Vec<String> {
    use geoflat::model::JointKind;
    let mut names = Vec::with_capacity(model.nv());
    for j in model.joints.iter().filter(|j| j.nv > 0) {
        match j.kind {
            JointKind::Floating => names.extend(["vx", "vy", "vz", "wx", "wy", "wz"].map(|c| format!("{}_{c}", j.name))),
            JointKind::Planar => names.extend(["vx", "vz", "wy"].map(|c| format!("{}_{c}", j.name))),
            _ => names.extend((0..j.nv).map(|_| j.name.clone())),
        }
    }
    names
}
