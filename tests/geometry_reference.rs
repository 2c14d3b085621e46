//! Pointwise geometry against the independent reference implementation's numbers
//! (tests/data/reference-cases.json): T, trivialized metric, locked inertia, connection, G, rank Δ, K.
mod common;
use common::*;
use geoflat::map::build_bundle;
use geoflat::problem::Problem;

#[test]
fn geometry_matches_reference_cases() {
    let data: serde_json::Value = serde_json::from_str(&std::fs::read_to_string("tests/data/reference-cases.json").unwrap()).unwrap();
    let mut checked = 0;
    for case in data["cases"].as_array().unwrap() {
        let p = &case["params"];
        let f = |k: &str| p[k].as_f64().unwrap();
        let (urdf, problem, link) = match (case["system"].as_str().unwrap(), case["reference_trivialization"].as_str().unwrap()) {
            // The problem names the reference link (massless welded links it does not name are
            // pruned from the model).
            ("planar_rocket", t) => {
                let link = if t == "com" { "base_link" } else { "thrust_point" };
                (rocket_urdf(f("m"), f("J"), f("r")), rocket_problem(f("r"), 8, link), link)
            }
            ("planar_aerial_manipulator", t) => (
                am_urdf(f("m_q"), f("J_q"), f("m_a"), f("J_a"), f("l_q"), f("l_a")),
                am_problem(8, "momentum", "auto"),
                if t == "arm" { "arm_link" } else { "base_link" },
            ),
            ("cartpole", _) => (cartpole_urdf(f("m_c"), f("m_p"), f("J_p"), f("l")), CARTPOLE_PROBLEM.to_string(), "cart"),
            _ => continue,
        };
        let b = build_bundle(&urdf, &Problem::parse(&problem).unwrap()).unwrap();
        let r = b.model.link_index(link).unwrap();
        for smp in case["geometry_reference"]["samples"].as_array().unwrap() {
            let g = b.geometry(&[smp["s"].as_f64().unwrap()], r);
            let close = |a: f64, e: &serde_json::Value, what: &str| {
                let e = e.as_f64().unwrap();
                assert!((a - e).abs() <= 1e-9 * (1.0 + e.abs()), "{} s={}: {what} {a} vs {e}", case["id"], smp["s"]);
            };
            let mat = |m: &nalgebra::DMatrix<f64>, e: &serde_json::Value, what: &str| {
                for (i, row) in e.as_array().unwrap().iter().enumerate() {
                    for (j, v) in row.as_array().unwrap().iter().enumerate() {
                        close(m[(i, j)], v, what);
                    }
                }
            };
            mat(&g.t, &smp["T"], "T");
            mat(&g.metric, &smp["metric_blocks_Mtriv"], "metric");
            mat(&g.locked_inertia, &smp["locked_inertia_I"], "locked inertia");
            for (k, v) in smp["local_connection_A"].as_array().unwrap().iter().enumerate() {
                close(g.connection[k], v, "connection");
            }
            close(g.shape_metric[(0, 0)], &smp["shape_metric_G"], "G");
            assert_eq!(g.rank_delta as u64, smp["rank_Delta"].as_u64().unwrap(), "{} rank", case["id"]);
            mat(&g.k, &smp["K_sum_PtP"], "K");
            checked += 1;
        }
    }
    assert!(checked >= 40, "only {checked} samples checked");
}
