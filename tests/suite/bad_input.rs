//! Bad input: every refusal is an `Err` with the variant that names the
//! particle (id and index), the field or parameter and the value, and its
//! Display text says so. The library never panics on user input: every
//! call here runs under `catch_unwind`, and a panic fails the test with
//! the call that caused it.

use crate::common;

use simd_sph::grid::CellGrid;
use simd_sph::ic::{self, State};
use simd_sph::interpolate::{self, GridSpec};
use simd_sph::{Config, DensityMethod, Domain, Eos, Error, Particles, Result, Simulation};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs `f`, failing the test with a clear message if the library panics.
fn no_panic<R>(what: &str, f: impl FnOnce() -> R) -> R {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(e) => {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("the library panicked on user input ({what}): {msg}");
        }
    }
}

/// The error of a call that must fail (and must not panic).
fn error_of<T>(what: &str, f: impl FnOnce() -> Result<T>) -> Error {
    match no_panic(what, f) {
        Ok(_) => panic!("{what}: accepted, but it must be refused"),
        Err(e) => e,
    }
}

/// Display text of `e` contains every piece of `parts`.
fn mentions(what: &str, e: &Error, parts: &[&str]) {
    let text = e.to_string();
    for p in parts {
        assert!(
            text.contains(p),
            "{what}: message {text:?} does not mention {p:?}"
        );
    }
}

/// 100 particles on a periodic unit square, ids 1000.., h to be estimated.
fn good() -> (Particles<f64, 2>, Domain<f64, 2>) {
    let s = ic::uniform::<f64, 2>(10, 1.0, 1.0, 0.1, 7).unwrap();
    let mut p = s.particles;
    p.id = (1000..1000 + p.len() as u64).collect();
    (p, s.domain)
}

fn new_sim(p: Particles<f64, 2>, d: Domain<f64, 2>) -> Result<Simulation<f64, 2>> {
    Simulation::new(p, d, Config::new(2, 5.0 / 3.0))
}

#[test]
fn the_good_set_up_runs() {
    let (p, d) = good();
    let mut sim = no_panic("good set-up", || new_sim(p, d)).unwrap();
    no_panic("a step", || sim.step()).unwrap();
}

#[test]
fn non_finite_and_non_positive_particle_values() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    // (field, value, text of the value in the message)
    let cases: [(&str, f64, &str); 19] = [
        ("x", nan, "NaN"),
        ("y", inf, "inf"),
        ("x", -inf, "-inf"),
        ("vx", nan, "NaN"),
        ("vy", -inf, "-inf"),
        ("mass", nan, "NaN"),
        ("mass", inf, "inf"),
        ("mass", 0.0, "0"),
        ("mass", -1.0, "-1"),
        ("u", nan, "NaN"),
        ("u", inf, "inf"),
        ("u", 0.0, "0"),
        ("u", -2.5, "-2.5"),
        ("h", nan, "NaN"),
        ("h", inf, "inf"),
        ("h", 0.0, "0"),
        ("h", -0.1, "-0.1"),
        ("h", -inf, "-inf"),
        ("vx", inf, "inf"),
    ];
    let index = 37;
    for (field, value, text) in cases {
        let (mut p, d) = good();
        let id = p.id[index];
        if field == "h" {
            // Every other particle gets a valid h, so h is required.
            p.h.iter_mut().for_each(|h| *h = 0.25);
        }
        let slot = match field {
            "x" => &mut p.pos[0],
            "y" => &mut p.pos[1],
            "vx" => &mut p.vel[0],
            "vy" => &mut p.vel[1],
            "mass" => &mut p.mass,
            "u" => &mut p.u,
            _ => &mut p.h,
        };
        slot[index] = value;
        let what = format!("{field} = {value}");
        let e = error_of(&what, || new_sim(p, d));
        match &e {
            Error::InvalidValue {
                id: eid,
                index: ei,
                field: ef,
                value: ev,
                ..
            } => {
                assert_eq!((*eid, *ei, *ef), (id, index, field), "{what}: {e:?}");
                assert!(
                    ev.to_bits() == value.to_bits() || (ev.is_nan() && value.is_nan()),
                    "{what}: reported value {ev}"
                );
            }
            other => panic!("{what}: expected InvalidValue, got {other:?}"),
        }
        mentions(
            &what,
            &e,
            &[&format!("id {id}"), &format!("`{field}`"), text],
        );
    }
    common::figure(
        "bad_input",
        "particle values",
        "19 cases refused with id, field and value",
    );
}

#[test]
fn particle_outside_periodic_box() {
    // (axis, value): the box is [0, 1) on both axes, hi itself is outside.
    for (axis, value) in [(0, 1.0), (0, -0.01), (1, 1.5), (1, -1e-300), (0, 7.0)] {
        let (mut p, d) = good();
        let index = 11;
        let id = p.id[index];
        p.pos[axis][index] = value;
        let what = format!("axis {axis} = {value}");
        let e = error_of(&what, || new_sim(p, d));
        match &e {
            Error::OutsideBox {
                id: eid,
                index: ei,
                axis: ea,
                value: ev,
                lo,
                hi,
            } => {
                assert_eq!((*eid, *ei, *ea), (id, index, axis), "{what}");
                assert_eq!((*ev, *lo, *hi), (value, 0.0, 1.0), "{what}");
            }
            other => panic!("{what}: expected OutsideBox, got {other:?}"),
        }
        let coord = ["x", "y"][axis];
        mentions(
            &what,
            &e,
            &[&format!("id {id}"), &format!("{coord} = {value}"), "[0, 1)"],
        );
    }
    // The same coordinates are fine on an open axis.
    let (mut p, _) = good();
    p.pos[0][11] = 1.0;
    let open = Domain::new([0.0; 2], [1.0; 2], [false, true]).unwrap();
    no_panic("x = 1 on an open axis", || new_sim(p, open)).unwrap();
}

#[test]
fn empty_particle_set() {
    let e = error_of("from_arrays with no particles", || {
        Particles::<f64, 2>::from_arrays([vec![], vec![]], [vec![], vec![]], vec![], vec![], vec![])
    });
    assert_eq!(e, Error::Empty);
    mentions("empty", &e, &["empty"]);
    let e = error_of("Simulation of zero particles", || {
        new_sim(
            Particles::zeros(0),
            Domain::periodic([0.0; 2], [1.0; 2]).unwrap(),
        )
    });
    assert_eq!(e, Error::Empty);
    let e = error_of("Simulation of zero particles, open box", || {
        Simulation::<f64, 3>::new(Particles::zeros(0), Domain::open(), Config::new(3, 1.4))
    });
    assert_eq!(e, Error::Empty);
}

#[test]
fn inconsistent_array_lengths() {
    let n = 6;
    let good = || {
        (
            [vec![0.1; n], vec![0.2; n]],
            [vec![0.0; n], vec![0.0; n]],
            vec![1.0; n],
            vec![1.0; n],
            vec![0.3; n],
        )
    };
    for (field, len) in [("x", 5), ("y", 7), ("vx", 0), ("vy", 9), ("u", 5), ("h", 4)] {
        let (mut pos, mut vel, mass, mut u, mut h) = good();
        let arr = match field {
            "x" => &mut pos[0],
            "y" => &mut pos[1],
            "vx" => &mut vel[0],
            "vy" => &mut vel[1],
            "u" => &mut u,
            _ => &mut h,
        };
        arr.resize(len, 0.5);
        let what = format!("from_arrays with {field} of length {len}");
        let e = error_of(&what, || {
            Particles::<f64, 2>::from_arrays(pos, vel, mass, u, h)
        });
        assert_eq!(
            e,
            Error::LengthMismatch {
                field,
                expected: n,
                found: len
            },
            "{what}"
        );
        mentions(
            &what,
            &e,
            &[
                &format!("`{field}`"),
                &format!("{len} values"),
                &format!("{n} particles"),
            ],
        );
    }
    // An empty h means "estimate it": accepted.
    let (pos, vel, mass, u, _) = good();
    no_panic("from_arrays without h", || {
        Particles::<f64, 2>::from_arrays(pos, vel, mass, u, vec![])
    })
    .unwrap();
}

/// The fields are public, so a caller can also make them inconsistent by
/// hand; the simulation must refuse that, not index out of bounds.
#[test]
fn inconsistent_public_fields() {
    type Edit = fn(&mut Particles<f64, 2>);
    let edits: [(&str, Edit); 6] = [
        ("one more mass", |p| p.mass.push(0.01)),
        ("one x fewer", |p| {
            p.pos[0].pop();
        }),
        ("short velocity", |p| p.vel[1].truncate(3)),
        ("short u", |p| p.u.truncate(50)),
        ("short h", |p| p.h = vec![0.3; 5]),
        ("short id", |p| {
            p.id.pop();
        }),
    ];
    for (what, edit) in edits {
        let (mut p, d) = good();
        edit(&mut p);
        let e = error_of(what, || new_sim(p, d));
        assert!(
            matches!(e, Error::LengthMismatch { .. }),
            "{what}: expected LengthMismatch, got {e:?}"
        );
    }
    // The same through interpolation, which checks its particles too.
    let (p, d) = good();
    let sim = new_sim(p, d).unwrap();
    let mut q = sim.particles.clone();
    q.rho.pop();
    let field = vec![1.0; q.len()];
    let e = error_of("interpolate with a short rho", || {
        interpolate::at_particles(&q, &sim.domain, &field)
    });
    assert!(matches!(e, Error::LengthMismatch { .. }), "{e:?}");
}

#[test]
fn bad_config_values() {
    let nan = f64::NAN;
    type Edit = fn(&mut Config);
    // (name in the error, value text, edit)
    let cases: [(&str, &str, Edit); 22] = [
        ("gamma", "1", |c| c.eos = Eos::IdealGas { gamma: 1.0 }),
        ("gamma", "0.5", |c| c.eos = Eos::IdealGas { gamma: 0.5 }),
        ("gamma", "NaN", |c| {
            c.eos = Eos::IdealGas { gamma: f64::NAN }
        }),
        ("gamma", "inf", |c| {
            c.eos = Eos::IdealGas {
                gamma: f64::INFINITY,
            }
        }),
        ("sound_speed", "0", |c| {
            c.eos = Eos::Isothermal { sound_speed: 0.0 }
        }),
        ("sound_speed", "NaN", |c| {
            c.eos = Eos::Isothermal {
                sound_speed: f64::NAN,
            }
        }),
        ("cfl", "0", |c| c.cfl = 0.0),
        ("cfl", "-0.1", |c| c.cfl = -0.1),
        ("cfl", "1.5", |c| c.cfl = 1.5),
        ("cfl", "NaN", |c| c.cfl = f64::NAN),
        ("neighbours", "1", |c| c.neighbours = 1.0),
        ("neighbours", "-3", |c| c.neighbours = -3.0),
        ("neighbours", "NaN", |c| c.neighbours = f64::NAN),
        ("alpha", "-0.5", |c| c.alpha = -0.5),
        ("alpha", "NaN", |c| c.alpha = f64::NAN),
        ("beta", "-1", |c| c.beta = -1.0),
        ("dt", "0", |c| c.fixed_dt = Some(0.0)),
        ("dt", "-0.001", |c| c.fixed_dt = Some(-0.001)),
        ("dt", "NaN", |c| c.fixed_dt = Some(f64::NAN)),
        ("dt", "inf", |c| c.fixed_dt = Some(f64::INFINITY)),
        ("h_tolerance", "0", |c| c.h_tolerance = 0.0),
        ("max_h_iterations", "0", |c| c.max_h_iterations = 0),
    ];
    assert!(nan.is_nan());
    for (name, value, edit) in cases {
        let mut cfg = Config::new(2, 5.0 / 3.0);
        edit(&mut cfg);
        let what = format!("config {name} = {value}");
        let e = error_of(&what, || cfg.validate());
        match &e {
            Error::InvalidConfig {
                name: en,
                value: ev,
                ..
            } => {
                assert_eq!((*en, ev.as_str()), (name, value), "{what}: {e:?}");
            }
            other => panic!("{what}: expected InvalidConfig, got {other:?}"),
        }
        mentions(&what, &e, &[&format!("`{name}`"), value]);
        // And through the simulation, which must check before anything else.
        let (p, d) = good();
        let e2 = error_of(&what, || Simulation::new(p, d, cfg));
        assert_eq!(e2, e, "{what}: Simulation::new reports a different error");
    }
    // The defaults are valid in every dimension.
    for dim in 1..=3 {
        Config::new(dim, 1.4).validate().unwrap();
    }
}

#[test]
fn support_too_large_for_periodic_box() {
    // h given larger than half the box.
    let (mut p, d) = good();
    p.h.iter_mut().for_each(|h| *h = 0.3);
    p.h[42] = 0.6;
    let id = p.id[42];
    let e = error_of("h = 0.6 in a unit periodic box", || new_sim(p, d));
    match &e {
        Error::SupportTooLarge {
            id: eid, h, limit, ..
        } => {
            assert_eq!((*eid, *h, *limit), (id, 0.6, 0.5), "{e:?}");
        }
        other => panic!("expected SupportTooLarge, got {other:?}"),
    }
    mentions("h = 0.6", &e, &[&format!("id {id}"), "h = 0.6", "0.5"]);
    // Too few particles for the neighbour target: h must grow past half
    // the box (16 particles, 18 neighbours wanted).
    let s = ic::uniform::<f64, 2>(4, 1.0, 1.0, 0.0, 0).unwrap();
    let e = error_of("16 particles in a periodic box", || {
        new_sim(s.particles, s.domain)
    });
    assert!(
        matches!(e, Error::SupportTooLarge { limit, .. } if limit == 0.5),
        "{e:?}"
    );
    // A neighbour target no box can hold.
    let (p, d) = good();
    let mut cfg = Config::new(2, 5.0 / 3.0);
    cfg.neighbours = 1e6;
    let e = error_of("a million neighbours", || Simulation::new(p, d, cfg));
    assert!(matches!(e, Error::SupportTooLarge { .. }), "{e:?}");
    mentions(
        "a million neighbours",
        &e,
        &["support radius", "exceeds half the periodic box"],
    );
    // A narrow periodic strip limits h by its short side.
    let l = State {
        rho: 1.0,
        v: 0.0,
        p: 1.0,
    };
    let s = ic::shock_tube::<f64, 2>(6, l, l, 1.4).unwrap();
    let e = error_of("a strip too narrow for the support", || {
        Simulation::new(s.particles, s.domain, Config::new(2, 1.4))
    });
    match e {
        Error::SupportTooLarge { limit, .. } => assert!(limit < 0.1, "limit {limit}"),
        other => panic!("expected SupportTooLarge, got {other:?}"),
    }
    // The grid refuses such a support directly too.
    let (p, d) = good();
    let mut grid = CellGrid::<f64, 2>::new(1);
    let e = error_of("grid for support 0.7", || grid.plan(&d, &p.pos, 0.7));
    assert!(
        matches!(
            e,
            Error::InvalidConfig {
                name: "support radius",
                ..
            }
        ),
        "{e:?}"
    );
    let e = error_of("grid for support NaN", || grid.plan(&d, &p.pos, f64::NAN));
    assert!(
        matches!(
            e,
            Error::InvalidConfig {
                name: "support radius",
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn degenerate_initial_conditions() {
    const LEFT: State = State {
        rho: 1.0,
        v: 0.0,
        p: 1.0,
    };
    const RIGHT: State = State {
        rho: 0.125,
        v: 0.0,
        p: 0.1,
    };
    type Check = fn() -> Result<usize>;
    // (what, expected parameter name, call)
    let cases: [(&str, &str, Check); 26] = [
        ("uniform n = 0", "n", || {
            ic::uniform::<f64, 2>(0, 1.0, 1.0, 0.0, 0).map(|s| s.particles.len())
        }),
        ("uniform rho = 0", "rho", || {
            ic::uniform::<f64, 2>(8, 0.0, 1.0, 0.0, 0).map(|s| s.particles.len())
        }),
        ("uniform rho = NaN", "rho", || {
            ic::uniform::<f64, 3>(4, f64::NAN, 1.0, 0.0, 0).map(|s| s.particles.len())
        }),
        ("uniform u = -1", "u", || {
            ic::uniform::<f64, 1>(8, 1.0, -1.0, 0.0, 0).map(|s| s.particles.len())
        }),
        ("uniform jitter = 0.5", "jitter", || {
            ic::uniform::<f64, 2>(8, 1.0, 1.0, 0.5, 0).map(|s| s.particles.len())
        }),
        ("uniform jitter = -0.1", "jitter", || {
            ic::uniform::<f64, 2>(8, 1.0, 1.0, -0.1, 0).map(|s| s.particles.len())
        }),
        ("lattice box lo = hi", "box", || {
            ic::lattice_points::<2>(ic::Lattice::Square, 4, [0.0; 2], [1.0, 0.0], 0.0, 0)
                .map(|p| p[0].len())
        }),
        ("lattice box NaN", "box", || {
            ic::lattice_points::<3>(
                ic::Lattice::Hexagonal,
                4,
                [0.0; 3],
                [1.0, 1.0, f64::NAN],
                0.0,
                0,
            )
            .map(|p| p[0].len())
        }),
        ("shock tube n = 0", "n", || {
            ic::shock_tube::<f64, 1>(0, LEFT, RIGHT, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube n = 3", "n", || {
            ic::shock_tube::<f64, 1>(3, LEFT, RIGHT, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube gamma = 1", "gamma", || {
            ic::shock_tube::<f64, 1>(100, LEFT, RIGHT, 1.0).map(|s| s.particles.len())
        }),
        ("shock tube left rho < 0", "left", || {
            let l = State {
                rho: -1.0,
                v: 0.0,
                p: 1.0,
            };
            ic::shock_tube::<f64, 1>(100, l, RIGHT, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube right P = 0", "right", || {
            let r = State {
                rho: 0.125,
                v: 0.0,
                p: 0.0,
            };
            ic::shock_tube::<f64, 1>(100, LEFT, r, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube right v = NaN", "right", || {
            let r = State {
                rho: 0.125,
                v: f64::NAN,
                p: 0.1,
            };
            ic::shock_tube::<f64, 2>(100, LEFT, r, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube density ratio 1e-3 at n = 100", "n", || {
            let r = State {
                rho: 1e-3,
                v: 0.0,
                p: 0.1,
            };
            ic::shock_tube::<f64, 1>(100, LEFT, r, 1.4).map(|s| s.particles.len())
        }),
        ("shock tube density ratio 1e30", "n", || {
            let r = State {
                rho: 1e30,
                v: 0.0,
                p: 0.1,
            };
            ic::shock_tube::<f64, 1>(100, LEFT, r, 1.4).map(|s| s.particles.len())
        }),
        ("sedov n = 0", "n", || {
            ic::sedov::<f64, 2>(0, 1.0, 1.0, 1.4).map(|s| s.particles.len())
        }),
        ("sedov energy = 0", "energy", || {
            ic::sedov::<f64, 2>(16, 0.0, 1.0, 1.4).map(|s| s.particles.len())
        }),
        ("sedov rho = -1", "rho", || {
            ic::sedov::<f64, 3>(8, 1.0, -1.0, 1.4).map(|s| s.particles.len())
        }),
        ("sedov gamma = 0.5", "gamma", || {
            ic::sedov::<f64, 2>(16, 1.0, 1.0, 0.5).map(|s| s.particles.len())
        }),
        ("sedov gamma = NaN", "gamma", || {
            ic::sedov::<f64, 1>(16, 1.0, 1.0, f64::NAN).map(|s| s.particles.len())
        }),
        ("kelvin-helmholtz n = 3", "n", || {
            ic::kelvin_helmholtz::<f64>(3).map(|s| s.particles.len())
        }),
        ("kelvin-helmholtz n = 0", "n", || {
            ic::kelvin_helmholtz::<f64>(0).map(|s| s.particles.len())
        }),
        ("gresho n = 0", "n", || {
            ic::gresho::<f64>(0).map(|s| s.particles.len())
        }),
        ("noh n = 0", "n", || {
            ic::noh::<f64, 2>(0).map(|s| s.particles.len())
        }),
        ("noh 3D n = 0", "n", || {
            ic::noh::<f64, 3>(0).map(|s| s.particles.len())
        }),
    ];
    for (what, name, call) in cases {
        let e = error_of(what, call);
        match &e {
            Error::InvalidConfig { name: en, .. } => assert_eq!(*en, name, "{what}: {e:?}"),
            other => panic!("{what}: expected InvalidConfig, got {other:?}"),
        }
        mentions(what, &e, &[&format!("`{name}`")]);
    }
    // Set-ups that build but cannot run: one particle in a periodic box
    // (its support would exceed the box), one particle in an open box (no
    // volume to estimate h from).
    let s = ic::sedov::<f64, 2>(1, 1.0, 1.0, 1.4).unwrap();
    let e = error_of("sedov with one particle", || {
        Simulation::new(s.particles, s.domain, Config::new(2, 1.4))
    });
    assert!(matches!(e, Error::SupportTooLarge { .. }), "{e:?}");
    let s = ic::noh::<f64, 2>(1).unwrap();
    let e = error_of("noh with one particle", || {
        Simulation::new(s.particles, s.domain, Config::new(2, 1.4))
    });
    assert!(matches!(e, Error::InvalidConfig { name: "h", .. }), "{e:?}");
    mentions("noh with one particle", &e, &["`h`", "give h explicitly"]);
    common::figure(
        "bad_input",
        "initial conditions",
        "26 degenerate set-ups refused, 2 unrunnable ones too",
    );
}

#[test]
fn bad_boxes() {
    for (lo, hi) in [
        (1.0, 1.0),
        (2.0, 1.0),
        (0.0, f64::NAN),
        (f64::NEG_INFINITY, 1.0),
    ] {
        let what = format!("periodic box [{lo}, {hi})");
        let e = error_of(&what, || Domain::<f64, 2>::periodic([0.0, lo], [1.0, hi]));
        assert!(
            matches!(e, Error::InvalidConfig { name: "box", .. }),
            "{what}: {e:?}"
        );
        mentions(&what, &e, &["`box`", "axis 1"]);
    }
    // An open axis does not look at its edges.
    Domain::<f64, 2>::new([0.0, f64::NAN], [1.0, f64::NAN], [true, false]).unwrap();
}

/// Particles with nothing to find: all in one point, or alone in an open
/// box. The h iteration cannot converge; it must say so.
#[test]
fn isolated_or_coincident_particles() {
    let n = 10;
    let p = Particles::<f64, 2>::from_arrays(
        [vec![0.5; n], vec![0.5; n]],
        [vec![0.0; n], vec![0.0; n]],
        vec![1.0; n],
        vec![1.0; n],
        vec![0.1; n],
    )
    .unwrap();
    let e = error_of("10 particles in one point, open box", || {
        Simulation::new(p.clone(), Domain::open(), Config::new(2, 1.4))
    });
    assert!(matches!(e, Error::NotConverged { .. }), "{e:?}");
    mentions("coincident", &e, &["did not converge"]);
    let mut q = p.clone();
    q.h = Vec::new();
    q.h.resize(n, 0.0);
    let e = error_of("10 particles in one point, h to estimate", || {
        Simulation::new(q, Domain::open(), Config::new(2, 1.4))
    });
    assert!(matches!(e, Error::InvalidConfig { name: "h", .. }), "{e:?}");
    let one =
        Particles::<f64, 1>::from_arrays([vec![0.5]], [vec![0.0]], vec![1.0], vec![1.0], vec![0.1])
            .unwrap();
    let e = error_of("a single particle in an open box", || {
        Simulation::new(one, Domain::open(), Config::new(1, 1.4))
    });
    assert!(matches!(e, Error::NotConverged { id: 0, .. }), "{e:?}");
    mentions("single", &e, &["id 0", "did not converge"]);
}

#[test]
fn bad_time_steps() {
    let s = ic::uniform::<f64, 1>(20, 1.0, 1.0, 0.0, 0).unwrap();
    let mut sim = Simulation::new(s.particles, s.domain, Config::new(1, 1.4)).unwrap();
    sim.next_dt = 0.01;
    let e = error_of("step_to a time in the past", || sim.step_to(-1.0));
    assert!(
        matches!(e, Error::InvalidConfig { name: "dt", .. }),
        "{e:?}"
    );
    sim.next_dt = f64::NAN;
    let e = error_of("step with dt = NaN", || sim.step());
    assert!(
        matches!(e, Error::InvalidConfig { name: "dt", .. }),
        "{e:?}"
    );
    // A static cold gas gives no Courant step: the caller must give one.
    // (Isothermal gas at rest has a sound speed, so it is fine.)
    let mut cfg = Config::new(1, 1.4);
    cfg.eos = Eos::Isothermal { sound_speed: 1.0 };
    let s = ic::uniform::<f64, 1>(20, 1.0, 1.0, 0.0, 0).unwrap();
    no_panic("isothermal gas at rest", || {
        Simulation::new(s.particles, s.domain, cfg)
    })
    .unwrap();
    // A fixed step far too large for a shock tube: u goes negative in the
    // kick, which is refused with the particle named.
    let l = State {
        rho: 1.0,
        v: 0.0,
        p: 1.0,
    };
    let r = State {
        rho: 0.125,
        v: 0.0,
        p: 0.1,
    };
    let s = ic::shock_tube::<f64, 1>(100, l, r, 1.4).unwrap();
    let mut cfg = Config::new(1, 1.4);
    cfg.fixed_dt = Some(0.05);
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    let mut err = None;
    for _ in 0..50 {
        if let Err(e) = no_panic("shock tube with a huge fixed dt", || sim.step()) {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("50 steps of dt = 0.05 on a 100-particle Sod tube were accepted");
    assert!(matches!(e, Error::InvalidValue { field: "u", .. }), "{e:?}");
    mentions("huge fixed dt", &e, &["`u`", "positive after the kick"]);
    // The continuity option refuses a density that the flow made negative.
    let mut cfg = Config::seed(1, 1.4);
    cfg.density = DensityMethod::Continuity;
    cfg.fixed_dt = Some(0.05);
    let s = ic::shock_tube::<f64, 1>(100, l, r, 1.4).unwrap();
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    let mut err = None;
    for _ in 0..50 {
        if let Err(e) = no_panic("continuity tube with a huge fixed dt", || sim.step()) {
            err = Some(e);
            break;
        }
    }
    assert!(
        err.is_some(),
        "50 steps of dt = 0.05 with continuity density were accepted"
    );
}

#[test]
fn bad_interpolation_requests() {
    let (p, d) = good();
    let sim = new_sim(p, d).unwrap();
    let p = &sim.particles;
    let e = error_of("interpolate a field of the wrong length", || {
        sim.interpolate(&[1.0, 2.0])
    });
    assert_eq!(
        e,
        Error::LengthMismatch {
            field: "interpolated field",
            expected: p.len(),
            found: 2
        }
    );
    // Before any density pass rho is zero: the interpolation says so.
    let (mut q, d) = good();
    q.h.iter_mut().for_each(|h| *h = 0.25);
    let field = vec![1.0; q.len()];
    let e = error_of("interpolate without density", || {
        interpolate::at_particles(&q, &d, &field)
    });
    assert!(
        matches!(e, Error::InvalidValue { field: "rho", .. }),
        "{e:?}"
    );
    let e = error_of("to_grid without density", || {
        interpolate::to_grid(
            &q,
            &d,
            &field,
            &GridSpec {
                lo: [0.0; 2],
                hi: [1.0; 2],
                dims: [4; 2],
            },
        )
    });
    assert!(
        matches!(e, Error::InvalidValue { field: "rho", .. }),
        "{e:?}"
    );
    let field = vec![1.0; p.len()];
    let grids = [
        (
            "no cells",
            GridSpec {
                lo: [0.0; 2],
                hi: [1.0; 2],
                dims: [0, 4],
            },
        ),
        (
            "lo > hi",
            GridSpec {
                lo: [0.0; 2],
                hi: [1.0, -1.0],
                dims: [4; 2],
            },
        ),
        (
            "NaN edge",
            GridSpec {
                lo: [f64::NAN, 0.0],
                hi: [1.0; 2],
                dims: [4; 2],
            },
        ),
        (
            "cell count overflows",
            GridSpec {
                lo: [0.0; 2],
                hi: [1.0; 2],
                dims: [1 << 33, 1 << 33],
            },
        ),
    ];
    for (what, g) in grids {
        let e = error_of(what, || interpolate::to_grid(p, &sim.domain, &field, &g));
        assert!(
            matches!(e, Error::InvalidConfig { name: "grid", .. }),
            "{what}: {e:?}"
        );
    }
    let e = error_of("to_grid with a short field", || {
        interpolate::to_grid(
            p,
            &sim.domain,
            &field[1..],
            &GridSpec {
                lo: [0.0; 2],
                hi: [1.0; 2],
                dims: [4; 2],
            },
        )
    });
    assert!(matches!(e, Error::LengthMismatch { .. }), "{e:?}");
}

/// Dimensions other than 1, 2, 3 are refused, not indexed out of bounds.
#[test]
fn unsupported_dimension() {
    let e = error_of("Particles in 4D", || {
        Particles::<f64, 4>::from_arrays(
            std::array::from_fn(|_| vec![0.0]),
            std::array::from_fn(|_| vec![0.0]),
            vec![1.0],
            vec![1.0],
            vec![],
        )
    });
    assert!(
        matches!(
            e,
            Error::InvalidConfig {
                name: "dimension",
                ..
            }
        ),
        "{e:?}"
    );
    let e = error_of("Simulation in 4D", || {
        Simulation::<f64, 4>::new(Particles::zeros(1), Domain::open(), Config::new(3, 1.4))
    });
    assert!(
        matches!(
            e,
            Error::InvalidConfig {
                name: "dimension",
                ..
            }
        ),
        "{e:?}"
    );
}

/// A lattice in an absurdly stretched box is refused before anything is
/// allocated, naming the box and the count; so is a particle count beyond
/// what the 32-bit particle indices hold.
#[test]
fn limits_are_errors_not_allocations() {
    let t = std::time::Instant::now();
    let e = simd_sph::ic::lattice_points::<3>(
        simd_sph::ic::Lattice::Square,
        1000,
        [0.0; 3],
        [1.0, 1e6, 1e6],
        0.0,
        1,
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("lattice points") && msg.contains("box"),
        "{msg}"
    );
    assert!(t.elapsed().as_secs_f64() < 1.0, "took {:?}", t.elapsed());
    let e = simd_sph::particles::check_count(u32::MAX as usize + 1).unwrap_err();
    assert!(e.to_string().contains("32-bit"), "{e}");
    simd_sph::particles::check_count(u32::MAX as usize).unwrap();
}

/// A config made for another dimension is refused (it would silently give
/// that dimension's neighbour target: 58 instead of 18 in 2D).
#[test]
fn config_of_another_dimension() {
    let (p, d) = good();
    let cfg = Config::new(3, 5.0 / 3.0);
    let e = Simulation::new(p, d, cfg)
        .err()
        .expect("a 3D config for a 2D run was accepted");
    mentions(
        "3D config for a 2D run",
        &e,
        &["Config::dim", "3", "2-dimensional"],
    );
}
