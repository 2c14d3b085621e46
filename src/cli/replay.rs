//! `geoflat replay`: the flat output along a recorded rosbag2 bag.

use super::read;
use geoflat::error::{Error, ShellError};
use geoflat::problem::Problem;

#[derive(clap::Args)]
pub struct Args {
    /// The bag: its directory (with metadata.yaml) or one .mcap / .db3 file.
    pub bag: String,
    /// Problem file (actuation, symmetry, solver settings).
    #[arg(long)]
    pub problem: String,
    /// Use this URDF instead of the bag's robot_description.
    #[arg(long)]
    pub urdf: Option<String>,
    /// Output bag directory (MCAP storage; must not exist).
    #[arg(long, conflicts_with = "csv")]
    pub out: Option<String>,
    /// Output CSV file.
    #[arg(long)]
    pub csv: Option<String>,
    #[arg(long, default_value = "/robot_description")]
    pub description_topic: String,
    #[arg(long, default_value = "/joint_states")]
    pub joint_states_topic: String,
    /// Base pose topic of a free-flyer (nav_msgs/Odometry or geometry_msgs/PoseStamped).
    #[arg(long, default_value = "/odom")]
    pub base_topic: String,
    /// Largest stamp difference between a joint state and its base pose (s).
    #[arg(long, default_value_t = geoflat::stream::DEFAULT_TOLERANCE)]
    pub tolerance: f64,
    #[arg(long, default_value = "/geoflat/flat_output")]
    pub output_topic: String,
    #[arg(long, default_value = "world")]
    pub world_frame: String,
    /// No progress on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: Args) -> Result<(), ShellError> {
    let Args { bag, problem, urdf, out, csv, description_topic, joint_states_topic, base_topic, tolerance, output_topic, world_frame, quiet } = a;
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(Error::Input(format!("--tolerance {tolerance} must be a non-negative number of seconds")).into());
    }
    let problem = Problem::parse(&read(&problem)?)?;
    let urdf = urdf.map(|u| read(&u)).transpose()?;
    let reader = geoflat::bag::BagReader::open(std::path::Path::new(&bag)).map_err(|e| Error::Input(e.to_string()))?;
    let opts = geoflat::replay::ReplayOptions { description_topic, joint_states_topic, base_topic, tolerance, output_topic, world_frame, ..Default::default() };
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
    if st.singular > 0 {
        eprintln!(
            "{} of the flat outputs have their shape inside the map's singular set (published; the lift is singular there: `singular` 1 in the CSV)",
            st.singular
        );
    }
    if let Some(d) = r.dropped.first() {
        eprintln!("first dropped: {}", d.reason);
    }
    Ok(())
}
