//! `geoflat mass-matrix`: the model's mass matrix and inverse dynamics for configurations on stdin (cross-checks).

use super::read;
use geoflat::error::Error;
use std::io::Write;

#[derive(clap::Args)]
pub struct Args {
    pub urdf: String,
    /// Attach a planar free-flyer (virtual joints free_flyer_x/z/pitch) to the URDF root (a planar
    /// root joint with normal +y is one without this flag).
    #[arg(long)]
    pub planar_free_flyer: bool,
}

pub fn run(a: Args) -> Result<(), Error> {
    let Args { urdf, planar_free_flyer } = a;
    use geoflat::model::urdf::{BaseRequest, FreeFlyer};
    let request = if planar_free_flyer { BaseRequest::FreeFlyer(FreeFlyer::Planar) } else { BaseRequest::FromUrdf };
    let u = geoflat::model::urdf::read(&read(&urdf)?, request)?;
    for w in &u.warnings {
        eprintln!("geoflat: warning: {w}");
    }
    let model = u.model;
    let names: Vec<&str> = (0..model.nq()).map(|c| model.coord_name(c)).collect();
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", serde_json::json!({"coordinates": names})).and_then(|_| out.flush()).map_err(|e| Error::Io { path: "stdout".into(), source: e })?;
    geoflat::lines::serve_lines(&mut std::io::stdin().lock(), &mut out, |line| geoflat::lines::mass_matrix_line(&model, line))?;
    Ok(())
}
