//! CALCFORCES: one force computation (density and h, equation of state,
//! Omega, viscosity switches, the force pass and the external
//! acceleration), the step's main work, shared by the global step and the
//! time bins.

use std::time::Instant;

use rayon::prelude::*;

use super::neighbours::REACH_MARGIN;
use super::passes::Passes;
use super::pool::in_pool;
use super::{Simulation, StepStats, MIN_LEN, SYMMETRIC_SHARE};
use crate::config::{DensityMethod, ViscosityForm};
use crate::engine::{Accum, Geometry};
use crate::error::Result;
use crate::force::{Force, ForceSums, Scheme};
use crate::kernel::{KernelKind, WendlandC2, WendlandC4};
use crate::real::Real;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// CALCFORCES: neighbour structure, density and h, EOS, forces; `dt`
    /// is the step the time-dependent viscosity advances alpha by.
    pub(super) fn calc_forces(&mut self, dt: f64) -> Result<()> {
        self.stats = StepStats::default();
        self.engine.lane_use = Default::default();
        // Filled by this step's density iteration where it chooses a ring.
        self.ring_h.clear();
        let start = Instant::now();
        match self.config.density {
            DensityMethod::Summation => self.summation_density()?,
            DensityMethod::Continuity => self.continuity_h()?,
        }
        self.stats.time_density = start.elapsed().as_secs_f64() - self.stats.time_neighbours;
        self.stats.lanes_density = std::mem::take(&mut self.engine.lane_use);
        let start = Instant::now();
        let grad_h = self.config.grad_h;
        if grad_h {
            self.update_omega();
        }
        // A gather over the updated particles, or, where most are updated,
        // the symmetric pass into scratch outputs (each pair of two updated
        // particles evaluated from both sides in a gather, which gives
        // exactly opposite forces: the pair formula is symmetric in its
        // operations).
        let everybody = !self.partial || SYMMETRIC_SHARE * self.stats.active > self.n_total();
        // A gather reads 1/h and P/rho^2 (internal buffers) of the updated
        // particles and of the neighbours within their reach: the ring,
        // while no updated h grew past the margin the ring was chosen
        // with. Then only theirs are derived (a sub-step costs what its
        // particles cost); P and c (public fields) are everybody's.
        // (Where they are a good share of all, the plain loop over everybody
        // costs less than one over their indices: it runs on lanes.)
        let touched = self.updating.len() + self.ring.len();
        let derive_touched = !everybody
            && self.dist.is_none()
            && touched * DERIVE_SHARE < self.particles.len()
            && self.ring_serves_forces();
        let p = &mut self.particles;
        let eos = self.config.eos;
        let n = p.len();
        let zero = T::splat(Default::default());
        self.h_inv.resize(n, zero);
        // The permutation scratch holds P/rho^2 during the force pass.
        self.scratch.resize(n, zero);
        let (h_inv, p_rho2) = (&mut self.h_inv, &mut self.scratch);
        in_pool(&self.pool, || {
            (
                p.pressure.par_chunks_mut(MIN_LEN),
                p.sound_speed.par_chunks_mut(MIN_LEN),
                (p.rho.par_chunks(MIN_LEN), p.u_pred.par_chunks(MIN_LEN)),
                (
                    h_inv.par_chunks_mut(MIN_LEN),
                    p_rho2.par_chunks_mut(MIN_LEN),
                ),
                (p.h.par_chunks(MIN_LEN), p.omega.par_chunks(MIN_LEN)),
            )
                .into_par_iter()
                .for_each(|(pr, c, (rho, u), (hi, pr2), (h, omega))| {
                    eos.apply(rho, u, pr, c);
                    if !derive_touched {
                        crate::force::derive(h, rho, pr, hi, pr2);
                        if grad_h {
                            for (x, &o) in pr2.iter_mut().zip(omega) {
                                *x = over_omega(*x, o);
                            }
                        }
                    }
                });
        });
        if derive_touched {
            for &i in self.updating.iter().chain(&self.ring) {
                let i = i as usize;
                let pr2;
                (h_inv[i], pr2) = crate::force::derived(p.h[i], p.rho[i], p.pressure[i]);
                p_rho2[i] = if grad_h {
                    over_omega(pr2, p.omega[i])
                } else {
                    pr2
                };
            }
        }
        if self.config.needs_flow() {
            self.update_strength(dt);
        }
        if self.dist.is_some() {
            // The ghosts' density, pressure, Omega, viscosity and switches
            // as their owners computed them.
            self.refresh_ghosts();
            self.derive_ghosts();
        }
        // The pass writes into the particles' own buffers, lent to it: all
        // of them for a pass over everybody; a gather writes only the
        // updated particles' entries and leaves the others' values be.
        // Only the symmetric pass of a partial step writes scratch.
        let lend = !self.partial || !everybody;
        if lend {
            self.swap_force_outputs();
        }
        let p = &self.particles;
        let cfg = &self.config;
        let scheme = Scheme {
            signal_velocity: cfg.viscosity == ViscosityForm::SignalVelocity,
            strength: cfg.needs_flow().then_some(&p.strength[..]),
            grad_h: cfg.grad_h,
            conduction: (cfg.conduction > 0.0)
                .then(|| (T::from_f64(cfg.conduction), &p.u_pred[..])),
        };
        let force = Force::of(p, T::from_f64(cfg.alpha), T::from_f64(cfg.beta))
            .with_derived(&self.h_inv, &self.scratch)
            .with_scheme(scheme);
        let geo = Geometry::of(p);
        if !everybody {
            let start = Instant::now();
            self.grid.build_full_links();
            self.stats.time_neighbours += start.elapsed().as_secs_f64();
        }
        let run = Passes {
            simd: self.config.simd,
            pool: &self.pool,
            grid: &self.grid,
        };
        let (engine, out, list) = (&mut self.engine, &mut self.force_out, &self.updating);
        macro_rules! with_kernel {
            ($force:expr) => {{
                let force = $force;
                run.pass(engine, geo, &force, everybody, list, out)
            }};
        }
        match cfg.kernel {
            KernelKind::CubicSpline => with_kernel!(force),
            KernelKind::WendlandC2 => with_kernel!(force.with_kernel::<WendlandC2>()),
            KernelKind::WendlandC4 => with_kernel!(force.with_kernel::<WendlandC4>()),
        }
        if !lend {
            // Only the updated particles take their new values.
            let (p, out) = (&mut self.particles, &self.force_out);
            for &i in &self.updating {
                let i = i as usize;
                for k in 0..D {
                    p.acc[k][i] = out[k][i];
                }
                p.du_dt[i] = out[D][i];
                p.drho_dt[i] = out[D + 1][i];
                p.v_sig[i] = out[D + 2][i];
            }
        } else {
            // The outputs were written into the particles' own buffers (no
            // second copy of them is kept).
            self.swap_force_outputs();
        }
        if let Some(ext) = &self.external {
            let owned = self.owned();
            let p = &mut self.particles;
            let mut add = |i: usize| {
                let id = p.id[i] as usize;
                for k in 0..D {
                    p.acc[k][i] += ext[k][id];
                }
            };
            if self.partial {
                self.updating.iter().for_each(|&i| add(i as usize));
            } else {
                // The owned particles (not the ghosts of a distributed run).
                owned.for_each(add);
            }
        }
        if !self.config.eos.evolves_energy() {
            self.particles
                .du_dt
                .iter_mut()
                .for_each(|x| *x = T::splat(Default::default()));
        }
        if self.dist.is_some() && self.block.is_none() {
            // With bins the limiter needs them still (`advance_bins`).
            self.drop_ghosts();
        }
        debug_assert_eq!(<ForceSums<T, D> as Accum<T>>::LEN, D + 3);
        self.stats.time_force = start.elapsed().as_secs_f64();
        self.stats.lanes_force = std::mem::take(&mut self.engine.lane_use);
        Ok(())
    }

    /// Omega = 1 + h/(d rho) d rho/dh of the updated particles, from the
    /// density pass (Springel and Hernquist 2002, in the support-radius h,
    /// for which the same formula holds); the grad-h form divides P/rho^2
    /// by it. Kept at or above 0.2: a particle whose density falls steeply
    /// with h (an isolated one) would otherwise get an unbounded pressure
    /// force.
    fn update_omega(&mut self) {
        let inv_d = 1.0 / D as f64;
        let (p, drho_dh) = (&mut self.particles, &self.density_out[1]);
        let omega = |i: usize| {
            let o = 1.0 + inv_d * p.h[i].to_f64() * drho_dh[i].to_f64() / p.rho[i].to_f64();
            T::from_f64(o.max(0.2))
        };
        if self.partial {
            for &i in self.updating.iter().chain(&self.ring) {
                p.omega[i as usize] = omega(i as usize);
            }
        } else {
            let values = &mut self.per_particle;
            in_pool(&self.pool, || {
                (0..p.len())
                    .into_par_iter()
                    .with_min_len(MIN_LEN)
                    .map(omega)
                    .collect_into_vec(values)
            });
            std::mem::swap(&mut p.omega, values);
        }
    }

    /// Whether this step's ring holds every inactive particle the updated
    /// particles' forces read: it was chosen with r < max(h_a, h_b)
    /// REACH_MARGIN from their h then, and no updated h has grown past
    /// that since (checked with a smaller factor, clear of rounding).
    fn ring_serves_forces(&self) -> bool {
        let h = &self.particles.h;
        let grown = T::from_f64(0.99 * REACH_MARGIN);
        self.ring_h.len() == self.updating.len()
            && !self.ring_h.is_empty()
            && (self.updating.iter().zip(&self.ring_h)).all(|(&i, &h0)| h[i as usize] <= h0 * grown)
    }

    /// Lends the particles' acceleration, du/dt, d rho/dt and v_sig
    /// buffers to the force pass's outputs, or takes them back (a swap).
    fn swap_force_outputs(&mut self) {
        let p = &mut self.particles;
        for k in 0..D {
            std::mem::swap(&mut p.acc[k], &mut self.force_out[k]);
        }
        std::mem::swap(&mut p.du_dt, &mut self.force_out[D]);
        std::mem::swap(&mut p.drho_dt, &mut self.force_out[D + 1]);
        std::mem::swap(&mut p.v_sig, &mut self.force_out[D + 2]);
    }
}

/// 1/h and P/rho^2 are derived for the updated particles and their ring
/// alone where these are fewer than one particle in this many
/// (callgrind, README job to t = 0.03, where they are about a third: the
/// loop over their indices took 25 M instructions more than the one over
/// everybody on lanes).
const DERIVE_SHARE: usize = 8;

/// P/rho^2 over Omega, the grad-h form (in f64, as the pass has it).
#[inline(always)]
fn over_omega<T: Real>(p_over_rho2: T, omega: T) -> T {
    T::from_f64(p_over_rho2.to_f64() / omega.to_f64())
}
