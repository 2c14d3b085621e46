//! `geoflat lift`: a flat-output trajectory on stdin, the lifted motion and inputs on stdout.

use super::{read, read_map};
use geoflat::error::{Error, ShellError};
use geoflat::lift::{LiftOptions, Lifter};

#[derive(clap::Args)]
pub struct Args {
    pub map: String,
    /// Joint positions (inline JSON object, or a file holding one) whose shape joint picks the
    /// branch of the first sample; default: the root nearest the shape joint's zero.
    #[arg(long)]
    pub seed: Option<String>,
    /// Smallest regularity |∂e/∂s| for a sample to be flagged ok.
    #[arg(long, default_value_t = 1e-3)]
    pub min_regularity: f64,
    /// No summary on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { map, seed, min_regularity, quiet } = a;
    let m = read_map(&map)?;
    let ev = m.evaluator()?;
    if !(min_regularity.is_finite() && min_regularity >= 0.0) {
        return Err(Error::Input(format!("--min-regularity {min_regularity} must be a non-negative number")).into());
    }
    let lifter = Lifter::new(&ev, LiftOptions::default().min_regularity(min_regularity))?;
    let seed = match seed {
        None => None,
        Some(text) => {
            let text = if text.trim_start().starts_with('{') { text } else { read(&text)? };
            let joints: std::collections::BTreeMap<String, f64> =
                serde_json::from_str(&text).map_err(|e| Error::Input(format!("--seed must be a JSON object of joint positions: {e}")))?;
            Some(ev.shape_seed(&joints)?)
        }
    };
    if m.section.verdict.verdict == geoflat::section::VerdictKind::Approximate && !quiet {
        eprintln!(
            "geoflat: warning: this map is an approximate flat output (C/∫√G = {:.1e}): lifted inputs only approximately realise the plan",
            m.section.verdict.constraint_residual
        );
    }
    let mut session = geoflat::io::lines::LiftSession::new(&lifter, seed);
    session.serve(&mut std::io::stdin().lock(), &mut std::io::stdout().lock())?;
    if !quiet {
        let c = session.counts;
        eprintln!("lifted {} samples: {} ok, {} flagged", c.ok + c.flagged, c.ok, c.flagged);
    }
    Ok(())
}
