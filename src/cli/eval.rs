//! `geoflat eval`: configurations on stdin, one JSON line each; flat-output poses on stdout.

use super::read_map;
use geoflat::error::ShellError;

#[derive(clap::Args)]
pub struct Args {
    pub map: String,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { map } = a;
    let m = read_map(&map)?;
    let ev = m.evaluator()?;
    geoflat::io::lines::serve_lines(&mut std::io::stdin().lock(), &mut std::io::stdout().lock(), |line| geoflat::io::lines::eval_line(&ev, line))?;
    Ok(())
}
