//! Bench binary (`cargo bench --bench eval`): spatial flat-output evaluations per second, y(q) from
//! a configuration (what `geoflat eval`, the ToFlatOutput service and the live stream compute per
//! configuration), in f64 on one core, for the spatial aerial manipulator's map of
//! tests/common/spatial_map.rs (SE(3), S = a box, a 2-D tensor mesh), over configurations spread
//! over S with random base poses. (The planar rate is printed by `cargo bench --bench solve`.)
use geoflat::map::Evaluator;
use std::time::Instant;

#[path = "../tests/common/spatial_map.rs"]
mod spatial_map;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median evaluations per second over `reps` passes of `qs`, and a checksum of the outputs.
fn rate(ev: &Evaluator, qs: &[Vec<f64>], reps: usize) -> (f64, f64) {
    let mut rates = Vec::new();
    let mut check = 0.0;
    for _ in 0..reps {
        let t = Instant::now();
        check = 0.0;
        for q in qs {
            let y = ev.flat_output(q);
            check += y.t.x + y.r[(0, 1)];
        }
        rates.push(qs.len() as f64 / t.elapsed().as_secs_f64());
    }
    (median(rates), check)
}

fn main() {
    let reps: usize = std::env::var("GEOFLAT_BENCH_REPS").ok().and_then(|s| s.parse().ok()).unwrap_or(30).max(1);
    let n = 10_000;
    // Spatial.
    let (urdf, problem) = spatial_map::robot();
    let ev = spatial_map::evaluator(&urdf, &problem);
    let qs: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let x = k as f64;
            let mut q = ev.bundle.model.neutral();
            q[..3].copy_from_slice(&[0.3 * x.sin(), -0.2 * x.cos(), 1.0 + 0.1 * x.cos()]);
            let quat = nalgebra::UnitQuaternion::from_euler_angles(0.3 * x.sin(), -0.2 * x.cos(), 0.7 * x);
            q[3..7].copy_from_slice(&[quat.i, quat.j, quat.k, quat.w]);
            let (pan, tilt) = (ev.bundle.shape_coords[0], ev.bundle.shape_coords[1]);
            q[pan] = -1.9 + 3.8 * (x / n as f64);
            q[tilt] = 0.3 + 2.5 * ((7.0 * x / n as f64) % 1.0);
            q
        })
        .collect();
    let (r, check) = rate(&ev, &qs, reps);
    println!("eval spatial_aerial_manipulator (SE(3), S = box, 2-D mesh): {:.2} M evaluations/s ({check:.3e})", r * 1e-6);
}
