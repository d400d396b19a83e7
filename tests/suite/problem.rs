//! The named problems (`simd_sph::problem`): their names read back, and
//! their set-ups honour the options. An integration test, not a unit test:
//! a set-up may relax a glass, which instantiates the whole simulation, and
//! here that code is compiled once with the rest of the suite.

use simd_sph::problem::{setup, Problem, ProblemOptions};

#[test]
fn names_read_back_and_2d_problems_refuse_3d() {
    for p in Problem::ALL {
        assert_eq!(p.name().parse::<Problem>().unwrap(), p);
    }
    assert!("sedov2".parse::<Problem>().is_err());
    let e = setup::<f64, 3>(Problem::Kh, &ProblemOptions::default()).unwrap_err();
    assert!(e.to_string().contains("two-dimensional"), "{e}");
    let o = ProblemOptions {
        n: Some(16),
        gamma: Some(1.4),
        ..Default::default()
    };
    let s = setup::<f64, 2>(Problem::Gresho, &o).unwrap();
    assert_eq!(s.gamma, 1.4);
    assert_eq!(
        s.particles.len(),
        setup::<f64, 2>(
            Problem::Gresho,
            &ProblemOptions {
                n: Some(16),
                ..Default::default()
            }
        )
        .unwrap()
        .particles
        .len()
    );
}
