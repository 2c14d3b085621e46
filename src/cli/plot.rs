//! `geoflat plot`: the section and the flat-output frame over S as SVG (heat maps over a
//! two-dimensional S).

use super::read_map;
use geoflat::error::ShellError;

#[derive(clap::Args)]
pub struct Args {
    pub map: String,
    #[arg(long, default_value = "flat_output.svg")]
    pub out: String,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { map, out } = a;
    let m = read_map(&map)?;
    let ev = m.evaluator()?;
    let title = format!("{}: flat-output map over {} (C/∫√G = {:.1e})", m.robot, m.shape_joint, m.section.verdict.constraint_residual);
    // Over a two-dimensional S: heat maps (regularity, the flat output's offset, the singular set).
    let svg = geoflat::plot::heat_maps(&ev, &title).unwrap_or_else(|| geoflat::plot::svg(&ev, &title));
    std::fs::write(&out, svg).map_err(|e| ShellError::Write { path: out.clone(), source: e })?;
    eprintln!("wrote {out}");
    Ok(())
}
