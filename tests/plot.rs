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
