//! The Lie-group interface (src/lie/groups.rs) on Rⁿ, SE(2), SO(3), SE(3): group laws, the action,
//! exp ∘ log, Ad = conjugation, ad = derivative of Ad, dexp = the body velocity of exp along a line
//! (all derivatives by dual numbers, independently of the closed forms), dexp⁻¹ ∘ dexp = id, the
//! section's body velocity Ω (against duals), project ∘ pose = id, and
//! SE(2) as the x–z-plane subgroup of SE(3) (same poses for the embedded algebra element).
use geoflat::lie::LieGroup;
use geoflat::lie::groups::{Se2, Se3, So3, Translations};
use nalgebra::{Matrix3, Vector3};
use num_dual::Dual64;
use proptest::prelude::*;

fn dual(x: &[f64]) -> Vec<Dual64> {
    x.iter().map(|v| Dual64::from_re(*v)).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn pose_diff<G: LieGroup>(g: &G, a: &G::Element<f64>, b: &G::Element<f64>) -> f64 {
    let ((ra, ta), (rb, tb)) = (g.pose(a), g.pose(b));
    (ra - rb).amax().max((ta - tb).amax())
}

/// The world twist (v, ω) of a dual curve's pose derivative: body (R⁻¹Ṙ, R⁻¹ṗ) or, at the
/// identity, the spatial one.
fn body_twist<G: LieGroup>(g: &G, h: &G::Element<Dual64>) -> (Vector3<f64>, Vector3<f64>) {
    let (r, t) = g.pose(h);
    let (r0, dr) = (r.map(|x| x.re), r.map(|x| x.eps));
    let dt = t.map(|x| x.eps);
    let w: Matrix3<f64> = r0.transpose() * dr;
    (r0.transpose() * dt, Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]))
}

/// Algebra coordinates with bounded rotation (|ω| < 2.5) for the group's dimension.
fn xi_for(dim: usize, raw: &[f64]) -> Vec<f64> {
    raw[..dim].to_vec()
}

/// Every property on one group. `small`: algebra elements for which log inverts exp.
fn laws<G: LieGroup>(g: &G, a: &[f64], b: &[f64], c: &[f64], p: Vector3<f64>) -> Result<(), TestCaseError> {
    let n = g.dim();
    let (xa, xb, xc) = (xi_for(n, a), xi_for(n, b), xi_for(n, c));
    let (ga, gb, gc) = (g.exp::<f64>(&xa), g.exp::<f64>(&xb), g.exp::<f64>(&xc));
    // Group laws and the action.
    let l = g.compose(&g.compose(&ga, &gb), &gc);
    let r = g.compose(&ga, &g.compose(&gb, &gc));
    prop_assert!(pose_diff(g, &l, &r) <= 1e-12, "associativity");
    prop_assert!(pose_diff(g, &g.compose(&ga, &g.inverse(&ga)), &g.identity()) <= 1e-12, "inverse");
    let ab = g.act(&g.compose(&ga, &gb), &p);
    let a_b = g.act(&ga, &g.act(&gb, &p));
    prop_assert!((ab - a_b).amax() <= 1e-12, "action");
    // exp ∘ log and log ∘ exp.
    prop_assert!(max_diff(&g.log(&ga), &xa) <= 1e-9, "log(exp(ξ)) = ξ: {:?} vs {xa:?}", g.log(&ga));
    prop_assert!(pose_diff(g, &g.exp::<f64>(&g.log(&gb)), &gb) <= 1e-12, "exp(log(g)) = g");
    // Ad_g ξ is the twist of g exp(tξ) g⁻¹ at t = 0.
    let t = Dual64::new(0.0, 1.0);
    let gd = g.exp::<Dual64>(&dual(&xa));
    let line: Vec<Dual64> = xb.iter().map(|x| t * *x).collect();
    let conj = g.compose(&g.compose(&gd, &g.exp(&line)), &g.inverse(&gd));
    let (v, w) = body_twist(g, &conj);
    let ad_g = g.adjoint(&ga, &xb);
    let (av, aw) = g.twist(&ad_g);
    prop_assert!((v - av).amax().max((w - aw).amax()) <= 1e-10, "Ad = conjugation");
    // ad_ξ η = d/dt Ad_{exp(tξ)} η.
    let line_a: Vec<Dual64> = xa.iter().map(|x| t * *x).collect();
    let moved = g.adjoint(&g.exp(&line_a), &dual(&xb));
    let d: Vec<f64> = moved.iter().map(|x| x.eps).collect();
    prop_assert!(max_diff(&d, &g.ad(&xa, &xb)) <= 1e-10, "ad = derivative of Ad");
    // dexp: exp(ξ)⁻¹ d/dt exp(ξ + tη) = dexp_{−ξ} η.
    let curve: Vec<Dual64> = xa.iter().zip(&xb).map(|(x, e)| Dual64::new(*x, *e)).collect();
    let (bv, bw) = body_twist(g, &g.exp(&curve));
    let minus: Vec<f64> = xa.iter().map(|x| -x).collect();
    let (dv, dw) = g.twist(&g.dexp(&minus, &xb));
    prop_assert!((bv - dv).amax().max((bw - dw).amax()) <= 1e-9, "dexp vs duals: ({bv:?}, {bw:?}) vs ({dv:?}, {dw:?})");
    // The section's body velocity: exp(tω0) exp(ζ + tζ′) has body velocity
    // section_velocity(ζ, ζ′, ω0) at t = 0 (c is ω0).
    let curve: Vec<Dual64> = xa.iter().zip(&xb).map(|(x, e)| Dual64::new(*x, *e)).collect();
    let winding: Vec<Dual64> = xc.iter().map(|x| t * *x).collect();
    let (sv, sw) = body_twist(g, &g.compose(&g.exp(&winding), &g.exp(&curve)));
    let (ov, ow) = g.twist(&g.section_velocity(&xa, &xb, &xc));
    prop_assert!((sv - ov).amax().max((sw - ow).amax()) <= 1e-9, "section velocity vs duals: ({sv:?}, {sw:?}) vs ({ov:?}, {ow:?})");
    // ... and it is differentiable (the transcription differentiates it by duals).
    let (dz, ddz): (Vec<Dual64>, Vec<Dual64>) = (xa.iter().map(|x| Dual64::new(*x, 1.0)).collect(), dual(&xb));
    prop_assert!(g.section_velocity(&dz, &ddz, &xc).iter().all(|x| x.re.is_finite() && x.eps.is_finite()));
    // project(pose(g)) = g.
    let (r, tr) = g.pose(&gb);
    prop_assert!(pose_diff(g, &g.project(&r, &tr), &gb) <= 1e-12, "project ∘ pose = id");
    // dexp⁻¹ ∘ dexp = id.
    let back = g.dexp_inv(&xa, &g.dexp(&xa, &xb)).expect("dexp invertible for |ω| < 2π");
    prop_assert!(max_diff(&back, &xb) <= 1e-9, "dexp_inv");
    Ok(())
}

fn algebra() -> impl Strategy<Value = Vec<f64>> {
    // Six coordinates in [-1.4, 1.4]: rotation vectors of norm < 2.5 < π.
    proptest::collection::vec(-1.4f64..1.4, 6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn se3(a in algebra(), b in algebra(), c in algebra(), p in proptest::array::uniform3(-3.0f64..3.0)) {
        laws(&Se3, &a, &b, &c, Vector3::from(p))?;
    }

    #[test]
    fn so3(a in algebra(), b in algebra(), c in algebra(), p in proptest::array::uniform3(-3.0f64..3.0)) {
        laws(&So3, &a, &b, &c, Vector3::from(p))?;
    }

    #[test]
    fn se2(a in algebra(), b in algebra(), c in algebra(), p in proptest::array::uniform3(-3.0f64..3.0)) {
        laws(&Se2, &a, &b, &c, Vector3::from(p))?;
    }

    #[test]
    fn translations(a in algebra(), b in algebra(), c in algebra(), p in proptest::array::uniform3(-3.0f64..3.0), axis in proptest::array::uniform3(-1.0f64..1.0)) {
        prop_assume!(Vector3::from(axis).norm() > 0.1);
        for g in [Translations::new(&[Vector3::from(axis)]).unwrap(), Translations::planar(), Translations::spatial()] {
            laws(&g, &a, &b, &c, Vector3::from(p))?;
        }
    }

    #[test]
    fn dexp_closed_forms_at_small_and_moderate_angles(xi in algebra(), eta in algebra(), scale in prop_oneof![Just(1e-9), Just(1e-4), Just(0.3), Just(0.5), Just(1.0)]) {
        // Near the series threshold (θ² = 1/4) and at tiny angles: closed forms against the
        // defining series Σ ad^k/(k+1)!, summed here independently.
        let xi: Vec<f64> = xi.iter().map(|x| x * scale).collect();
        for (dim, closed) in [(6, Se3.dexp(&xi, &eta)), (3, So3.dexp(&xi[..3], &eta[..3]))] {
            let ad = |a: &[f64]| if dim == 6 { Se3.ad(&xi, a) } else { So3.ad(&xi[..3], a) };
            let mut term = eta[..dim].to_vec();
            let mut sum = term.clone();
            for k in 1..40 {
                term = ad(&term).iter().map(|x| x / (k + 1) as f64).collect();
                for (s, t) in sum.iter_mut().zip(&term) { *s += t; }
            }
            prop_assert!(max_diff(&closed, &sum) <= 1e-13, "dim {dim}: {closed:?} vs {sum:?}");
        }
    }

    #[test]
    fn the_motion_exp_of_se3_is_the_quaternion_exp(xi in algebra(), scale in prop_oneof![Just(1e-9), Just(1e-4), Just(0.35), Just(0.5), Just(1.0), Just(2.2)]) {
        // Group::exp (Rodrigues on the rotation matrix, the pipeline's path) against Se3's exp
        // through the unit quaternion, at tiny angles, around the series threshold θ² = 1/4 and
        // up to θ ≈ 5.3 (past π); with Taylor jets, so that the derivatives agree too.
        use geoflat::jet::Jet;
        let xi: Vec<f64> = xi.iter().map(|x| x * scale).collect();
        let line: Vec<Jet<4>> = xi.iter().enumerate().map(|(i, x)| Jet::new([*x, 0.3 - 0.1 * i as f64, 0.05 * i as f64, -0.02])).collect();
        let m = geoflat::lie::Group::Se3.exp(&line);
        let (r, t) = Se3.pose(&Se3.exp(&line));
        for k in 0..4 {
            let d = (m.r.map(|x| x.c[k]) - r.map(|x| x.c[k])).amax().max((m.t.map(|x| x.c[k]) - t.map(|x| x.c[k])).amax());
            prop_assert!(d <= 1e-13, "coefficient {k}: {d:e} at {xi:?}");
        }
    }

    #[test]
    fn se2_is_the_xz_plane_subgroup_of_se3(xi in proptest::array::uniform3(-2.0f64..2.0)) {
        let planar = Se2.exp::<f64>(&xi);
        let spatial = Se3.exp::<f64>(&[xi[0], 0.0, xi[1], 0.0, xi[2], 0.0]);
        let ((r1, t1), (r2, t2)) = (Se2.pose(&planar), Se3.pose(&spatial));
        prop_assert!((r1 - r2).amax().max((t1 - t2).amax()) <= 1e-12, "SE(2) pose {r1:?} {t1:?} vs SE(3) {r2:?} {t2:?}");
        let (s, c) = xi[2].sin_cos();
        // R_y(a) maps +z towards +x: the body z axis is (sin a, 0, cos a).
        prop_assert!((r1 * Vector3::z() - Vector3::new(s, 0.0, c)).amax() <= 1e-12);
    }
}

#[test]
fn dependent_or_missing_translation_axes_are_refused() {
    assert!(Translations::new(&[]).is_none());
    assert!(Translations::new(&[Vector3::x(), Vector3::x() * 2.0]).is_none());
    assert!(Translations::new(&[Vector3::x(), Vector3::y(), Vector3::z(), Vector3::x()]).is_none());
    let g = Translations::new(&[Vector3::new(3.0, 0.0, 4.0)]).unwrap();
    assert_eq!(g.exp::<f64>(&[5.0]), Vector3::new(3.0, 0.0, 4.0));
}

#[test]
fn exp_is_differentiable_at_the_identity() {
    // Dual numbers through exp at ξ = 0 (no √0): the derivative is the twist itself.
    let line: Vec<Dual64> = (0..6).map(|i| Dual64::new(0.0, (i + 1) as f64)).collect();
    let (r, t) = Se3.pose(&Se3.exp(&line));
    assert!(r.iter().chain(t.iter()).all(|x| x.re.is_finite() && x.eps.is_finite()));
    let (v, w) = body_twist(&Se3, &Se3.exp(&line));
    assert!((v - Vector3::new(1.0, 2.0, 3.0)).amax() < 1e-15 && (w - Vector3::new(4.0, 5.0, 6.0)).amax() < 1e-15);
    let (_, w) = body_twist(&So3, &So3.exp(&line[..3]));
    assert!((w - Vector3::new(1.0, 2.0, 3.0)).amax() < 1e-15);
}

/// Map files: a planar motion is written as `{angle, t}` (the form maps of planar robots have
/// always had), any other as `{rotation, translation}`; both read back to the same motion.
#[test]
fn motions_are_written_in_their_planar_or_spatial_form() {
    use geoflat::lie::{Motion, Planar};
    for angle in [0.0, 1.3, -2.9, 3.1] {
        let m = Motion::of_planar(&Planar { angle, t: [0.4, -1.2] });
        let v = serde_json::to_value(m).unwrap();
        assert!(v.get("angle").is_some() && v.get("rotation").is_none(), "{v}");
        let back: Motion<f64> = serde_json::from_value(v).unwrap();
        assert!((back.r - m.r).amax() <= 1e-15 && (back.t - m.t).amax() <= 1e-15);
    }
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
    let m = Motion { r: q.to_rotation_matrix().into_inner(), t: nalgebra::Vector3::new(0.1, 0.2, 0.3) };
    let v = serde_json::to_value(m).unwrap();
    assert!(v.get("rotation").is_some(), "{v}");
    let back: Motion<f64> = serde_json::from_value(v).unwrap();
    assert!((back.r - m.r).amax() <= 1e-15 && (back.t - m.t).amax() <= 1e-15);
    assert!(serde_json::from_str::<Motion<f64>>(r#"{"rotation": [0, 0, 0, 0], "translation": [0, 0, 0]}"#).is_err());
}
