//! A run spread over ranks gives bitwise the single-process result: ranks
//! as threads of this process (`comm::on_threads`; the MPI transport is
//! tested by simd-sph-tools' tests/mpi.rs), 1 to 4 of them, on flows whose
//! particles cross from rank to rank.

use simd_sph::comm::{on_threads, Comm};
use simd_sph::problem::{setup, Problem, ProblemOptions};
use simd_sph::{Config, Diagnostics, Particles, Real, Simulation, TimeStepping};
use std::sync::Arc;
use TimeStepping::{Bins, Global};

/// Particles [n r / R, n (r + 1) / R) of `p`.
fn share<T: Real, const D: usize>(p: &Particles<T, D>, r: usize, ranks: usize) -> Particles<T, D> {
    let n = p.len();
    let (a, b) = (n * r / ranks, n * (r + 1) / ranks);
    let mut s = p.clone();
    s.for_each_real_field(|_, f| {
        f.truncate(b);
        f.drain(..a);
    });
    for f in [&mut s.id, &mut s.step_begin, &mut s.step_end] {
        f.truncate(b);
        f.drain(..a);
    }
    s
}

/// This rank's simulation of `p`: its share, over `comm`.
fn on_rank<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: simd_sph::Domain<T, D>,
    config: &Config,
    comm: Arc<dyn Comm>,
) -> simd_sph::Result<Simulation<T, D>> {
    let (r, ranks) = (comm.rank(), comm.size());
    Simulation::new_distributed(share(p, r, ranks), domain, config.clone(), comm)
}

/// `steps` steps of `problem` (`side` particles along x) in one process
/// and on each number of `ranks`: every field of every particle, the
/// diagnostics, time and counters agree bit for bit.
fn same_on_ranks<T: Real, const D: usize>(
    problem: Problem,
    side: usize,
    steps: usize,
    scheme: &str,
    timestep: TimeStepping,
    ranks: &[usize],
) {
    let set = |c: &mut Config| {
        c.timestep = timestep;
        simd_sph::options::set(c, "scheme", scheme).unwrap();
    };
    same_on_ranks_with::<T, D>(problem, side, steps, ranks, &set, &|_| {});
}

/// [`same_on_ranks`] with the config `set` makes (one thread), and
/// `prepare` applied to every simulation (the single process's and each
/// rank's) before its first step.
fn same_on_ranks_with<T: Real, const D: usize>(
    problem: Problem,
    side: usize,
    steps: usize,
    ranks: &[usize],
    set: &dyn Fn(&mut Config),
    prepare: &(dyn Fn(&mut Simulation<T, D>) + Sync),
) {
    let o = ProblemOptions {
        n: Some(side),
        ..Default::default()
    };
    let s = setup::<T, D>(problem, &o).unwrap();
    let mut config = Config::new(D, s.gamma);
    set(&mut config);
    config.threads = 1;
    let timestep = config.timestep;
    let mut serial = Simulation::new(s.particles.clone(), s.domain, config.clone()).unwrap();
    prepare(&mut serial);
    let mut most_bins = 0;
    let want: Vec<Diagnostics<D>> = (0..steps)
        .map(|_| {
            let d = serial.step().unwrap();
            most_bins = most_bins.max(serial.stats.bins);
            d
        })
        .collect();
    if timestep == TimeStepping::Bins {
        assert!(
            most_bins > 2 && serial.updates < (steps * s.particles.len()) as u64 / 2,
            "{problem}: the bins are not exercised ({most_bins} bins at most, {} updates)",
            serial.updates
        );
    }
    for &ranks in ranks {
        let out = on_threads(ranks, |comm: Arc<dyn Comm>| {
            let mut sim = on_rank(&s.particles, s.domain, &config, comm).unwrap();
            prepare(&mut sim);
            let diags: Vec<_> = (0..steps)
                .map(|_| {
                    let d = sim.step().unwrap();
                    (d, sim.stats.active, sim.stats.bins)
                })
                .collect();
            let whole = sim.gathered().unwrap();
            (diags, whole, sim.time, sim.updates, sim.halo_stats())
        });
        for (r, (diags, whole, time, updates, halo)) in out.into_iter().enumerate() {
            let (diags, counts): (Vec<_>, Vec<_>) =
                diags.into_iter().map(|(d, a, b)| (d, (a, b))).unzip();
            let what = format!("{problem} {D}D on {ranks} ranks, rank {r}");
            if let Some(k) = (0..steps).find(|&k| diags[k] != want[k]) {
                panic!(
                    "{what}: step {}: diagnostics {:?} vs {:?}",
                    k + 1,
                    diags[k],
                    want[k]
                );
            }
            assert_eq!((time, updates), (serial.time, serial.updates), "{what}");
            assert_eq!(
                counts.last(),
                Some(&(serial.stats.active, serial.stats.bins)),
                "{what}: the last step's active particles and bins"
            );
            if ranks > 1 && problem == Problem::Kh {
                let h = halo.expect("halo counters");
                assert!(h.migrated > 0, "{what}: no particle changed rank: {h:?}");
            }
            if ranks > 1 {
                let h = halo.expect("halo counters");
                assert!(
                    h.ghosts > 0 && h.bytes_sent > 0,
                    "{what}: no halo exchanged: {h:?}"
                );
            }
            match whole {
                Some(w) => {
                    assert_eq!(r, 0, "{what}: gathered off rank 0");
                    crate::common::assert_bitwise(&what, &w.particles, &serial.particles);
                    assert_eq!(w.block, serial.block, "{what}: the block of time bins");
                    assert_eq!(
                        w.next_dt.to_bits(),
                        serial.next_dt.to_bits(),
                        "{what}: next dt"
                    );
                }
                None => assert_ne!(r, 0, "{what}: nothing gathered on rank 0"),
            }
        }
    }
}

#[test]
fn sedov_2d_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f64, 2>(Problem::Sedov, 32, 12, "seed", Global, &[1, 2, 3, 4]);
}

/// The README's blast (128^2, f32, the command line's scheme) for 770
/// steps on 2 ranks: long enough for the blast to cross the ranks'
/// boundary (chunks cut by it, particles changing rank, rebalances).
/// This run found that the halo buffers must be in Morton order (with
/// linear order its step 763 differed in the last bit of two densities).
#[test]
fn a_long_sedov_run_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f32, 2>(Problem::Sedov, 128, 770, "recommended", Global, &[2]);
}

#[test]
fn kelvin_helmholtz_2d_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f32, 2>(Problem::Kh, 32, 15, "recommended", Global, &[1, 2, 3, 4]);
}

#[test]
fn sedov_3d_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f64, 3>(Problem::Sedov, 12, 6, "seed", Global, &[1, 2, 3, 4]);
}

/// Time bins (the blasts' default): the limiter's rounds see the steps
/// of particles on other ranks, wake-ups reach their owners, and the
/// passes over the updated particles and their neighbours are the single
/// process's. 60 steps of the README blast's scheme at 48^2 (f64) on 1
/// to 4 ranks.
#[test]
fn sedov_2d_with_time_bins_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f64, 2>(Problem::Sedov, 48, 60, "recommended", Bins, &[1, 2, 3, 4]);
}

/// The continuity density (the seed's scheme): rho integrated on the
/// owners, h from it, the ghosts' rho as their owners have it.
#[test]
fn continuity_density_is_the_same_on_any_number_of_ranks() {
    let set = |c: &mut Config| {
        c.timestep = Global;
        simd_sph::options::set(c, "scheme", "seed").unwrap();
        c.density = simd_sph::DensityMethod::Continuity;
    };
    same_on_ranks_with::<f64, 2>(Problem::Kh, 32, 15, &[2, 3], &set, &|_| {});
}

/// An external acceleration (by id, the whole run's on every rank), on
/// time bins: a pull along the diagonal that grows with the id.
#[test]
fn an_external_acceleration_is_the_same_on_any_number_of_ranks() {
    let set = |c: &mut Config| {
        c.timestep = Bins;
        simd_sph::options::set(c, "scheme", "recommended").unwrap();
    };
    let pull = |sim: &mut Simulation<f64, 2>| {
        let n = sim.total_particles();
        let acc = std::array::from_fn(|k| {
            (0..n)
                .map(|id| (k as f64 - 0.5) * (1.0 + id as f64 / n as f64))
                .collect()
        });
        sim.set_external_acceleration(Some(acc)).unwrap();
    };
    same_on_ranks_with::<f64, 2>(Problem::Sedov, 32, 20, &[2, 3], &set, &pull);
}

#[test]
fn sedov_3d_with_time_bins_is_the_same_on_any_number_of_ranks() {
    same_on_ranks::<f32, 3>(Problem::Sedov, 14, 25, "recommended", Bins, &[2, 3]);
}

/// A bad particle held by one rank only (at the start), and a value made
/// NaN on one rank between steps: every rank stops, the failing rank with
/// its error and the others with it as `Error::OnRank`.
#[test]
fn a_failure_on_one_rank_stops_every_rank_with_its_message() {
    use simd_sph::Error;
    let o = ProblemOptions {
        n: Some(24),
        ..Default::default()
    };
    let s = setup::<f64, 2>(Problem::Kh, &o).unwrap();
    let mut config = Config::new(2, s.gamma);
    config.threads = 1;
    let ranks = 3;
    let mut bad = s.particles.clone();
    let victim = bad.len() * 2 / 3 + 5; // in rank 2's share
    bad.mass[victim] = -1.0;
    let out = on_threads(ranks, |comm: Arc<dyn Comm>| {
        on_rank(&bad, s.domain, &config, comm).err()
    });
    let check = |out: &[Option<Error>], culprit: usize, mine: &dyn Fn(&Error) -> bool| {
        let own = out[culprit].as_ref().expect("the failing rank fails");
        assert!(mine(own), "rank {culprit}: {own:?}");
        for (r, e) in out.iter().enumerate().filter(|&(r, _)| r != culprit) {
            match e {
                Some(Error::OnRank { rank, message }) => {
                    assert_eq!((*rank, message), (culprit, &own.to_string()), "rank {r}")
                }
                other => panic!("rank {r} should stop with rank {culprit}'s error: {other:?}"),
            }
        }
    };
    // The failing rank's error is the single process's: the same particle
    // at the same index of the whole run's order.
    let serial = Simulation::new(bad.clone(), s.domain, config.clone()).err();
    check(&out, 2, &|e| Some(e) == serial.as_ref());
    assert!(matches!(
        serial,
        Some(Error::InvalidValue { index, field: "mass", .. }) if index == victim
    ));
    for timestep in [Global, Bins] {
        let mut config = config.clone();
        config.timestep = timestep;
        // Rank 1's fourth particle after a step, made NaN there and in one
        // process.
        let out = on_threads(ranks, |comm: Arc<dyn Comm>| {
            let r = comm.rank();
            let mut sim = on_rank(&s.particles, s.domain, &config, comm).unwrap();
            sim.step().unwrap();
            let id = sim.particles.id[3];
            if r == 1 {
                sim.particles.vel[0][3] = f64::NAN;
            }
            (sim.step().err(), id)
        });
        let mut one = Simulation::new(s.particles.clone(), s.domain, config.clone()).unwrap();
        one.step().unwrap();
        let i = one
            .particles
            .id
            .iter()
            .position(|&i| i == out[1].1)
            .unwrap();
        one.particles.vel[0][i] = f64::NAN;
        let serial = one.step().err();
        assert!(matches!(serial, Some(Error::NonFinite { field: "vx", .. })));
        let errors: Vec<Option<Error>> = out.into_iter().map(|(e, _)| e).collect();
        // (as text: the value is NaN)
        let want = serial.as_ref().map(|e| e.to_string());
        check(&errors, 1, &|e| Some(e.to_string()) == want);
    }
}
