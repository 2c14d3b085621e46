//! Spatial free-flyers (G = SE(3)) over two-dimensional shape spaces: the bundle and the pointwise
//! geometry of the shipped spatial aerial manipulators against closed forms. Δ is the translations
//! (rank 3, the span of the three translation generators: see ../shared/notes/spatial.md), so K is
//! the metric projector onto that span; with the origin of the reference trivialization at the
//! system COM the locked inertia is block diagonal, (m I₃, I_com).
use geoflat::bundle::ShapeDomain;
use geoflat::lie::Group;
use geoflat::map::build_bundle;
use geoflat::problem::Problem;
use nalgebra::DMatrix;

fn bundle(name: &str) -> geoflat::bundle::Bundle {
    let urdf = std::fs::read_to_string(format!("robots/{name}.urdf")).unwrap();
    let problem = Problem::parse(&std::fs::read_to_string(format!("robots/{name}.yaml")).unwrap()).unwrap();
    build_bundle(&urdf, &problem).unwrap()
}

/// K of the span of the translation generators: Σ (M u)(M u)ᵀ over an M-orthonormal basis u of
/// it, pulled back to the trivialized coordinates by T.
fn translation_k(b: &geoflat::bundle::Bundle, geo: &geoflat::geometry::ShapeGeometry) -> DMatrix<f64> {
    let mut kin = b.model.kinematics(&geo.q);
    let m = b.model.mass_matrix(&mut kin);
    let gens = b.generators(&geo.q).columns(0, 3).into_owned();
    // M-orthonormalize (Cholesky of the Gram matrix).
    let gram = gens.transpose() * &m * &gens;
    let l = gram.cholesky().unwrap().l();
    let u = &gens * l.try_inverse().unwrap().transpose();
    let mu = &m * &u;
    geo.t.transpose() * (&mu * mu.transpose()) * &geo.t
}

#[test]
fn spatial_aerial_manipulators_have_se3_bundles_over_two_dimensional_shape_spaces() {
    for (name, second) in [
        ("spatial_aerial_manipulator", ShapeDomain::Circle),
        ("spatial_aerial_manipulator_tilt_limited", ShapeDomain::Interval { lower: 0.2, upper: std::f64::consts::PI - 0.2 }),
    ] {
        let b = bundle(name);
        assert_eq!(b.group, Group::Se3, "{name}");
        assert_eq!((b.model.nq(), b.model.nv(), b.shape_dim()), (9, 8, 2), "{name}");
        assert_eq!(b.shape_names(), ["pan_joint", "tilt_joint"], "{name}");
        let f = b.space.factors();
        assert_eq!(f[0], ShapeDomain::Circle, "{name}");
        match (f[1], second) {
            (ShapeDomain::Interval { lower, upper }, ShapeDomain::Interval { lower: l, upper: u }) => {
                assert!((lower - l).abs() < 1e-9 && (upper - u).abs() < 1e-9, "{name}: {lower} {upper}")
            }
            (a, b) => assert_eq!(a, b, "{name}"),
        }
        assert_eq!(b.n_inputs(), 6);
    }
}

#[test]
fn delta_is_the_translations_and_the_locked_inertia_is_block_diagonal_at_the_com() {
    for name in ["spatial_aerial_manipulator", "spatial_aerial_manipulator_tilt_limited"] {
        let b = bundle(name);
        let mass = b.model.total_mass();
        let links: Vec<usize> = ["base_link", "pan_link", "arm_link"].iter().map(|l| b.model.link_index(l).unwrap()).collect();
        for &link in &links {
            for i in 0..5 {
                for j in 0..5 {
                    let s = [0.3 + 1.2 * i as f64, 0.25 + 0.6 * j as f64];
                    let geo = b.geometry(&s, link);
                    assert_eq!(geo.rank_delta, 3, "{name}, link {link}, s = {s:?}");
                    let want = translation_k(&b, &geo);
                    let err = (&geo.k - &want).amax() / want.amax();
                    assert!(err <= 1e-9, "{name}, link {link}, s = {s:?}: K differs from the translations' by {err:e}");
                    // The COM reference: 𝕀 = [[m I, 0], [0, I_com]] (v first, then ω).
                    let li = &geo.locked_inertia;
                    let scale = li.amax();
                    let top = li.view((0, 0), (3, 3)) - DMatrix::identity(3, 3) * mass;
                    assert!(top.amax() <= 1e-12 * scale && li.view((0, 3), (3, 3)).amax() <= 1e-12 * scale, "{name}, s = {s:?}: {li}");
                    // q0(s) puts the system COM at the origin.
                    assert!(geo.com.iter().all(|x| x.abs() <= 1e-12), "{name}, s = {s:?}: COM {:?}", geo.com);
                }
            }
        }
    }
}
