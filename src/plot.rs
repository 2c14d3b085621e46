//! SVG figure of a flat-output map, in the spirit of the paper's figures: the robot drawn at shapes
//! spread over S with its flat output held at the identity (so the flat-output frame is the fixed
//! world frame at the centre), the reference link's frame at each shape, and the offset of the
//! flat output from the reference link over S.

use crate::lie::Planar;
use crate::map::Evaluator;
use std::fmt::Write;

/// Render the figure as an SVG document.
pub fn svg(ev: &Evaluator, title: &str) -> String {
    let b = &ev.bundle;
    let mesh = &ev.section.mesh;
    let n = 12;
    let mut segs: Vec<(usize, [f64; 2], [f64; 2])> = Vec::new();
    let mut frames: Vec<(usize, [f64; 2], f64)> = Vec::new();
    let mut offsets: Vec<(f64, f64, f64)> = Vec::new();
    for i in 0..n {
        let s = mesh.lower() + mesh.length() * i as f64 / n as f64;
        let q = ev.configuration(s, &Planar::identity());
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
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/><text x="10" y="20" font-size="14">{title}</text>"#);
    let _ = writeln!(o, r#"<text x="10" y="40">robot over S with the flat output fixed at the origin (x right, z up); frames: reference link '{}'</text>"#, ev.section.reference_link);
    for (i, a, c) in &segs {
        let (x1, y1) = tx(*a);
        let (x2, y2) = tx(*c);
        let _ = writeln!(o, r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{}" stroke-width="2" opacity="0.8"/>"#, color(*i));
    }
    for (i, p, a) in &frames {
        let (x, y) = tx(*p);
        let l = 25.0;
        let _ = writeln!(o, r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="1"/>"#, x + l * a.sin(), y - l * a.cos(), color(*i));
        let _ = writeln!(o, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="{}"/>"#, color(*i));
    }
    let (ox, oy) = tx([0.0, 0.0]);
    let _ = writeln!(o, r#"<line x1="{ox}" y1="{oy}" x2="{}" y2="{oy}" stroke="red" stroke-width="3"/><line x1="{ox}" y1="{oy}" x2="{ox}" y2="{}" stroke="blue" stroke-width="3"/><text x="{}" y="{}">flat output</text>"#, ox + 40.0, oy - 40.0, ox + 5.0, oy + 16.0);
    // Offset panel.
    let (px, py, pw, ph) = (500.0, 80.0, 370.0, 340.0);
    let _ = writeln!(o, r#"<rect x="{px}" y="{py}" width="{pw}" height="{ph}" fill="none" stroke="gray"/><text x="{px}" y="{}">flat-output origin relative to '{}' (world x: solid, z: dashed) over {}</text>"#, py - 8.0, ev.section.reference_link, b.shape_name());
    let m = offsets.iter().fold(1e-9f64, |a, v| a.max(v.1.abs()).max(v.2.abs()));
    let fine: Vec<(f64, f64, f64)> = (0..=120)
        .map(|i| {
            let s = mesh.lower() + mesh.length() * i as f64 / 120.0;
            let q = ev.configuration(s, &Planar::identity());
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
    let _ = writeln!(o, r#"<text x="{px}" y="{}">±{m:.4} m; ticks: element boundaries</text>"#, py + ph + 16.0);
    o.push_str("</svg>\n");
    o
}
