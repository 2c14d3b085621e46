//! The `geoflat` command line: a thin shell around the library.

use clap::{Parser, Subcommand};
use geoflat::error::Error;
use geoflat::lift::{LiftOptions, Lifter};
use geoflat::map::{FlatOutputMap, build_bundle};
use geoflat::problem::Problem;
use geoflat::section::{Progress, Solver};
use std::io::Write;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "geoflat",
    version,
    about = "Find a robot's geometric flat output from its URDF (Welde & Kumar), verify it, evaluate it, lift flat-output plans to motions and inputs, serve it over ROS 2, and replay recorded bags"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve for a geometric flat output and write the flat-output map.
    Solve {
        urdf: String,
        problem: String,
        /// Finite elements (overrides the problem file).
        #[arg(long)]
        elements: Option<usize>,
        /// Gauss points per element (overrides the problem file).
        #[arg(long)]
        quadrature: Option<usize>,
        /// Reference link or `auto` (overrides the problem file).
        #[arg(long)]
        reference_link: Option<String>,
        /// Where to write the map (default: none).
        #[arg(long)]
        out: Option<String>,
        /// Print one JSON object instead of the human summary.
        #[arg(long)]
        json: bool,
        /// No progress output on stderr.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Evaluate a map: JSON configurations on stdin, one per line; flat-output poses on stdout.
    Eval { map: String },
    /// Lift a flat-output trajectory (JSON `{"samples": [...]}` on stdin) to configurations, rates and
    /// feed-forward inputs (JSON `{"samples": [...]}` on stdout).
    Lift {
        map: String,
        /// Joint positions (inline JSON object, or a file holding one) whose shape joint picks the
        /// branch of the first sample; default: the root nearest the shape joint's zero.
        #[arg(long)]
        seed: Option<String>,
        /// Smallest regularity |∂e/∂s| for a sample to be flagged ok.
        #[arg(long, default_value_t = 1e-3)]
        min_regularity: f64,
        /// No summary on stderr.
        #[arg(long, short)]
        quiet: bool,
    },
    /// The flat output along a recorded rosbag2 bag (MCAP or sqlite3; the directory or the file),
    /// written to a new MCAP bag (`--out`) or CSV (`--csv`); a summary either way.
    Replay {
        /// The bag: its directory (with metadata.yaml) or one .mcap / .db3 file.
        bag: String,
        /// Problem file (actuation, symmetry, solver settings).
        #[arg(long)]
        problem: String,
        /// Use this URDF instead of the bag's robot_description.
        #[arg(long)]
        urdf: Option<String>,
        /// Output bag directory (MCAP storage; must not exist).
        #[arg(long, conflicts_with = "csv")]
        out: Option<String>,
        /// Output CSV file.
        #[arg(long)]
        csv: Option<String>,
        #[arg(long, default_value = "/robot_description")]
        description_topic: String,
        #[arg(long, default_value = "/joint_states")]
        joint_states_topic: String,
        /// Base pose topic of a free-flyer (nav_msgs/Odometry or geometry_msgs/PoseStamped).
        #[arg(long, default_value = "/odom")]
        base_topic: String,
        /// Largest stamp difference between a joint state and its base pose (s).
        #[arg(long, default_value_t = geoflat::stream::DEFAULT_TOLERANCE)]
        tolerance: f64,
        #[arg(long, default_value = "/geoflat/flat_output")]
        output_topic: String,
        #[arg(long, default_value = "world")]
        world_frame: String,
        /// No progress on stderr.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Run the ROS 2 node (also `geoflat --ros-args ...`): robot_description in, the flat-output map
    /// and the services out. ROS arguments after `--ros-args` (`-r`, `-p`, `--params-file`).
    Node {
        /// Publish this URDF on /robot_description (latched) and solve it, for use without
        /// robot_state_publisher.
        #[arg(long)]
        urdf: Option<String>,
        /// Problem file (the `problem_file` / `problem` parameters take precedence).
        #[arg(long)]
        problem: Option<String>,
    },
    /// Draw the section and the flat-output frame over S as SVG.
    Plot {
        map: String,
        #[arg(long, default_value = "flat_output.svg")]
        out: String,
    },
    /// Print the model's mass matrix (composite rigid body algorithm) for configurations on stdin
    /// (JSON lines `{"q": [...]}` in the order of `coordinates`), for cross-checks. With `"qd"` and
    /// `"qdd"` also the inverse dynamics `"tau"` (recursive Newton–Euler, gravity −9.81 m/s² along z).
    MassMatrix {
        urdf: String,
        /// Attach a planar free-flyer (virtual joints free_flyer_x/z/pitch) to the URDF root (a planar
        /// root joint with normal +y is one without this flag).
        #[arg(long)]
        planar_free_flyer: bool,
    },
}

fn read(path: &str) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|e| Error::Io { path: path.into(), source: e })
}

/// A map file, refused unread when larger than [`geoflat::map::MAX_MAP_BYTES`].
fn read_map(path: &str) -> Result<FlatOutputMap, Error> {
    let len = std::fs::metadata(path).map_err(|e| Error::Io { path: path.into(), source: e })?.len();
    if len > geoflat::map::MAX_MAP_BYTES {
        return Err(Error::Map(format!("{path} has {len} bytes: a map file has at most {}", geoflat::map::MAX_MAP_BYTES)));
    }
    FlatOutputMap::from_json(&read(path)?)
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let (mut app, ros) = geoflat::ros::args::split_args(&argv);
    if app.is_empty() && argv.iter().any(|a| a == "--ros-args") {
        app.push("node".into());
    }
    let cli = Cli::parse_from(std::iter::once("geoflat".to_string()).chain(app));
    let result = match cli.command {
        Command::Node { urdf, problem } => geoflat::ros::args::parse_ros_args(&ros)
            .map_err(|e| Error::Input(format!("--ros-args: {e}")))
            .and_then(|ros| geoflat::ros::node::run(geoflat::ros::node::NodeSettings { urdf_file: urdf, problem_file: problem, ros })),
        command if !ros.is_empty() => Err(Error::Input(format!("--ros-args are only for `geoflat node`, not for this command ({})", command_name(&command)))),
        command => run(Cli { command }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("geoflat: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::Solve { .. } => "solve",
        Command::Eval { .. } => "eval",
        Command::Lift { .. } => "lift",
        Command::Node { .. } => "node",
        Command::Replay { .. } => "replay",
        Command::Plot { .. } => "plot",
        Command::MassMatrix { .. } => "mass-matrix",
    }
}

fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Solve { urdf, problem, elements, quadrature, reference_link, out, json, quiet } => {
            let r = solve(&urdf, &problem, elements, quadrature, reference_link, out, json, quiet);
            if let (Err(e), true) = (&r, json) {
                println!("{}", serde_json::json!({"error": e.to_string(), "kind": e.kind()}));
            }
            r
        }
        Command::Eval { map } => {
            let m = read_map(&map)?;
            let ev = m.evaluator()?;
            geoflat::lines::serve_lines(&mut std::io::stdin().lock(), &mut std::io::stdout().lock(), |line| geoflat::lines::eval_line(&ev, line))?;
            Ok(())
        }
        Command::Lift { map, seed, min_regularity, quiet } => {
            let m = read_map(&map)?;
            let ev = m.evaluator()?;
            if !(min_regularity.is_finite() && min_regularity >= 0.0) {
                return Err(Error::Input(format!("--min-regularity {min_regularity} must be a non-negative number")));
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
            let mut session = geoflat::lines::LiftSession::new(&lifter, seed);
            session.serve(&mut std::io::stdin().lock(), &mut std::io::stdout().lock())?;
            if !quiet {
                let c = session.counts;
                eprintln!("lifted {} samples: {} ok, {} flagged", c.ok + c.flagged, c.ok, c.flagged);
            }
            Ok(())
        }
        Command::Node { .. } => Err(Error::Input("internal: the node is started from main".into())),
        Command::Replay { bag, problem, urdf, out, csv, description_topic, joint_states_topic, base_topic, tolerance, output_topic, world_frame, quiet } => {
            if !(tolerance.is_finite() && tolerance >= 0.0) {
                return Err(Error::Input(format!("--tolerance {tolerance} must be a non-negative number of seconds")));
            }
            let problem = Problem::parse(&read(&problem)?)?;
            let urdf = urdf.map(|u| read(&u)).transpose()?;
            let reader = geoflat::bag::BagReader::open(std::path::Path::new(&bag)).map_err(|e| Error::Input(e.to_string()))?;
            let opts = geoflat::replay::ReplayOptions {
                description_topic,
                joint_states_topic,
                base_topic,
                tolerance,
                output_topic,
                world_frame,
                ..Default::default()
            };
            let mut last_pct = usize::MAX;
            let r = geoflat::replay::replay(&reader, urdf.as_deref(), &problem, &opts, &mut |p| {
                if quiet {
                    return;
                }
                match p {
                    geoflat::replay::ReplayProgress::Read { messages } => eprintln!("read {messages} messages from {bag} ({})", reader.storage().identifier()),
                    geoflat::replay::ReplayProgress::Solving { robot } => eprintln!("solving '{robot}'"),
                    geoflat::replay::ReplayProgress::Streaming { done, total } => {
                        let pct = (done * 100).checked_div(total).unwrap_or(100);
                        if pct != last_pct {
                            last_pct = pct;
                            let bar = "#".repeat(pct / 4) + &"-".repeat(25 - pct / 4);
                            eprint!("\rreplaying [{bar}] {pct:3}% ({done}/{total})");
                            if done == total {
                                eprintln!();
                            }
                        }
                    }
                }
            })?;
            for w in &r.warnings {
                eprintln!("geoflat: warning: {w}");
            }
            if let Some(out) = &out {
                geoflat::replay::write_bag(std::path::Path::new(out), &r, &opts)?;
            }
            if let Some(csv) = &csv {
                geoflat::replay::write_csv(std::path::Path::new(csv), &r)?;
            }
            let st = r.stats;
            eprintln!(
                "{}: {} flat outputs from {} messages ({} joint states dropped: {} out of order, {} incomplete, {} without a base pose within {} s){}",
                r.map.robot,
                r.outputs.len(),
                r.messages,
                st.dropped,
                st.out_of_order,
                st.incomplete,
                st.unpaired,
                opts.tolerance,
                out.as_ref().map(|o| format!("; wrote {o}")).or(csv.as_ref().map(|c| format!("; wrote {c}"))).unwrap_or_default()
            );
            if let Some(d) = r.dropped.first() {
                eprintln!("first dropped: {}", d.reason);
            }
            Ok(())
        }
        Command::Plot { map, out } => {
            let m = read_map(&map)?;
            let ev = m.evaluator()?;
            let title = format!("{}: flat-output map over {} (C/∫√G = {:.1e})", m.robot, m.shape_joint, m.section.verdict.constraint_residual);
            std::fs::write(&out, geoflat::plot::svg(&ev, &title)).map_err(|e| Error::Io { path: out.clone(), source: e })?;
            eprintln!("wrote {out}");
            Ok(())
        }
        Command::MassMatrix { urdf, planar_free_flyer } => {
            use geoflat::model::urdf::{BaseRequest, FreeFlyer};
            let request = if planar_free_flyer { BaseRequest::FreeFlyer(FreeFlyer::Planar) } else { BaseRequest::FromUrdf };
            let u = geoflat::model::urdf::read(&read(&urdf)?, request)?;
            for w in &u.warnings {
                eprintln!("geoflat: warning: {w}");
            }
            let model = u.model;
            let names: Vec<&str> = (0..model.nq()).map(|c| model.coord_name(c)).collect();
            let mut out = std::io::stdout().lock();
            writeln!(out, "{}", serde_json::json!({"coordinates": names}))
                .and_then(|_| out.flush())
                .map_err(|e| Error::Io { path: "stdout".into(), source: e })?;
            geoflat::lines::serve_lines(&mut std::io::stdin().lock(), &mut out, |line| geoflat::lines::mass_matrix_line(&model, line))?;
            Ok(())
        }
    }
}

/// `geoflat solve`.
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
) -> Result<(), Error> {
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
            Progress::Iteration { reference, winding, iteration, step, constraint_residual } => {
                eprintln!("  {reference} (winding {winding:+}) iteration {iteration}: step {step:.2e}, C/∫√G = {constraint_residual:.3e}")
            }
            Progress::Candidate { reference, winding, orthogonal, constraint_residual, cost } => {
                let what = if orthogonal { "orthogonal" } else { "not orthogonal" };
                eprintln!("  -> {reference} (winding {winding:+}): {what}, C/∫√G = {constraint_residual:.3e}, J = {cost:.6}")
            }
            Progress::Skipped { reference, winding, same_as, same_as_winding } => {
                eprintln!("  {reference} (winding {winding:+}) skipped: the same homotopy class as {same_as} (winding {same_as_winding:+})")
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
        std::fs::write(path, map.to_json()).map_err(|e| Error::Io { path: path.clone(), source: e })?;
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
            "robot            {} ({} coordinates; G = {}, shape {} on {:?})",
            bundle.model.name,
            bundle.nq(),
            bundle.group.name(),
            bundle.shape_name(),
            bundle.domain
        );
        println!("verdict          {:?}: {}", v.verdict, v.reason);
        println!("C/∫√G            {:.3e}   (0 = orthogonal to Δ)", v.constraint_residual);
        println!("cost J           {:.6}", v.cost);
        println!("rank Δ           {}{}", v.rank_delta, if v.rank_delta != v.rank_delta_max { format!("..{}", v.rank_delta_max) } else { String::new() });
        if !v.rank_changes.is_empty() {
            println!("rank Δ changes   near s = {}", v.rank_changes.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", "));
        }
        println!("regularity       min {:.4} at s = {:.4}", v.min_regularity, v.min_regularity_at);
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
        println!("gauge h          angle {:.6} rad, t = ({:.6}, {:.6}) m", s.gauge.angle, s.gauge.t[0], s.gauge.t[1]);
        println!("time             {:.1} ms", s.timings_ms.total);
        if let Some(p) = &out {
            println!("map              {p}");
        }
    }
    Ok(())
}
