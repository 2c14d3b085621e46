//! Mass matrix (CRBA) and inverse dynamics (RNEA) equal Pinocchio's to 1e-10 relative (shipped URDFs and random trees). Needs a
//! Python with `pin` (GEOFLAT_PYTHON, set by .ci/test); without one the test fails unless
//! GEOFLAT_SKIP_PINOCCHIO=1 says to skip it.
use std::process::Command;

#[test]
fn mass_matrix_matches_pinocchio() {
    let Ok(py) = std::env::var("GEOFLAT_PYTHON") else {
        if std::env::var("GEOFLAT_SKIP_PINOCCHIO").as_deref() == Ok("1") {
            eprintln!("skipped: GEOFLAT_SKIP_PINOCCHIO=1");
            return;
        }
        panic!("GEOFLAT_PYTHON (a Python with `pin`) is not set: run `bash .ci/setup` and the README's test command");
    };
    let work = std::env::temp_dir().join(format!("geoflat-pin-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let out = Command::new(py).args(["tests/pinocchio_check.py", env!("CARGO_BIN_EXE_geoflat"), work.to_str().unwrap()]).output().expect("python");
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}
