//! The lift's one kinematics pass for a floating base (`Bundle::floating_configuration_at`): the
//! configuration q = h · q0(s) it describes is `configuration_at`'s, and the forces from its
//! kinematics (the joint motions at q, the world quantities at q0(s)) are those of a full
//! kinematics pass at q: the input matrix F (invariant under moving the floating root) and the RNEA's
//! τ, on f64 and on Taylor jets (s(t) and g(t) moving), for both reference points and several links.
use geoflat::jet::Jet;
use geoflat::lie::{Group, Motion};
use geoflat::map::build_bundle;
use geoflat::problem::{Problem, ReferencePoint};

fn sequence() -> impl FnMut() -> f64 {
    // xorshift64, uniform in [−0.5, 0.5).
    let mut state = 0x2545_f491_4f6c_dd1du64;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn check<const N: usize>(reference_point: ReferencePoint, link: &str, next: &mut impl FnMut() -> f64) -> f64 {
    let urdf = std::fs::read_to_string("robots/spatial_aerial_manipulator.urdf").unwrap();
    let problem = Problem::parse(&std::fs::read_to_string("robots/spatial_aerial_manipulator.yaml").unwrap()).unwrap();
    let mut b = build_bundle(&urdf, &problem).unwrap();
    b.reference_point = reference_point;
    let m = &b.model;
    let reference = m.link_index(link).unwrap();
    let mut jet = |scale: f64| Jet::<N>::new(std::array::from_fn(|k| if k == 0 { scale * next() } else { next() }));
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let s: Vec<Jet<N>> = (0..2).map(|_| jet(6.0)).collect();
        let xi: Vec<Jet<N>> = (0..6).map(|_| jet(3.0)).collect();
        let g: Motion<Jet<N>> = Group::Se3.exp(&xi);
        let c = b.floating_configuration_at(&s, &g, reference).expect("a floating root");
        let q = b.configuration_at(&s, &g, reference);
        let q_parts = b.act(&c.motion, &c.neutral);
        for (a, e) in q_parts.iter().zip(&q) {
            worst = worst.max((a.c[0] - e.c[0]).abs());
        }
        let full = m.kinematics(&q);
        let mut parts = c.forces_kinematics(m, |x| *x);
        let f_full = b.input_matrix_at(&full);
        let f_parts = b.input_matrix_at(&parts);
        for (a, e) in f_parts.iter().zip(f_full.iter()) {
            for k in 0..N {
                worst = worst.max((a.c[k] - e.c[k]).abs());
            }
        }
        let qd: Vec<Jet<N>> = (0..m.nv()).map(|_| jet(2.0)).collect();
        let qdd: Vec<Jet<N>> = (0..m.nv()).map(|_| jet(5.0)).collect();
        let mut full = full;
        let tau_full = m.inverse_dynamics(&mut full, &qd, &qdd, &b.gravity);
        let tau_parts = m.inverse_dynamics(&mut parts, &qd, &qdd, &b.gravity);
        let scale = tau_full.iter().fold(1.0f64, |a, x| a.max(x.c[0].abs()));
        for (a, e) in tau_parts.iter().zip(tau_full.iter()) {
            for k in 0..N {
                worst = worst.max((a.c[k] - e.c[k]).abs() / scale);
            }
        }
    }
    worst
}

#[test]
fn the_one_pass_kinematics_gives_the_forces_of_a_full_pass() {
    let mut next = sequence();
    for point in [ReferencePoint::Com, ReferencePoint::LinkOrigin] {
        for link in ["base_link", "arm_link"] {
            let e1 = check::<1>(point, link, &mut next);
            let e3 = check::<3>(point, link, &mut next);
            println!("{point:?} {link}: q, F and τ within {e1:.1e} (f64), {e3:.1e} (Jet<3>)");
            assert!(e1 <= 1e-12 && e3 <= 1e-11, "{point:?} {link}: {e1:e}, {e3:e}");
        }
    }
}
