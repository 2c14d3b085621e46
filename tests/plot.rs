//! The SVG figure states the verdict, draws no flat-output frame for a `none` map, escapes names
//! and keeps every text line inside the canvas.
mod common;
use common::*;

/// (x, font size, text) of every <text> element.
fn texts(svg: &str) -> Vec<(f64, f64, String)> {
    svg.lines()
        .filter_map(|l| {
            let start = l.find("<text ")?;
            let l = &l[start..];
            let attr = |name: &str| -> Option<f64> {
                let k = l.find(&format!(" {name}=\""))? + name.len() + 3;
                l[k..].split('"').next()?.parse().ok()
            };
            let body = l.split('>').nth(1)?.split("</text").next()?.to_string();
            Some((attr("x")?, attr("font-size").unwrap_or(12.0), body))
        })
        .collect()
}

fn fits(svg: &str) {
    for (x, size, t) in texts(svg) {
        let unescaped = t.replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"");
        let right = x + unescaped.chars().count() as f64 * 0.6 * size;
        assert!(right <= 900.0 + 1e-9, "text runs off the 900 px canvas (to {right:.0} px): {t}");
    }
}

#[test]
fn none_map_has_no_flat_output_frame() {
    let (_, ev) = solve(&cartpole_urdf(1.0, 0.1, 0.008, 0.5), CARTPOLE_PROBLEM);
    let svg = geoflat::plot::svg(&ev, "cartpole: flat-output map");
    assert!(svg.contains("verdict: none"), "{svg}");
    assert!(!svg.contains(">flat output</text>"), "a none map must not draw a flat-output frame");
    assert!(svg.contains("not a flat output"));
    fits(&svg);
}

#[test]
fn flat_map_states_its_verdict_and_long_names_fit() {
    let long = format!("aerial_manipulator_&_<{}>", "very_long_name_".repeat(12));
    let urdf = am_urdf(1.5, 0.02, 0.3, 0.004, 0.1, 0.25)
        .replace(r#"<robot name="am">"#, &format!(r#"<robot name="{}">"#, long.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")));
    let (map, ev) = solve(&urdf, &am_problem(4, "momentum", "arm_link"));
    assert_eq!(map.robot, long);
    let title = format!("{}: flat-output map over {} (C/∫√G = {:.1e})", map.robot, map.shape_joint, map.section.verdict.constraint_residual);
    let svg = geoflat::plot::svg(&ev, &title);
    assert!(svg.contains("verdict: flat."), "{svg}");
    assert!(svg.contains(">flat output</text>"));
    assert!(svg.contains("&amp;_&lt;very"), "names are escaped");
    assert!(!svg.contains("_&_<"), "no raw specials");
    fits(&svg);
}

/// One `<g class="panel">` of a heat-map figure: its plot area (px), the shape range it spans,
/// its title, its cells (x, y, width, height, fill) and its singular marks (x, y, width, height).
struct HeatPanel {
    plot: [f64; 4],
    shape: [f64; 4],
    name: String,
    cells: Vec<([f64; 4], String)>,
    marks: Vec<[f64; 4]>,
}

fn attr<'a>(l: &'a str, name: &str) -> Option<&'a str> {
    let k = l.find(&format!(" {name}=\""))? + name.len() + 3;
    l[k..].split('"').next()
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|x| x.parse().unwrap()).collect()
}

fn heat_panels(svg: &str) -> Vec<HeatPanel> {
    let mut out: Vec<HeatPanel> = Vec::new();
    let mut open = false;
    for l in svg.lines() {
        if l.starts_with(r#"<g class="panel""#) {
            let (p, s) = (numbers(attr(l, "data-plot").unwrap()), numbers(attr(l, "data-shape").unwrap()));
            out.push(HeatPanel { plot: [p[0], p[1], p[2], p[3]], shape: [s[0], s[1], s[2], s[3]], name: String::new(), cells: Vec::new(), marks: Vec::new() });
            open = true;
        } else if l.starts_with("</g>") {
            open = false;
        } else if open {
            let p = out.last_mut().unwrap();
            if l.starts_with("<text") && p.name.is_empty() {
                p.name = l.split('>').nth(1).unwrap().split("</text").next().unwrap().to_string();
            } else if l.starts_with("<rect") {
                let r = ["x", "y", "width", "height"].map(|k| attr(l, k).unwrap().parse::<f64>().unwrap());
                let inside = r[1] >= p.plot[1] - 1e-9 && r[1] + r[3] <= p.plot[1] + p.plot[3] + 1e-9;
                if attr(l, "class") == Some("singular") {
                    p.marks.push(r);
                } else if inside && attr(l, "fill") != Some("none") {
                    p.cells.push((r, attr(l, "fill").unwrap().to_string()));
                }
            }
        }
    }
    out
}

impl HeatPanel {
    /// The pixel position of shape s (x: first coordinate rightwards, y: second upwards).
    fn pixel(&self, s: &[f64]) -> (f64, f64) {
        let [px, py, w, h] = self.plot;
        let [a0, b0, a1, b1] = self.shape;
        (px + w * (s[0] - a0) / (b0 - a0), py + h * (1.0 - (s[1] - a1) / (b1 - a1)))
    }
    /// The shape at a pixel position.
    fn shape_at(&self, x: f64, y: f64) -> [f64; 2] {
        let [px, py, w, h] = self.plot;
        let [a0, b0, a1, b1] = self.shape;
        [a0 + (b0 - a0) * (x - px) / w, a1 + (b1 - a1) * (1.0 - (y - py) / h)]
    }
    fn marked(&self, x: f64, y: f64) -> bool {
        self.marks.iter().any(|r| r[0] <= x && x <= r[0] + r[2] && r[1] <= y && y <= r[1] + r[3])
    }
    fn cell_at(&self, x: f64, y: f64) -> &str {
        &self.cells.iter().find(|(r, _)| r[0] <= x && x < r[0] + r[2] && r[1] <= y && y < r[1] + r[3]).unwrap_or_else(|| panic!("no cell at ({x}, {y})")).1
    }
}

fn rgb(fill: &str) -> [f64; 3] {
    let c = |i: usize| u8::from_str_radix(&fill[1 + 2 * i..3 + 2 * i], 16).unwrap() as f64 / 255.0;
    [c(0), c(1), c(2)]
}

#[test]
fn torus_heat_maps_mark_the_singular_set_where_the_map_says() {
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").unwrap();
    let mut problem = geoflat::problem::Problem::parse(&std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap()).unwrap();
    problem.solver.elements = 4;
    let bundle = geoflat::map::build_bundle(&urdf, &problem).unwrap();
    let section = geoflat::section::Solver::new(&bundle, &problem.solver).unwrap().solve(&mut |_| {}).unwrap();
    let map = geoflat::map::FlatOutputMap::from_json(&geoflat::map::FlatOutputMap::new(&bundle, &problem, &urdf, section).to_json()).unwrap();
    let ev = map.evaluator().unwrap();
    assert_eq!(map.section.verdict.verdict, geoflat::section::VerdictKind::FlatExcept);
    let svg = geoflat::plot::heat_maps(&ev, "spatial_aerial_manipulator over T²").expect("a 2-D map has heat maps");
    fits(&svg);
    // Size: 900 px wide; regularity + 3 translations + 3 rotation-vector components in rows of 4.
    let head = svg.lines().next().unwrap();
    assert_eq!((attr(head, "width"), attr(head, "height")), (Some("900"), Some("700")), "{head}");
    let panels = heat_panels(&svg);
    assert_eq!(panels.len(), 7);
    assert!(panels[0].name.starts_with("regularity"), "{}", panels[0].name);
    let field = map.regularity_field().unwrap().unwrap();
    let n = field.samples().per_coordinate;
    assert_eq!(panels[0].cells.len(), n * n, "one cell per grid point");
    for p in &panels[1..] {
        assert_eq!(p.cells.len(), geoflat::plot::HEAT_SAMPLES.pow(2), "{}", p.name);
        assert_eq!(p.plot[2..], [geoflat::plot::HEAT_PANEL; 2]);
    }
    // The regularity's colours increase (in luminance) with its value.
    let lum = |f: &str| {
        let c = rgb(f);
        0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
    };
    let mut by_value: Vec<(f64, f64)> = (0..n * n)
        .map(|k| {
            let (x, y) = panels[0].pixel(&field.point(k));
            (field.samples().values[k].unwrap(), lum(panels[0].cell_at(x, y)))
        })
        .collect();
    by_value.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(by_value.windows(2).all(|w| w[1].1 >= w[0].1 - 0.01), "colour not monotonic in the regularity");
    assert!(by_value[0].1 < by_value[n * n - 1].1 - 0.3);
    // The singular set is marked where the map says, on every panel: each reported point's pixel
    // and every pixel whose centre the map refuses are marked; each mark is centred on a refused
    // shape; a pixel well inside the regular region is not marked.
    let points: Vec<Vec<f64>> = map.section.verdict.singular_set.as_ref().unwrap().points.iter().map(|p| p.0.clone()).collect();
    for p in &panels {
        assert!(!p.marks.is_empty(), "{}", p.name);
        for s in &points {
            let wrapped = [s[0].rem_euclid(std::f64::consts::TAU), s[1].rem_euclid(std::f64::consts::TAU)];
            let (x, y) = p.pixel(&wrapped);
            assert!(p.marked(x, y), "{}: reported singular point {s:?} (pixel {x:.1}, {y:.1}) is not marked", p.name);
        }
        let [px, py, w, h] = p.plot;
        let mut refused = 0;
        for i in 0..w as usize {
            for j in 0..h as usize {
                let (x, y) = (px + i as f64 + 0.5, py + j as f64 + 0.5);
                if ev.singular_at(&p.shape_at(x, y)).is_some() {
                    refused += 1;
                    assert!(p.marked(x, y), "{}: pixel ({x}, {y}) is refused by the map but not marked", p.name);
                }
            }
        }
        for r in &p.marks {
            let s = p.shape_at(r[0] + 0.5 * r[2], r[1] + 0.5 * r[3]);
            assert!(ev.singular_at(&s).is_some(), "{}: a mark centred on {s:?}, which the map does not refuse", p.name);
            assert!(r[2] >= geoflat::plot::MIN_MARK - 1e-3 && r[3] >= geoflat::plot::MIN_MARK - 1e-3);
        }
        let (x, y) = p.pixel(&[0.7, 1.2]);
        assert!(!p.marked(x, y) && ev.singular_at(&[0.7, 1.2]).is_none());
        // Marked: the strips drawn 2 px tall, nowhere near the whole panel.
        let marked = (0..w as usize * h as usize).filter(|k| p.marked(px + (k % w as usize) as f64 + 0.5, py + (k / w as usize) as f64 + 0.5)).count();
        assert!(marked >= refused && (marked as f64) < 0.1 * w * h, "{}: {marked} marked pixels", p.name);
    }
    // An offset component against the kinematics: the rotation vector's x of the flat output
    // relative to the reference frame, g_ref(q)⁻¹ at the configuration with y = identity; its sign
    // in the colour (red: positive, blue: negative).
    let p = panels.iter().find(|p| p.name.starts_with("rotation vector x")).unwrap();
    let m = geoflat::plot::HEAT_SAMPLES;
    let mut checked = 0;
    let vals: Vec<(f64, [f64; 2])> = (0..m * m)
        .map(|k| {
            let s = [std::f64::consts::TAU * ((k % m) as f64 + 0.5) / m as f64, std::f64::consts::TAU * ((k / m) as f64 + 0.5) / m as f64];
            let q = ev.configuration(&s, &geoflat::lie::Motion::identity());
            let rel = ev.bundle.link_group_component(&q, ev.reference).inverse();
            (nalgebra::Rotation3::from_matrix_unchecked(rel.r).scaled_axis().x, s)
        })
        .collect();
    let peak = vals.iter().fold(0.0f64, |a, v| a.max(v.0.abs()));
    assert!(peak > 0.05, "the rotation varies over S: {peak}");
    for (v, s) in &vals {
        if v.abs() > 0.1 * peak {
            let (x, y) = p.pixel(s);
            let c = rgb(p.cell_at(x, y));
            assert_eq!(c[0] > c[2], *v > 0.0, "rotation vector x = {v} at {s:?}, colour {c:?}");
            checked += 1;
        }
    }
    assert!(checked > m * m / 4, "{checked}");
}

#[test]
fn one_dimensional_maps_have_no_heat_maps() {
    let (_, ev) = solve(&cartpole_urdf(1.0, 0.1, 0.008, 0.5), CARTPOLE_PROBLEM);
    assert!(geoflat::plot::heat_maps(&ev, "cartpole").is_none());
}
