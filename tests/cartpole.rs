//! Cart-pole: no geometric flat output; Δ = TQ away from φ = 0, π so min C = ∫√G exactly.
mod common;
use common::*;

#[test]
fn no_flat_output_and_c_over_length_is_one() {
    for (mc, mp, jp, l) in [(1.0, 0.1, 0.1 / 12.0, 0.5), (0.2, 1.0, 0.05, 1.0)] {
        let (map, _) = solve(&cartpole_urdf(mc, mp, jp, l), CARTPOLE_PROBLEM);
        let v = &map.section.verdict;
        assert_eq!(v.verdict, geoflat::section::VerdictKind::None, "{v:?}");
        assert!((v.constraint_residual - 1.0).abs() <= 1e-3, "C/L = {}", v.constraint_residual);
        assert!(!v.rank_changes.is_empty(), "rank Δ drops at φ = 0, π and must be reported");
        assert!(v.reason.contains("full rank"), "{}", v.reason);
    }
}
