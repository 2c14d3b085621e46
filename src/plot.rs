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

/// Canvas width of the heat-map figure (px).
pub const HEAT_WIDTH: f64 = 900.0;
/// Side of one heat map's plot area (px).
pub const HEAT_PANEL: f64 = 180.0;
/// Panels per row.
pub const HEAT_COLUMNS: usize = 4;
/// Samples per shape coordinate of the offset components' heat maps.
pub const HEAT_SAMPLES: usize = 40;
/// Smallest width or height (px) a mark of the singular set is drawn with (a fold strip is a few
/// mrad wide: thinner than a pixel).
pub const MIN_MARK: f64 = 2.0;
/// Fill of the singular set's marks.
pub const SINGULAR_FILL: &str = "#ff00ff";
/// Height of the header (title and verdict) and of one row of panels (px).
const HEAT_HEADER: f64 = 120.0;
const HEAT_ROW: f64 = 290.0;
const HEAT_PITCH: f64 = 220.0;

/// The colour of t ∈ [0, 1] on a scale of anchor colours (RGB), linear between anchors.
fn scale(anchors: &[[f64; 3]], t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (anchors.len() - 1) as f64;
    let i = (x.floor() as usize).min(anchors.len() - 2);
    let f = x - i as f64;
    let c: Vec<u8> = (0..3).map(|k| (255.0 * (anchors[i][k] + f * (anchors[i + 1][k] - anchors[i][k]))).round() as u8).collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Sequential (dark blue → green → yellow) for the regularity.
const SEQUENTIAL: [[f64; 3]; 4] = [[0.27, 0.0, 0.33], [0.19, 0.41, 0.56], [0.21, 0.72, 0.47], [0.99, 0.91, 0.14]];
/// Diverging (blue → white → red) for signed components.
const DIVERGING: [[f64; 3]; 3] = [[0.13, 0.4, 0.67], [0.97, 0.97, 0.97], [0.7, 0.09, 0.17]];
/// Undefined regularity.
const UNDEFINED_FILL: &str = "#808080";

/// One heat map: a name, its cells (lower corner and size in shape coordinates, colour), and the
/// colour bar's ends.
struct Panel {
    name: String,
    cells: Vec<([f64; 2], [f64; 2], String)>,
    bar: (String, String, Vec<String>),
}

/// The figure of a map over a two-dimensional shape space as an SVG document: heat maps of the
/// regularity on the solver's sample grid (log scale; grey where undefined) and of the flat
/// output's pose relative to the reference trivialization's frame, φ(s)⁻¹ h (translation in m;
/// for rotating groups the rotation vector in rad, or the angle about +y), each with the singular
/// set of a `flat_except` map filled in [`SINGULAR_FILL`] (marks at least [`MIN_MARK`] px wide).
/// x: the first shape joint, rightwards; y: the second, upwards. Each panel is a `<g
/// class="panel">` whose `data-plot` is its plot area (x, y, width, height in px) and `data-shape`
/// the shape range it spans (lower, upper per coordinate); the singular marks are its `<rect
/// class="singular">`. None unless d = 2.
pub fn heat_maps(ev: &Evaluator, title: &str) -> Option<String> {
    let space = &ev.section.mesh.space;
    if space.dim() != 2 {
        return None;
    }
    let b = &ev.bundle;
    let names = b.shape_names();
    let axes: Vec<crate::fem::Mesh> = space.factors().iter().map(|f| crate::fem::Mesh::new(*f, 1)).collect();
    let (lo, len): (Vec<f64>, Vec<f64>) = axes.iter().map(|m| (m.lower(), m.length())).unzip();
    let v = &ev.section.verdict;
    let mut panels: Vec<Panel> = Vec::new();
    // The regularity on its grid.
    let field = v.regularity_grid.as_ref().and_then(|g| crate::map::RegularityField::new(space, g).ok());
    if let Some(f) = &field {
        let g = f.samples();
        let n = g.per_coordinate as f64;
        let finite: Vec<f64> = g.values.iter().flatten().copied().filter(|x| x.is_finite() && *x > 0.0).collect();
        let top = finite.iter().fold(f64::MIN_POSITIVE, |a, b| a.max(*b)).log10().ceil();
        let bottom = finite.iter().fold(f64::INFINITY, |a, b| a.min(*b)).log10().floor().max(top - 4.0).min(top - 1.0);
        let cells = (0..g.values.len())
            .map(|k| {
                let p = f.point(k);
                let corner = [p[0] - 0.5 * len[0] / n, p[1] - 0.5 * len[1] / n];
                let fill = match g.values[k] {
                    Some(x) if x > 0.0 => scale(&SEQUENTIAL, (x.log10() - bottom) / (top - bottom)),
                    Some(_) => scale(&SEQUENTIAL, 0.0),
                    None => UNDEFINED_FILL.to_string(),
                };
                (corner, [len[0] / n, len[1] / n], fill)
            })
            .collect();
        let power = |e: f64| format!("{}", 10f64.powi(e as i32));
        let bar = (format!("≤ {}", power(bottom)), power(top), (0..=8).map(|i| scale(&SEQUENTIAL, i as f64 / 8.0)).collect());
        panels.push(Panel { name: format!("regularity (log scale, {0}×{0})", g.per_coordinate), cells, bar });
    }
    // The flat output relative to the reference frame, on a finer grid (cell centres).
    let m = HEAT_SAMPLES;
    let at = |i: usize, j: usize| [lo[0] + len[0] * (i as f64 + 0.5) / m as f64, lo[1] + len[1] * (j as f64 + 0.5) / m as f64];
    let group = b.group;
    let rel: Vec<Motion<f64>> = (0..m * m)
        .map(|k| {
            let s = at(k % m, k / m);
            crate::section::transition(&group, &ev.mesh, &ev.section.coefficients, &ev.section.winding, &s).inverse().compose(&ev.section.gauge)
        })
        .collect();
    let mut components: Vec<(String, Vec<f64>)> = Vec::new();
    let axis_names = ["x", "y", "z"];
    let translations: &[usize] = if group.is_planar() { &[0, 2] } else { &[0, 1, 2] };
    for &i in translations {
        components.push((format!("translation {} (m)", axis_names[i]), rel.iter().map(|y| y.t[i]).collect()));
    }
    match group {
        crate::lie::Group::Se3 => {
            let rv: Vec<nalgebra::Vector3<f64>> = rel.iter().map(|y| nalgebra::Rotation3::from_matrix_unchecked(y.r).scaled_axis()).collect();
            for (i, a) in axis_names.iter().enumerate() {
                components.push((format!("rotation vector {a} (rad)"), rv.iter().map(|r| r[i]).collect()));
            }
        }
        crate::lie::Group::Se2 => components.push(("angle about +y (rad)".into(), rel.iter().map(|y| y.planar().angle).collect())),
        _ => {}
    }
    for (name, vals) in components {
        let peak = vals.iter().fold(0.0f64, |a, x| if x.is_finite() { a.max(x.abs()) } else { a });
        // Below 1e-9 the component is zero up to round-off: drawn white.
        let range = peak.max(1e-9);
        let cells = (0..m * m)
            .map(|k| {
                let c = at(k % m, k / m);
                let corner = [c[0] - 0.5 * len[0] / m as f64, c[1] - 0.5 * len[1] / m as f64];
                (corner, [len[0] / m as f64, len[1] / m as f64], scale(&DIVERGING, 0.5 + 0.5 * vals[k] / range))
            })
            .collect();
        let ends = if peak < 1e-9 { ("zero: |·| < 1e-9".to_string(), String::new()) } else { (format!("−{range:.3e}"), format!("+{range:.3e}")) };
        let bar = (ends.0, ends.1, (0..=8).map(|i| scale(&DIVERGING, i as f64 / 8.0)).collect());
        panels.push(Panel { name, cells, bar });
    }
    let marks = ev.singular_boxes();
    let rows = panels.len().div_ceil(HEAT_COLUMNS);
    let (w, h) = (HEAT_WIDTH, HEAT_HEADER + rows as f64 * HEAT_ROW);
    let mut o = String::new();
    let _ = writeln!(o, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#);
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let mut y = text(&mut o, 10.0, 20.0, w - 20.0, 14.0, "", title);
    let verdict = match v.verdict {
        VerdictKind::Flat => format!("verdict: flat. {}", v.reason),
        VerdictKind::FlatExcept => format!("verdict: flat except on a singular set (filled magenta, drawn at least {MIN_MARK} px wide). {}", v.reason),
        VerdictKind::Approximate => format!("verdict: approximate flat output. {}", v.reason),
        VerdictKind::None => {
            format!("verdict: none, no geometric flat output: {}. The section drawn is the solver's best attempt, not a flat output.", v.reason)
        }
    };
    y = text(&mut o, 10.0, y, w - 20.0, 12.0, "", &verdict);
    let what = format!(
        "over S: {} → (x), {} ↑ (y); the flat output's pose relative to the reference frame of '{}' (φ(s)⁻¹ h){}",
        names[0],
        names[1],
        ev.section.reference_link,
        if field.is_none() { "; no regularity grid stored in this map" } else { "" }
    );
    text(&mut o, 10.0, y, w - 20.0, 12.0, "", &what);
    for (p, panel) in panels.iter().enumerate() {
        let (px, py) = (40.0 + (p % HEAT_COLUMNS) as f64 * HEAT_PITCH, HEAT_HEADER + 30.0 + (p / HEAT_COLUMNS) as f64 * HEAT_ROW);
        let side = HEAT_PANEL;
        let to_px = |s: [f64; 2]| (px + side * (s[0] - lo[0]) / len[0], py + side * (1.0 - (s[1] - lo[1]) / len[1]));
        let _ = writeln!(
            o,
            r#"<g class="panel" data-plot="{px} {py} {side} {side}" data-shape="{} {} {} {}" shape-rendering="crispEdges">"#,
            lo[0],
            lo[0] + len[0],
            lo[1],
            lo[1] + len[1]
        );
        text(&mut o, px - 30.0, py - 10.0, HEAT_PITCH - 10.0, 11.0, "", &panel.name);
        for (corner, size, fill) in &panel.cells {
            let (x0, y1) = to_px(*corner);
            let (x1, y0) = to_px([corner[0] + size[0], corner[1] + size[1]]);
            let _ = writeln!(o, r#"<rect x="{x0:.3}" y="{y0:.3}" width="{:.3}" height="{:.3}" fill="{fill}"/>"#, x1 - x0, y1 - y0);
        }
        // The singular set, wrapped onto the panel on circles.
        for [a, c] in &marks {
            for (dx, dy) in wraps(a, c, &lo, &len, space) {
                let (x0, y1) = to_px([a[0] + dx, a[1] + dy]);
                let (x1, y0) = to_px([c[0] + dx, c[1] + dy]);
                let (mut x0, mut x1, mut y0, mut y1) = (x0.max(px), x1.min(px + side), y0.max(py), y1.min(py + side));
                if x1 - x0 < MIN_MARK {
                    let mid = 0.5 * (x0 + x1);
                    (x0, x1) = (mid - 0.5 * MIN_MARK, mid + 0.5 * MIN_MARK);
                }
                if y1 - y0 < MIN_MARK {
                    let mid = 0.5 * (y0 + y1);
                    (y0, y1) = (mid - 0.5 * MIN_MARK, mid + 0.5 * MIN_MARK);
                }
                let _ =
                    writeln!(o, r#"<rect class="singular" x="{x0:.3}" y="{y0:.3}" width="{:.3}" height="{:.3}" fill="{SINGULAR_FILL}"/>"#, x1 - x0, y1 - y0);
            }
        }
        let _ = writeln!(o, r#"<rect x="{px}" y="{py}" width="{side}" height="{side}" fill="none" stroke="gray"/>"#);
        let _ = writeln!(o, r#"<text x="{px}" y="{:.1}" font-size="10">{:.2}</text>"#, py + side + 12.0, lo[0]);
        let _ = writeln!(o, r#"<text x="{:.1}" y="{:.1}" font-size="10">{:.2}</text>"#, px + side - 24.0, py + side + 12.0, lo[0] + len[0]);
        let _ = writeln!(o, r#"<text x="{:.1}" y="{:.1}" font-size="10">{:.2}</text>"#, px - 30.0, py + side, lo[1]);
        let _ = writeln!(o, r#"<text x="{:.1}" y="{:.1}" font-size="10">{:.2}</text>"#, px - 30.0, py + 8.0, lo[1] + len[1]);
        // The colour bar.
        let (bx, by, bw) = (px, py + side + 22.0, side / panel.bar.2.len() as f64);
        for (i, c) in panel.bar.2.iter().enumerate() {
            let _ = writeln!(o, r#"<rect x="{:.2}" y="{by}" width="{bw:.2}" height="8" fill="{c}"/>"#, bx + i as f64 * bw);
        }
        let _ = writeln!(o, r#"<text x="{bx}" y="{:.1}" font-size="10">{}</text>"#, by + 20.0, esc(&panel.bar.0));
        let right = bx + side - 0.6 * 10.0 * panel.bar.1.chars().count() as f64;
        let _ = writeln!(o, r#"<text x="{right:.1}" y="{:.1}" font-size="10">{}</text>"#, by + 20.0, esc(&panel.bar.1));
        o.push_str("</g>\n");
    }
    o.push_str("</svg>\n");
    Some(o)
}

/// The shifts (whole turns on circles) that bring the box [a, c] onto the shape space's fundamental
/// domain, one per copy that overlaps it.
fn wraps(a: &[f64], c: &[f64], lo: &[f64], len: &[f64], space: &crate::fem::ShapeSpace) -> Vec<(f64, f64)> {
    let shifts = |r: usize| -> Vec<f64> {
        if space.factors()[r] != crate::bundle::ShapeDomain::Circle {
            return vec![0.0];
        }
        let mut out = Vec::new();
        for k in -1i32..=1 {
            let d = k as f64 * len[r];
            if c[r] + d > lo[r] && a[r] + d < lo[r] + len[r] {
                out.push(d);
            }
        }
        out
    };
    let (sx, sy) = (shifts(0), shifts(1));
    sx.iter().flat_map(|dx| sy.iter().map(move |dy| (*dx, *dy))).collect()
}
