//! URDF XML -> a plain description of links and joints (with their line numbers), read with
//! roxmltree. Strict where the dynamics are (links, joints, origins, axes, limits, inertials,
//! masses): a missing or malformed value is an error naming the element and its line. Lenient
//! everywhere else: `<visual>`, `<collision>`, `<material>`, `<transmission>`, `<gazebo>`, Drake's
//! `<frame>` and any unknown element or attribute are skipped (unknown top-level elements are
//! listed in one warning).

use crate::error::{Error, Result};

/// Deepest element nesting accepted (a real URDF nests about 5 deep; Gazebo plugins a few more).
pub const MAX_DEPTH: usize = 256;

/// A pose `<origin xyz rpy>` (m, rad; rpy about fixed x, y, z).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Origin {
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
}

/// `<inertial>`: COM pose in the link frame, mass (kg), inertia about the COM in the COM frame
/// (kg m²) as [ixx, ixy, ixz, iyy, iyz, izz].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub origin: Origin,
    pub mass: f64,
    pub inertia: [f64; 6],
    pub line: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RawLink {
    pub name: String,
    pub line: u32,
    pub inertial: Option<Inertial>,
}

/// URDF joint types (`spherical` is not URDF but some exporters write it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawJointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
    Floating,
    Planar,
    Spherical,
}

impl RawJointKind {
    pub fn name(self) -> &'static str {
        match self {
            RawJointKind::Revolute => "revolute",
            RawJointKind::Continuous => "continuous",
            RawJointKind::Prismatic => "prismatic",
            RawJointKind::Fixed => "fixed",
            RawJointKind::Floating => "floating",
            RawJointKind::Planar => "planar",
            RawJointKind::Spherical => "spherical",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct RawJoint {
    pub name: String,
    pub line: u32,
    pub kind: RawJointKind,
    pub parent: String,
    pub child: String,
    pub origin: Origin,
    /// `<axis xyz>` as written (default +x), not normalized.
    pub axis: [f64; 3],
    /// `<limit lower upper>` when the element is present (attributes default to 0, as urdfdom).
    pub limit: Option<(f64, f64)>,
    /// The joint named by `<mimic joint>`.
    pub mimic: Option<String>,
}

/// What a URDF says about the dynamics, in document order.
#[derive(Clone, Debug, PartialEq)]
pub struct RawRobot {
    pub name: String,
    pub links: Vec<RawLink>,
    pub joints: Vec<RawJoint>,
    pub warnings: Vec<String>,
}

/// Top-level elements that carry nothing for the dynamics and are skipped without a word.
const KNOWN_IGNORED: &[&str] = &["material", "transmission", "gazebo", "frame", "ros2_control", "plugin"];

/// Read the URDF text.
pub fn read(text: &str) -> Result<RawRobot> {
    if text.trim().is_empty() {
        return Err(Error::Urdf("the URDF is empty".into()));
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    check_depth(text)?;
    let opt = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
    let doc = roxmltree::Document::parse_with_options(text, opt).map_err(|e| Error::Urdf(format!("the XML is not well formed: {e}")))?;
    // Line of a node by binary search over the line starts (roxmltree's text_pos_at scans the
    // text from the start, which is quadratic over a large file).
    let line_starts: Vec<usize> = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
    let line = |n: roxmltree::Node| line_starts.partition_point(|&s| s <= n.range().start) as u32;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(Error::Urdf(format!("the root element is <{}> (line {}); a URDF's root element is <robot>", root.tag_name().name(), line(root))));
    }
    if let Some(x) = doc.descendants().find(|n| n.is_element() && n.tag_name().namespace().is_some_and(|ns| ns.contains("xacro"))) {
        return Err(Error::Urdf(format!(
            "<{}:{}> at line {} is a xacro macro: expand the file first (`xacro robot.urdf.xacro > robot.urdf`)",
            x.lookup_prefix(x.tag_name().namespace().unwrap_or_default()).unwrap_or("xacro"),
            x.tag_name().name(),
            line(x)
        )));
    }
    let name = root.attribute("name").map(str::to_string).ok_or_else(|| Error::Urdf(format!("<robot> (line {}) has no name attribute", line(root))))?;
    let mut links = Vec::new();
    let mut joints = Vec::new();
    let mut unknown: Vec<String> = Vec::new();
    for el in root.children().filter(|n| n.is_element()) {
        match el.tag_name().name() {
            "link" => links.push(read_link(el, line(el), &line)?),
            "joint" => joints.push(read_joint(el, line(el))?),
            other if KNOWN_IGNORED.contains(&other) => {}
            other => {
                if !unknown.iter().any(|u| u == other) {
                    unknown.push(other.to_string());
                }
            }
        }
    }
    let mut warnings = Vec::new();
    if !unknown.is_empty() {
        warnings.push(format!("ignored unknown element{} <{}> in <robot>", if unknown.len() > 1 { "s" } else { "" }, unknown.join(">, <")));
    }
    Ok(RawRobot { name, links, joints, warnings })
}

/// Refuse documents nested deeper than [`MAX_DEPTH`] before any tree is built (a scan of the
/// tags that ignores comments, CDATA, processing instructions and quoted attribute values).
fn check_depth(text: &str) -> Result<()> {
    let b = text.as_bytes();
    let (mut i, mut depth, mut line) = (0usize, 0usize, 1u32);
    while i < b.len() {
        match b[i] {
            b'\n' => line += 1,
            b'<' => {
                let rest = &b[i..];
                let skip_to = |end: &[u8]| rest.windows(end.len()).position(|w| w == end).map(|p| p + end.len());
                let skipped = if rest.starts_with(b"<!--") {
                    skip_to(b"-->")
                } else if rest.starts_with(b"<![CDATA[") {
                    skip_to(b"]]>")
                } else if rest.starts_with(b"<?") {
                    skip_to(b"?>")
                } else if rest.starts_with(b"<!") {
                    skip_to(b">")
                } else {
                    None
                };
                if let Some(n) = skipped {
                    line += rest[..n].iter().filter(|&&c| c == b'\n').count() as u32;
                    i += n;
                    continue;
                }
                // A tag: find its end outside quotes.
                let closing = rest.get(1) == Some(&b'/');
                let mut j = 1;
                let mut quote = None;
                while j < rest.len() {
                    let c = rest[j];
                    match quote {
                        Some(q) if c == q => quote = None,
                        Some(_) => {}
                        None if c == b'"' || c == b'\'' => quote = Some(c),
                        None if c == b'>' => break,
                        None => {}
                    }
                    if c == b'\n' {
                        line += 1;
                    }
                    j += 1;
                }
                let self_closing = j > 1 && rest.get(j - 1) == Some(&b'/');
                if closing {
                    depth = depth.saturating_sub(1);
                } else if !self_closing {
                    depth += 1;
                    if depth > MAX_DEPTH {
                        return Err(Error::Urdf(format!("elements are nested more than {MAX_DEPTH} deep (at line {line}): this is not a URDF")));
                    }
                }
                i += j + 1;
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

fn attr<'a>(el: roxmltree::Node<'a, '_>, name: &str, what: &dyn Fn() -> String) -> Result<&'a str> {
    el.attribute(name).ok_or_else(|| Error::Urdf(format!("{}: <{}> has no {name} attribute", what(), el.tag_name().name())))
}

fn number(s: &str, el: &str, attr: &str, what: &dyn Fn() -> String) -> Result<f64> {
    let x: f64 = s.trim().parse().map_err(|_| Error::Urdf(format!("{}: <{el} {attr}=\"{s}\"> is not a number", what())))?;
    if !x.is_finite() {
        return Err(Error::Urdf(format!("{}: <{el} {attr}=\"{s}\"> must be finite", what())));
    }
    Ok(x)
}

fn vec3(s: &str, el: &str, attr: &str, what: &dyn Fn() -> String) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split_whitespace().collect();
    if parts.len() != 3 {
        return Err(Error::Urdf(format!("{}: <{el} {attr}=\"{s}\"> needs 3 numbers, found {}", what(), parts.len())));
    }
    let mut v = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        v[k] = number(p, el, attr, what)?;
    }
    Ok(v)
}

fn child<'a, 'i>(el: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
    el.children().find(|n| n.is_element() && n.tag_name().name() == name)
}

fn read_origin(el: Option<roxmltree::Node>, what: &dyn Fn() -> String) -> Result<Origin> {
    let Some(el) = el else { return Ok(Origin::default()) };
    let xyz = el.attribute("xyz").map(|s| vec3(s, "origin", "xyz", what)).transpose()?.unwrap_or([0.0; 3]);
    let rpy = el.attribute("rpy").map(|s| vec3(s, "origin", "rpy", what)).transpose()?.unwrap_or([0.0; 3]);
    Ok(Origin { xyz, rpy })
}

fn read_link(el: roxmltree::Node, line: u32, line_of: &dyn Fn(roxmltree::Node) -> u32) -> Result<RawLink> {
    let name = el.attribute("name").ok_or_else(|| Error::Urdf(format!("<link> at line {line} has no name attribute")))?.to_string();
    let what = || format!("link '{name}' (line {line})");
    let inertial = match child(el, "inertial") {
        None => None,
        Some(i) => {
            let iline = line_of(i);
            let origin = read_origin(child(i, "origin"), &what)?;
            let m = child(i, "mass").ok_or_else(|| Error::Urdf(format!("{}: <inertial> has no <mass>", what())))?;
            let mass = number(attr(m, "value", &what)?, "mass", "value", &what)?;
            let t = child(i, "inertia").ok_or_else(|| Error::Urdf(format!("{}: <inertial> has no <inertia>", what())))?;
            let mut inertia = [0.0; 6];
            for (k, a) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"].iter().enumerate() {
                inertia[k] = number(attr(t, a, &what)?, "inertia", a, &what)?;
            }
            Some(Inertial { origin, mass, inertia, line: iline })
        }
    };
    Ok(RawLink { name, line, inertial })
}

fn read_joint(el: roxmltree::Node, line: u32) -> Result<RawJoint> {
    let name = el.attribute("name").ok_or_else(|| Error::Urdf(format!("<joint> at line {line} has no name attribute")))?.to_string();
    let what = || format!("joint '{name}' (line {line})");
    let kind = match attr(el, "type", &what)? {
        "revolute" => RawJointKind::Revolute,
        "continuous" => RawJointKind::Continuous,
        "prismatic" => RawJointKind::Prismatic,
        "fixed" => RawJointKind::Fixed,
        "floating" => RawJointKind::Floating,
        "planar" => RawJointKind::Planar,
        "spherical" | "ball" => RawJointKind::Spherical,
        other => {
            return Err(Error::Urdf(format!("{}: type '{other}' is not a URDF joint type (revolute, continuous, prismatic, fixed, floating, planar)", what())));
        }
    };
    let link_of = |tag: &str| -> Result<String> {
        let e = child(el, tag).ok_or_else(|| Error::Urdf(format!("{}: no <{tag} link=\"...\"/>", what())))?;
        Ok(attr(e, "link", &what)?.to_string())
    };
    let parent = link_of("parent")?;
    let child_link = link_of("child")?;
    let origin = read_origin(child(el, "origin"), &what)?;
    let axis = match child(el, "axis") {
        Some(a) => vec3(attr(a, "xyz", &what)?, "axis", "xyz", &what)?,
        None => [1.0, 0.0, 0.0],
    };
    let limit = match child(el, "limit") {
        None => None,
        Some(l) => {
            let get = |a: &str| l.attribute(a).map(|s| number(s, "limit", a, &what)).transpose().map(|v| v.unwrap_or(0.0));
            Some((get("lower")?, get("upper")?))
        }
    };
    let mimic = child(el, "mimic").map(|m| m.attribute("joint").unwrap_or("").to_string());
    Ok(RawJoint { name, line, kind, parent, child: child_link, origin, axis, limit, mimic })
}
