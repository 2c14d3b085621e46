//! SVG figure of a flat-output map, in the spirit of the paper's figures: the robot drawn at shapes
//! spread over S with its flat output held at the identity (so the flat-output frame is the fixed
//! world frame at the centre), the reference link's frame at each shape, and the offset of the
//! flat output from the reference link over S.

use crate::lie::Motion;
use crate::map::Evaluator;
use crate::section::VerdictKind;
use std::fmt::Write;

/// Text with the XML specials escaped.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Words of `s` in lines of at most `width` pixels at `size` px (sans-serif averages about 0.6 em
/// a character); a word longer than a line is cut with an ellipsis.
fn wrap(s: &str, width: f64, size: f64) -> Vec<String> {
    let max = ((width / (0.6 * size)).floor() as usize).max(8);
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for w in s.split_whitespace() {
        let w: String = if w.chars().count() > max { w.chars().take(max - 1).chain(std::iter::once('…')).collect() } else { w.to_string() };
        if !cur.is_empty() && cur.chars().count() + 1 + w.chars().count() > max {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(&w);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// Write `s` wrapped to `width` from (x, y) down; returns the y below the last line.
fn text(o: &mut String, x: f64, y: f64, width: f64, size: f64, extra: &str, s: &str) -> f64 {
    let mut y = y;
    for line in wrap(s, width, size) {
        let _ = writeln!(o, r#"<text x="{x}" y="{y:.1}" font-size="{size}"{extra}>{}</text>"#, esc(&line));
        y += size * 1.25;
    }
    y
}

/// Render the figure as an SVG document.
pub fn svg(ev: &Evaluator, title: &str) -> String {
    let b = &ev.bundle;
    // Along the first shape coordinate (the others at their lower end, 0 on a circle).
    let factors = ev.section.mesh.space.factors();
    let mesh = &crate::fem::Mesh::new(factors[0], ev.section.mesh.elements);
    let rest: Vec<f64> = factors[1..].iter().map(|f| crate::fem::Mesh::new(*f, 1).lower()).collect();
    let at = |s: f64| -> Vec<f64> { std::iter::once(s).chain(rest.iter().copied()).collect() };
    let n = 12;
    let mut segs: Vec<(usize, [f64; 2], [f64; 2])> = Vec::new();
    let mut frames: Vec<(usize, [f64; 2], f64)> = Vec::new();
    let mut offsets: Vec<(f64, f64, f64)> = Vec::new();
    for i in 0..n {
        let s = mesh.lower() + mesh.length() * i as f64 / n as f64;
        let q = ev.configuration(&at(s), &Motion::identity());
        let kin = b.model.kinematics(&q);
        for (li, l) in b.model.links.iter().enumerate() {
            if let Some(j) = l.parent_joint {
                let p = b.model.joints[j].parent;
                if !b.model.joints[j].is_virtual {
                    segs.push((i, [kin.pos[p].x, kin.pos[p].z], [kin.pos[li].x, kin.pos[li].z]));
                }
            }
            if l.mass > 0.0 {
                let c = kin.pos[li] + kin.rot[li] * l.com;
                segs.push((i, [kin.pos[li].x, kin.pos[li].z], [c.x, c.z]));
            }
        }
        let r = ev.reference;
        let ang = kin.rot[r][(0, 2)].atan2(kin.rot[r][(0, 0)]);
        frames.push((i, [kin.pos[r].x, kin.pos[r].z], ang));
        offsets.push((s, -kin.pos[r].x, -kin.pos[r].z));
    }
    let mut ext: f64 = 0.05;
    for (_, a, c) in &segs {
        ext = ext.max(a[0].abs()).max(a[1].abs()).max(c[0].abs()).max(c[1].abs());
    }
    ext *= 1.2;
    let (w, h) = (900.0, 480.0);
    let sc = 200.0 / ext;
    let (cx, cy) = (230.0, 250.0);
    let tx = |p: [f64; 2]| (cx + p[0] * sc, cy - p[1] * sc);
    let color = |i: usize| format!("hsl({}, 70%, 45%)", (i * 360) / n);
    let mut o = String::new();
    let _ = writeln!(o, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#);
    let v = &ev.section.verdict;
    let flat = v.verdict != VerdictKind::None;
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let mut y = text(&mut o, 10.0, 20.0, w - 20.0, 14.0, "", title);
    let verdict = match v.verdict {
        VerdictKind::Flat => format!("verdict: flat. {}", v.reason),
        VerdictKind::FlatExcept => format!("verdict: flat except on a singular set. {}", v.reason),
        VerdictKind::Approximate => format!("verdict: approximate flat output. {}", v.reason),
        VerdictKind::None => {
            format!("verdict: none, no geometric flat output: {}. The section drawn is the solver's best attempt, not a flat output.", v.reason)
        }
    };
    let verdict_color = if flat { "black" } else { "firebrick" };
    y = text(&mut o, 10.0, y, w - 20.0, 12.0, &format!(r#" fill="{verdict_color}""#), &verdict);
    if let Some(e) = &ev.section.error_estimate {
        let how = if e.observed_order.is_some() { "observed" } else { "nominal" };
        let line = format!("error estimate: {:.1e} m, {:.1e} rad (against {} elements, order {:.1} {how})", e.position, e.angle, e.coarse_elements, e.order);
        y = text(&mut o, 10.0, y, w - 20.0, 12.0, "", &line);
    }
    let what = if flat { "with the flat output fixed at the origin" } else { "with the section's frame fixed at the origin" };
    text(&mut o, 10.0, y, 470.0, 12.0, "", &format!("robot over S {what} (x right, z up); frames: reference link '{}'", ev.section.reference_link));
    for (i, a, c) in &segs {
        let (x1, y1) = tx(*a);
        let (x2, y2) = tx(*c);
        let _ = writeln!(o, r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{}" stroke-width="2" opacity="0.8"/>"#, color(*i));
    }
    for (i, p, a) in &frames {
        let (x, y) = tx(*p);
        let l = 25.0;
        let _ =
            writeln!(o, r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="1"/>"#, x + l * a.sin(), y - l * a.cos(), color(*i));
        let _ = writeln!(o, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="{}"/>"#, color(*i));
    }
    if flat {
        let (ox, oy) = tx([0.0, 0.0]);
        let _ = writeln!(
            o,
            r#"<line x1="{ox}" y1="{oy}" x2="{}" y2="{oy}" stroke="red" stroke-width="3"/><line x1="{ox}" y1="{oy}" x2="{ox}" y2="{}" stroke="blue" stroke-width="3"/><text x="{}" y="{}">flat output</text>"#,
            ox + 40.0,
            oy - 40.0,
            ox + 5.0,
            oy + 16.0
        );
    }
    // Offset panel.
    let (px, py, pw, ph) = (500.0, 110.0, 370.0, 310.0);
    let _ = writeln!(o, r#"<rect x="{px}" y="{py}" width="{pw}" height="{ph}" fill="none" stroke="gray"/>"#);
    let origin = if flat { "flat-output origin" } else { "section origin (not a flat output)" };
    text(
        &mut o,
        px,
        py - 22.0,
        pw,
        12.0,
        "",
        &format!("{origin} relative to '{}' over {} (world x: solid, z: dashed)", ev.section.reference_link, b.shape_names()[0]),
    );
    let m = offsets.iter().fold(1e-9f64, |a, v| a.max(v.1.abs()).max(v.2.abs()));
    let fine: Vec<(f64, f64, f64)> = (0..=120)
        .map(|i| {
            let s = mesh.lower() + mesh.length() * i as f64 / 120.0;
            let q = ev.configuration(&at(s), &Motion::identity());
            let (_, p) = b.model.link_pose(&q, ev.reference);
            (s, -p.x, -p.z)
        })
        .collect();
    for (k, dash) in [(1usize, ""), (2, r#" stroke-dasharray="5,4""#)] {
        let pts: Vec<String> = fine
            .iter()
            .map(|v| {
                let val = if k == 1 { v.1 } else { v.2 };
                format!("{:.1},{:.1}", px + pw * (v.0 - mesh.lower()) / mesh.length(), py + ph / 2.0 - val / m * ph * 0.45)
            })
            .collect();
        let _ = writeln!(o, r#"<polyline points="{}" fill="none" stroke="black"{dash}/>"#, pts.join(" "));
    }
    for node in mesh.node_positions() {
        let x = px + pw * (node - mesh.lower()) / mesh.length();
        let _ = writeln!(o, r#"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="silver"/>"#, py + ph - 6.0, py + ph);
    }
    text(&mut o, px, py + ph + 16.0, pw, 12.0, "", &format!("±{m:.4} m; ticks: element boundaries"));
    o.push_str("</svg>\n");
    o
}
