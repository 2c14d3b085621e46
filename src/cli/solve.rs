//! `geoflat solve`: solve for a geometric flat output, report it, write the map.

use super::read;
use geoflat::error::{Error, ShellError};
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::{Equivalence, Progress, Solver};

#[derive(clap::Args)]
pub struct Args {
    pub urdf: String,
    pub problem: String,
    /// Finite elements (overrides the problem file).
    #[arg(long)]
    pub elements: Option<usize>,
    /// Gauss points per element (overrides the problem file).
    #[arg(long)]
    pub quadrature: Option<usize>,
    /// Reference link or `auto` (overrides the problem file).
    #[arg(long)]
    pub reference_link: Option<String>,
    /// Where to write the map (default: none).
    #[arg(long)]
    pub out: Option<String>,
    /// Print one JSON object instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// No progress output on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { urdf, problem, elements, quadrature, reference_link, out, json, quiet } = a;
    let r = solve(&urdf, &problem, elements, quadrature, reference_link, out, json, quiet);
    if let (Err(e), true) = (&r, json) {
        println!("{}", serde_json::json!({"error": e.to_string(), "kind": e.kind()}));
    }
    r
}

/// The solve and its report.
#[allow(clippy::too_many_arguments)]
fn solve(
    urdf: &str,
    problem: &str,
    elements: Option<usize>,
    quadrature: Option<usize>,
    reference_link: Option<String>,
    out: Option<String>,
    json: bool,
    quiet: bool,
) -> Result<(), ShellError> {
    let urdf_text = read(urdf)?;
    let mut pr = Problem::parse(&read(problem)?)?;
    if let Some(m) = elements {
        pr.solver.elements = m;
    }
    if let Some(p) = quadrature {
        pr.solver.quadrature = p;
    }
    if let Some(r) = reference_link {
        pr.solver.reference_link = r;
    }
    let pr = Problem::parse(&serde_yaml::to_string(&pr).map_err(|e| Error::Problem(e.to_string()))?)?;
    let bundle = build_bundle(&urdf_text, &pr)?;
    if !json {
        for w in &bundle.warnings {
            eprintln!("geoflat: warning: {w}");
        }
    }
    let solver = Solver::new(&bundle, &pr.solver)?;
    let mut report = |p: Progress| {
        if quiet {
            return;
        }
        match p {
            Progress::Geometry { reference, points } => eprintln!("geometry in the trivialization of '{reference}' ({points} quadrature points)"),
            Progress::Iteration { reference, winding, iteration, step, constraint_residual, cost } => {
                eprintln!("  {reference} (winding {winding:+}) iteration {iteration}: step {step:.2e}, C/∫√G = {constraint_residual:.3e}, J = {cost:.10}")
            }
            Progress::Candidate { reference, winding, orthogonal, constraint_residual, cost } => {
                let what = if orthogonal { "orthogonal" } else { "not orthogonal" };
                eprintln!("  -> {reference} (winding {winding:+}): {what}, C/∫√G = {constraint_residual:.3e}, J = {cost:.6}")
            }
            Progress::Skipped { reference, winding, same_as, same_as_winding, why } => {
                let what = match why {
                    Equivalence::HomotopyClass => "the same homotopy class as",
                    Equivalence::InitialMap => "the same initial map (up to a constant rotation) as",
                };
                eprintln!("  {reference} (winding {winding:+}) skipped: {what} {same_as} (winding {same_as_winding:+})")
            }
            Progress::Left { reference, winding, iterations, cost, cost_bound, chosen_cost } => eprintln!(
                "  {reference} (winding {winding:+}) left after {iterations} steps at J = {cost:.6}: by its decrease so far it ends at J >= {cost_bound:.6} (estimate), above the chosen J = {chosen_cost:.6}"
            ),
            Progress::Chosen { elements, reference, winding, cost, refine_to } => {
                eprintln!("chosen on {elements} elements per coordinate: {reference} (winding {winding:+}), J = {cost:.6}; solving it on {refine_to}")
            }
            Progress::NotChosen { elements, reference, winding } => {
                eprintln!("{reference} (winding {winding:+}) does not pass on {elements} elements per coordinate: searching every candidate there")
            }
            Progress::Regularity { reference, winding, min_regularity } => {
                eprintln!("  {reference} (winding {winding:+}): min regularity of the lift {min_regularity:.4}")
            }
            Progress::Refine { elements, estimate, tolerance, done } => {
                let e = estimate.map_or("unknown".to_string(), |e| format!("{e:.2e}"));
                if done {
                    eprintln!("error estimate {e} > tolerance {tolerance:.2e}: refining to {elements} elements")
                } else {
                    eprintln!("error estimate {e} > tolerance {tolerance:.2e} at {elements} elements, the largest mesh: stopping there")
                }
            }
            Progress::EstimateFailed { reason } => eprintln!("geoflat: warning: no error estimate: {reason}"),
        }
    };
    let section = solver.solve(&mut report)?;
    let map = FlatOutputMap::new(&bundle, &pr, &urdf_text, section);
    if let Some(path) = &out {
        std::fs::write(path, map.to_json()).map_err(|e| ShellError::Write { path: path.clone(), source: e })?;
    }
    let s = &map.section;
    let v = &s.verdict;
    if json {
        let o = serde_json::json!({
            "verdict": v.verdict,
            "reason": v.reason,
            "constraint_residual": v.constraint_residual,
            "cost": v.cost,
            "rank_delta": v.rank_delta,
            "rank_delta_max": v.rank_delta_max,
            "rank_changes": v.rank_changes,
            "min_regularity": v.min_regularity,
            "min_regularity_at": v.min_regularity_at,
            "singular_set": v.singular_set,
            "reference_link": s.reference_link,
            "winding": s.winding,
            "iterations": v.iterations,
            "converged": v.converged,
            "group": bundle.group.name(),
            "shape_joint": bundle.shape_name(),
            "elements": s.mesh.elements,
            "quadrature": s.quadrature,
            "gauge": s.gauge,
            "elapsed_ms": s.timings_ms.total,
            "timings_ms": s.timings_ms,
            "candidates": s.candidates,
            "error_estimate": s.error_estimate,
            "tolerance": s.tolerance,
            "map": out,
            "warnings": bundle.warnings,
        });
        println!("{o}");
    } else {
        println!(
            "robot            {} ({} coordinates; G = {}, shape {} on {})",
            bundle.model.name,
            bundle.nq(),
            bundle.group.name(),
            bundle.shape_name(),
            match bundle.space.factors() {
                [one] => format!("{one:?}"),
                many => format!("{many:?}"),
            }
        );
        println!("verdict          {:?}: {}", v.verdict, v.reason);
        println!("C/∫√G            {:.3e}   (0 = orthogonal to Δ)", v.constraint_residual);
        println!("cost J           {:.6}", v.cost);
        println!("rank Δ           {}{}", v.rank_delta, if v.rank_delta != v.rank_delta_max { format!("..{}", v.rank_delta_max) } else { String::new() });
        if !v.rank_changes.is_empty() {
            println!("rank Δ changes   near s = {}", v.rank_changes.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", "));
        }
        println!("regularity       min {:.4} at s = {:.4}", v.min_regularity, v.min_regularity_at);
        if let Some(set) = &v.singular_set {
            println!(
                "singular set     {:.2} % of S ({} of {} samples listed), regularity elsewhere min {:.4}, median {:.4}",
                100.0 * set.fraction,
                set.points.len(),
                set.samples,
                set.min_regularity_elsewhere,
                set.median_regularity_elsewhere
            );
        }
        println!("reference link   {} (initial map winding {:+}), {} candidates tried", s.reference_link, s.winding, s.candidates.len());
        println!(
            "mesh             {} elements x {} Gauss points, {} iterations{}",
            s.mesh.elements,
            s.quadrature,
            v.iterations,
            if v.converged { "" } else { " (not converged)" }
        );
        match &s.error_estimate {
            Some(e) => println!(
                "error estimate   {:.1e} m, {:.1e} rad (against {} elements; order {:.1}{})",
                e.position,
                e.angle,
                e.coarse_elements,
                e.order,
                if e.observed_order.is_some() { ", observed" } else { ", nominal" }
            ),
            None => println!("error estimate   none (a single element)"),
        }
        if let Some(t) = &s.tolerance {
            println!("tolerance        {:.1e}: {}", t.tolerance, if t.met { "met" } else { "NOT met at the largest mesh" });
        }
        let h = &s.gauge;
        if h.t.y == 0.0 && h.r[(1, 1)] == 1.0 {
            let p = h.planar();
            println!("gauge h          angle {:.6} rad, t = ({:.6}, {:.6}) m", p.angle, p.t[0], p.t[1]);
        } else {
            let q = h.quaternion();
            println!("gauge h          rotation [{:.6}, {:.6}, {:.6}, {:.6}], t = ({:.6}, {:.6}, {:.6}) m", q[0], q[1], q[2], q[3], h.t.x, h.t.y, h.t.z);
        }
        println!("time             {:.1} ms", s.timings_ms.total);
        if let Some(p) = &out {
            println!("map              {p}");
        }
    }
    Ok(())
}
