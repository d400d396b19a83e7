//! The run-time typed simulation against the typed library: the same
//! physics, the caller's order kept, input refused by name.

use simd_sph_embed::{Arrays, Boundary, ErrorKind, Precision, Sim};

/// A jittered periodic 2D box of n^2 particles at rest with a sound wave
/// in x, given in a shuffled order (the library re-sorts them).
fn wave(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let count = n * n;
    let mut order: Vec<usize> = (0..count).collect();
    // A fixed shuffle: multiplication by a unit mod count.
    order.iter_mut().for_each(|i| *i = (*i * 7919 + 13) % count);
    let mut pos = vec![0.0; 2 * count];
    let mut vel = vec![0.0; 2 * count];
    for (slot, &cell) in order.iter().enumerate() {
        let (ix, iy) = (cell % n, cell / n);
        let x = (ix as f64 + 0.5) / n as f64;
        let y = (iy as f64 + 0.5) / n as f64;
        pos[2 * slot] = x;
        pos[2 * slot + 1] = y;
        vel[2 * slot] = 1e-2 * (2.0 * std::f64::consts::PI * x).sin();
    }
    let mass = vec![1.0 / count as f64; count];
    let u = vec![1.0; count];
    (pos, vel, mass, u)
}

fn box_sim(n: usize, precision: Precision, options: &[(&str, &str)]) -> Sim {
    let (pos, vel, mass, u) = wave(n);
    let arrays = Arrays {
        pos: &pos,
        vel: &vel,
        mass: &mass,
        u: &u,
        h: None,
    };
    let boundary = Boundary::Periodic {
        lo: &[0.0, 0.0],
        hi: &[1.0, 1.0],
    };
    Sim::from_arrays(2, precision, &arrays, &boundary, options).unwrap()
}

#[test]
fn fields_come_back_in_the_callers_order() {
    let (pos, vel, mass, _) = wave(24);
    // Masses that tell particles apart.
    let mut sim = box_sim(24, Precision::F64, &[("threads", "1")]);
    let tagged: Vec<f64> = (0..mass.len())
        .map(|i| mass[i] * (1.0 + 1e-9 * i as f64))
        .collect();
    sim.write_field("mass", &tagged).unwrap();
    sim.step().unwrap();
    let dt = sim.time();
    assert_eq!(sim.field("mass").unwrap(), tagged);
    let after = sim.field("pos").unwrap();
    for i in 0..mass.len() {
        // Each particle moved by about v dt from where the caller put it.
        let dx = after[2 * i] - pos[2 * i];
        assert!(
            (dx - vel[2 * i] * dt).abs() < 1e-3 * dt + 1e-12,
            "particle {i} moved {dx}, v dt = {}",
            vel[2 * i] * dt
        );
    }
}

#[test]
fn momentum_is_conserved_to_round_off_in_f64() {
    let mut sim = box_sim(24, Precision::F64, &[]);
    sim.run_until(0.05).unwrap();
    let d = sim.diagnostics();
    assert!(d.steps > 5);
    let p = (d.momentum[0].powi(2) + d.momentum[1].powi(2)).sqrt();
    assert!(
        p < 1e-13 * d.momentum_scale,
        "{p} against {}",
        d.momentum_scale
    );
}

#[test]
fn bad_input_names_the_particle_and_the_field() {
    let (pos, vel, mut mass, u) = wave(8);
    mass[7] = -1.0;
    let arrays = Arrays {
        pos: &pos,
        vel: &vel,
        mass: &mass,
        u: &u,
        h: None,
    };
    let e = Sim::from_arrays(2, Precision::F32, &arrays, &Boundary::Open, &[])
        .err()
        .unwrap();
    assert_eq!(e.kind, ErrorKind::Input);
    assert!(e.message.contains("mass") && e.message.contains('7'), "{e}");
    let short = Arrays {
        pos: &pos[1..],
        ..arrays
    };
    let e = Sim::from_arrays(2, Precision::F32, &short, &Boundary::Open, &[])
        .err()
        .unwrap();
    assert_eq!(e.kind, ErrorKind::Argument);
    assert!(e.message.contains("pos"), "{e}");
    let e = Sim::problem("sedov", 2, Precision::F32, &[("cfl", "3")])
        .err()
        .unwrap();
    assert_eq!(e.kind, ErrorKind::Input);
    assert!(e.message.contains("cfl"), "{e}");
    let e = Sim::problem("sedov", 2, Precision::F32, &[("warp", "9")])
        .err()
        .unwrap();
    assert_eq!(e.kind, ErrorKind::Argument);
    // A bad write changes nothing.
    let mut sim = box_sim(8, Precision::F64, &[]);
    let before = sim.field("u").unwrap();
    let mut bad = before.clone();
    bad[5] = f64::NAN;
    let e = sim.write_field("u", &bad).unwrap_err();
    assert!(e.message.contains('5') && e.message.contains('u'), "{e}");
    assert_eq!(sim.field("u").unwrap(), before);
}

#[test]
fn an_option_set_before_the_first_step_is_the_one_the_step_uses() {
    let mut a = box_sim(16, Precision::F64, &[("gamma", "1.4"), ("cfl", "0.2")]);
    let mut b = box_sim(16, Precision::F64, &[]);
    b.set_option("gamma", "1.4").unwrap();
    b.set_option("cfl", "0.2").unwrap();
    assert_eq!(b.option("gamma").unwrap(), "1.4");
    for _ in 0..3 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(a.field("vel").unwrap(), b.field("vel").unwrap());
    // Between steps it takes effect from the next step: threads change nothing.
    let mut c = box_sim(16, Precision::F64, &[]);
    let mut d = box_sim(16, Precision::F64, &[]);
    c.step().unwrap();
    d.step().unwrap();
    d.set_option("threads", "2").unwrap();
    c.step().unwrap();
    d.step().unwrap();
    assert_eq!(c.field("u").unwrap(), d.field("u").unwrap());
}

#[test]
fn an_external_acceleration_accelerates_the_centre_of_mass() {
    let mut sim = box_sim(16, Precision::F64, &[("dt", "0.001")]);
    let n = sim.len();
    let g: Vec<f64> = (0..n).flat_map(|_| [0.0, -2.0]).collect();
    sim.write_field("ext_acc", &g).unwrap();
    assert_eq!(sim.field("ext_acc").unwrap(), g);
    sim.run_until(0.01).unwrap();
    let d = sim.diagnostics();
    // The SPH forces cancel in pairs: the box falls as one body.
    assert!(
        (d.momentum[1] / d.mass + 2.0 * 0.01).abs() < 1e-12,
        "{:?}",
        d.momentum
    );
    assert!(d.momentum[0].abs() < 1e-13 * d.momentum_scale);
}

#[test]
fn sedov_through_the_facade_matches_the_typed_library() {
    let mut sim =
        Sim::problem("sedov", 2, Precision::F64, &[("n", "32"), ("threads", "1")]).unwrap();
    assert_eq!(sim.option("timestep").unwrap(), "bins");
    sim.run_until(0.01).unwrap();
    let s = simd_sph::problem::setup::<f64, 2>(
        simd_sph::problem::Problem::Sedov,
        &simd_sph::problem::ProblemOptions {
            n: Some(32),
            ..Default::default()
        },
    )
    .unwrap();
    let mut config = simd_sph::Config::new(2, s.gamma);
    config.timestep = simd_sph::TimeStepping::Bins;
    config.threads = 1;
    let mut typed = simd_sph::Simulation::new(s.particles, s.domain, config).unwrap();
    typed.run_until(0.01, |_, _| true).unwrap();
    let rho = sim.field("rho").unwrap();
    for i in 0..typed.particles.len() {
        assert_eq!(rho[typed.particles.id[i] as usize], typed.particles.rho[i]);
    }
}

#[test]
fn interpolation_at_points_gives_the_density_of_a_uniform_box() {
    for precision in [Precision::F32, Precision::F64] {
        let sim = box_sim(32, precision, &[]);
        let points = [0.5, 0.5, 0.01, 0.99, -0.25, 1.7];
        let rho = sim.interpolate("rho", &points).unwrap();
        // sum_b m_b W(x - r_b, h_b): the density of the box, 1, at any point
        // (periodic images included; -0.25, 1.7 wraps to 0.75, 0.7).
        for r in &rho {
            assert!((r - 1.0).abs() < 0.01, "{precision}: {rho:?}");
        }
        let e = sim.interpolate("vel", &points).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Argument);
    }
}

#[test]
fn checkpoints_continue_bitwise() {
    let dir = std::env::temp_dir().join(format!("simd-sph-embed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.bin");
    let mut a = Sim::problem("sedov", 2, Precision::F32, &[("n", "24")]).unwrap();
    for _ in 0..5 {
        a.step().unwrap();
    }
    a.save_checkpoint(&path).unwrap();
    let mut b = Sim::load_checkpoint(&path).unwrap();
    assert_eq!((b.dim(), b.precision(), b.steps()), (2, Precision::F32, 5));
    for _ in 0..5 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(a.field("pos").unwrap(), b.field("pos").unwrap());
    assert_eq!(a.field("u").unwrap(), b.field("u").unwrap());
    let e = Sim::load_checkpoint(&dir.join("missing.bin"))
        .err()
        .unwrap();
    assert_eq!(e.kind, ErrorKind::Io);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn snapshots_are_written_in_every_format_this_build_has() {
    let dir = std::env::temp_dir().join(format!("simd-sph-embed-snap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut sim = Sim::problem("sedov", 2, Precision::F32, &[("n", "16")]).unwrap();
    sim.step().unwrap();
    let csv = dir.join("s.csv");
    sim.write_snapshot(&csv, "").unwrap();
    let back = simd_sph_formats::csv::read_snapshot(&csv).unwrap();
    assert_eq!(back.len(), sim.len());
    assert_eq!(back.time, sim.time());
    // By id, the snapshot holds the caller's particles.
    let rho = sim.field("rho").unwrap();
    for (i, &id) in back.id.iter().enumerate() {
        let r = back.rho.as_ref().unwrap()[i];
        assert!((r - rho[id as usize]).abs() <= 1e-6 * r, "particle {id}");
    }
    sim.write_snapshot(&dir.join("s.vtu"), "").unwrap();
    let e = sim.write_snapshot(&dir.join("s.txt"), "").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Argument);
    let hdf5 = sim.write_snapshot(&dir.join("s.hdf5"), "hdf5");
    assert_eq!(hdf5.is_ok(), cfg!(feature = "hdf5"), "{hdf5:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
