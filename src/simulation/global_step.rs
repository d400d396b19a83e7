//! Stepping: the public entry points (`step`, `step_to`, `run_until`),
//! which take one step inside the simulation's pool and dispatch to the
//! time bins (`bins.rs`) or to the global leapfrog here: DRIFT1,
//! CALCFORCES, KICK, DRIFT2 for every particle with one dt, and the next
//! dt from the Courant condition.

use std::time::Instant;

use rayon::prelude::*;

use super::pool::{in_pool, with_worker_awake, Pool};
use super::{Diagnostics, Simulation, MIN_LEN};
use crate::config::{DensityMethod, TimeStepping};
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::real::Real;

/// Below this many particles a step runs on the caller's thread whatever
/// the thread count: the hand-offs cost more than a second thread saves
/// (`simd-sph bench --overhead`: a 257-particle step 47 us on 1 thread,
/// 64 us on 2).
const SMALL_SYSTEM: usize = 2048;

use super::compiled;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// One step, landing on `t_max` rather than beyond it: a leapfrog step
    /// of `next_dt` (or less) with a global step; with bins, the advance to
    /// the next time at which some particle's step ends (a block never
    /// reaches past `t_max`, so every particle is synchronised there).
    pub fn step_to(&mut self, t_max: f64) -> Result<Diagnostics<D>> {
        compiled::step(self, Some(t_max))
    }

    /// One leapfrog step of `next_dt` (with bins: one step towards no end time).
    pub fn step(&mut self) -> Result<Diagnostics<D>> {
        compiled::step(self, None)
    }

    /// `step_to(t_max)`, or `step()` for `None`: the body, which
    /// [`compiled`] compiles once for every instance.
    pub(super) fn step_here(&mut self, t_max: Option<f64>) -> Result<Diagnostics<D>> {
        let Some(t_max) = t_max else {
            if self.uses_bins() {
                return self.step_with(Advance::Bins {
                    t_max: f64::INFINITY,
                });
            }
            return self.step_dt(self.next_dt);
        };
        if self.uses_bins() {
            return self.step_with(Advance::Bins { t_max });
        }
        let dt = self.next_dt.min(t_max - self.time).max(0.0);
        self.step_dt(dt)
    }

    /// Whether steps run on time bins (also to finish a block begun with
    /// bins if the config changed since).
    fn uses_bins(&self) -> bool {
        self.config.timestep == TimeStepping::Bins || self.block.is_some()
    }

    fn step_dt(&mut self, dt: f64) -> Result<Diagnostics<D>> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidConfig {
                name: "dt",
                value: dt.to_string(),
                reason: "the time step must be finite and positive".into(),
            });
        }
        self.step_with(Advance::Global { dt })
    }

    fn step_with(&mut self, how: Advance) -> Result<Diagnostics<D>> {
        let start = Instant::now();
        let before = self.time;
        // One entry into the pool per step: the passes inside run there
        // without a hand-off each.
        // A system too small to split runs on the caller's thread (the
        // result is the same for any thread count).
        let pool = std::mem::replace(&mut self.pool, Pool::Inline);
        let small = self.particles.len() < SMALL_SYSTEM;
        let here = if small { &Pool::Caller } else { &pool };
        // The diagnostics too, inside the pool (its parallel sums then
        // hand no job to it from outside).
        let result = in_pool(here, || {
            with_worker_awake(here, || {
                match how {
                    Advance::Global { dt } => self.advance(dt),
                    Advance::Bins { t_max } => self.advance_bins(t_max),
                }?;
                Ok(self.diagnostics_and_canary())
            })
        });
        self.pool = pool;
        if result.is_err() {
            // A step that failed on some rank may hold ghosts still: the
            // particles kept are the owned ones.
            self.drop_ghosts_if_held();
        }
        let (mut d, canary) = result?;
        let dt = self.time - before;
        if !(canary.is_finite() && d.total.is_finite()) {
            match self.comm() {
                Some(_) => self.agreed(self.check_finite(self.steps))?,
                None => self.check_finite(self.steps)?,
            }
        }
        d.dt = dt;
        let st = &mut self.stats;
        st.time_other =
            start.elapsed().as_secs_f64() - st.time_neighbours - st.time_density - st.time_force;
        Ok(d)
    }

    /// DRIFT1, CALCFORCES, KICK, DRIFT2 and the next dt (inside the pool:
    /// `self.pool` is `Inline` meanwhile, so nested loops run inline).
    fn advance(&mut self, dt: f64) -> Result<()> {
        // A value made non-finite between steps (the fields are public) is
        // named before it can mislead the grid or the h iteration.
        self.check_canary(self.steps + 1)?;
        self.drift1(dt);
        self.calc_forces(dt)?;
        let kicked = self.kick(dt);
        self.agreed(kicked)?;
        self.drift2(dt);
        self.time += dt;
        self.steps += 1;
        self.updates += self.n_total() as u64;
        self.stats.bins = 1;
        self.next_dt = self.courant_dt()?;
        Ok(())
    }

    /// Steps until `t_end`, calling `observer` after each step; stops early
    /// if the observer returns false.
    pub fn run_until(
        &mut self,
        t_end: f64,
        mut observer: impl FnMut(&Self, &Diagnostics<D>) -> bool,
    ) -> Result<()> {
        while self.time < t_end * (1.0 - 1e-12) {
            let d = self.step_to(t_end)?;
            if !observer(self, &d) {
                break;
            }
        }
        Ok(())
    }

    fn drift1(&mut self, dt: f64) {
        let half = T::from_f64(0.5 * dt);
        let p = &mut self.particles;
        let domain = &self.domain;
        in_pool(&self.pool, || {
            // In pieces, each plain loops over slices (vectorised; the
            // same operations per particle).
            for k in 0..D {
                (
                    (
                        p.pos[k].par_chunks_mut(MIN_LEN),
                        p.vel_pred[k].par_chunks_mut(MIN_LEN),
                    ),
                    (p.vel[k].par_chunks(MIN_LEN), p.acc[k].par_chunks(MIN_LEN)),
                )
                    .into_par_iter()
                    .for_each(|((x, vp), (v, a))| {
                        for (x, &v) in x.iter_mut().zip(v) {
                            *x += v * half;
                        }
                        domain.wrap_slice(k, x);
                        for (vp, (&v, &a)) in vp.iter_mut().zip(v.iter().zip(a)) {
                            *vp = v + a * half;
                        }
                    });
            }
            (
                p.u_pred.par_chunks_mut(MIN_LEN),
                (p.u.par_chunks(MIN_LEN), p.du_dt.par_chunks(MIN_LEN)),
            )
                .into_par_iter()
                .for_each(|(up, (u, du))| {
                    for (up, (&u, &du)) in up.iter_mut().zip(u.iter().zip(du)) {
                        *up = u + du * half;
                    }
                });
        });
        if self.config.density == DensityMethod::Continuity {
            for i in 0..p.len() {
                p.rho[i] = p.rho_state[i] + p.drho_dt[i] * half;
            }
        } else {
            // First guess of h from the continuity equation over one step:
            // dh/dt = -h/(d rho) d rho/dt; the Newton solve then needs few passes.
            let full = T::from_f64(dt);
            let lo = T::from_f64(0.8);
            let hi = T::from_f64(1.25);
            let one = T::from_f64(1.0);
            let d = T::from_f64(D as f64);
            in_pool(&self.pool, || {
                (p.h.par_iter_mut(), p.drho_dt.par_iter(), p.rho.par_iter())
                    .into_par_iter()
                    .with_min_len(MIN_LEN)
                    .for_each(|(h, &drho, &rho)| {
                        let f = one - full * drho / (d * rho);
                        *h *= f.max(lo).min(hi);
                    });
            });
        }
    }

    fn kick(&mut self, dt: f64) -> Result<()> {
        let dt_t = T::from_f64(dt);
        let p = &mut self.particles;
        let zero = T::splat(Default::default());
        let evolves = self.config.eos.evolves_energy();
        let bad = in_pool(&self.pool, || {
            for k in 0..D {
                (p.vel[k].par_iter_mut(), p.acc[k].par_iter())
                    .into_par_iter()
                    .with_min_len(MIN_LEN)
                    .for_each(|(v, &a)| *v += a * dt_t);
            }
            if !evolves {
                return None;
            }
            (p.u.par_iter_mut(), p.du_dt.par_iter())
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .for_each(|(u, &du)| *u += du * dt_t);
            p.u.par_iter()
                .position_first(|&u| !(u > zero && u.is_finite()))
        });
        if let Some(i) = bad {
            return Err(Error::InvalidValue {
                id: p.id[i],
                index: i,
                field: "u",
                value: p.u[i].to_f64(),
                expected: "positive after the kick (time step too large for the energy equation)",
            });
        }
        if self.config.density == DensityMethod::Continuity {
            for i in 0..p.len() {
                p.rho_state[i] += p.drho_dt[i] * dt_t;
            }
        }
        Ok(())
    }

    fn drift2(&mut self, dt: f64) {
        let half = T::from_f64(0.5 * dt);
        let p = &mut self.particles;
        let domain = &self.domain;
        in_pool(&self.pool, || {
            for k in 0..D {
                (
                    p.pos[k].par_chunks_mut(MIN_LEN),
                    p.vel[k].par_chunks(MIN_LEN),
                )
                    .into_par_iter()
                    .for_each(|(x, v)| {
                        for (x, &v) in x.iter_mut().zip(v) {
                            *x += v * half;
                        }
                        domain.wrap_slice(k, x);
                    });
            }
        });
    }

    /// dt = cfl * min_a h_a / v_sig_a, and no more than 0.25 u/|du/dt| where
    /// u falls (keeps u positive); or the fixed step.
    pub(super) fn courant_dt(&self) -> Result<f64> {
        if let Some(dt) = self.config.fixed_dt {
            return Ok(dt);
        }
        let p = &self.particles;
        let (cfl, evolves) = (self.config.cfl, self.config.eos.evolves_energy());
        // A minimum: exact, so the same for any split.
        let dt = in_pool(&self.pool, || {
            (0..p.len())
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .map(|i| particle_dt(p, i, cfl, evolves))
                .reduce(|| f64::INFINITY, f64::min)
        });
        let dt = match self.comm() {
            Some(c) => crate::comm::min_f64(c, [dt])[0],
            None => dt,
        };
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidConfig {
                name: "dt",
                value: dt.to_string(),
                reason: "no signal velocity to set a time step (cold, static gas): give a fixed dt"
                    .into(),
            });
        }
        Ok(dt)
    }
}

/// One particle's step: cfl h / v_sig, and no more than 0.25 u/|du/dt|
/// where u falls.
pub(super) fn particle_dt<T: Real, const D: usize>(
    p: &Particles<T, D>,
    i: usize,
    cfl: f64,
    evolves: bool,
) -> f64 {
    let mut dt = f64::INFINITY;
    let v = p.v_sig[i].to_f64();
    if v > 0.0 {
        dt = dt.min(cfl * p.h[i].to_f64() / v);
    }
    let du = p.du_dt[i].to_f64();
    if du < 0.0 && evolves {
        dt = dt.min(0.25 * p.u[i].to_f64() / -du);
    }
    dt
}

/// How a step advances.
#[derive(Clone, Copy)]
enum Advance {
    /// Everybody by `dt`.
    Global { dt: f64 },
    /// To the next end of a particle's step, within a block ending by `t_max`.
    Bins { t_max: f64 },
}
