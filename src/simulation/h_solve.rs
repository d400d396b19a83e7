//! The density and h: the summation density with its Newton iteration on
//! h (a symmetric pass, then gathers over the particles not yet
//! converged; with bins also the refresh of the inactive neighbours), or
//! with the continuity option h from the integrated rho. The first part
//! of every force computation (`calc_forces`).

use std::time::Instant;

use rayon::prelude::*;

use super::passes::Passes;
use super::pool::in_pool;
use super::{Simulation, MIN_LEN, SYMMETRIC_SHARE};
use crate::config::Config;
use crate::density::{newton_h, Density, DensitySums, FlowDensity, HStep};
use crate::engine::{Accum, Geometry};
use crate::error::{Error, Result};
use crate::kernel::{unit_ball_volume, CubicSpline, KernelKind, WendlandC2, WendlandC4};
use crate::real::Real;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// One density pass: symmetric over everybody, or a gather over the
    /// particles still iterating (`self.active`).
    fn density_pass(&mut self, everybody: bool) {
        if !everybody {
            let start = Instant::now();
            self.grid.build_full_links();
            self.stats.time_neighbours += start.elapsed().as_secs_f64();
        }
        let p = &self.particles;
        self.h_inv.resize(p.len(), T::splat(Default::default()));
        let one = T::from_f64(1.0);
        let h_inv = &mut self.h_inv;
        if everybody {
            in_pool(&self.pool, || {
                (h_inv.par_iter_mut(), p.h.par_iter())
                    .into_par_iter()
                    .with_min_len(MIN_LEN)
                    .for_each(|(hi, &h)| *hi = one / h);
            });
        } else {
            // A gather sums a's side only, which reads a's 1/h alone.
            for &i in &self.active {
                h_inv[i as usize] = one / p.h[i as usize];
            }
        }
        let inter = Density::of(p).with_h_inv(&self.h_inv);
        let geo = Geometry::of(p);
        let run = Passes {
            simd: self.config.simd,
            pool: &self.pool,
            grid: &self.grid,
        };
        let (engine, out, active) = (&mut self.engine, &mut self.density_out, &self.active);
        let flow = self.config.needs_flow();
        // One instance of the pair loops per kernel (the kernel is a type).
        macro_rules! with_kernel {
            ($k:ty) => {{
                let inter = inter.with_kernel::<$k>();
                if flow {
                    let inter = FlowDensity {
                        density: inter,
                        vel: &p.vel_pred,
                    };
                    run.pass(engine, geo, &inter, everybody, active, out);
                } else {
                    run.pass(engine, geo, &inter, everybody, active, out);
                }
            }};
        }
        match self.config.kernel {
            KernelKind::CubicSpline => with_kernel!(CubicSpline),
            KernelKind::WendlandC2 => with_kernel!(WendlandC2),
            KernelKind::WendlandC4 => with_kernel!(WendlandC4),
        }
    }

    /// Density by summation with the h iteration: one symmetric pass for
    /// everybody, then gather passes over the particles not yet converged.
    pub(super) fn summation_density(&mut self) -> Result<()> {
        let result = self.iterate_h();
        // On an error inside the iteration, rho is still lent out: give it
        // back so the particle state stays whole.
        if self.particles.rho.is_empty() {
            std::mem::swap(&mut self.particles.rho, &mut self.density_out[0]);
        }
        if result.is_err() {
            // What is kept is one state: P and c from this rho and u.
            let p = &mut self.particles;
            self.config
                .eos
                .apply(&p.rho, &p.u, &mut p.pressure, &mut p.sound_speed);
        }
        result
    }

    fn iterate_h(&mut self) -> Result<()> {
        let tol = self.config.h_tolerance.max(100.0 * T::EPSILON.to_f64());
        // Newton steps up to this relative size end the iteration with a
        // first-order density update instead of another pass.
        let taylor_step = T::from_f64(10.0 * tol);
        let n = self.n_total();
        let mut regrids = 0;
        self.rebuild_grid()?;
        self.select_updating();
        let partial = self.partial;
        // The config is public: a switch turned on since the last step
        // needs the flow slots.
        let slots = density_slots::<D>(&self.config);
        self.density_out.resize_with(slots, Vec::new);
        // rho is computed in the particles' own buffer, lent to the passes.
        std::mem::swap(&mut self.particles.rho, &mut self.density_out[0]);
        // Where most particles are updated, one symmetric pass serves all
        // and refreshes every inactive one; else gathers over the updated
        // ones and the inactive ones near them.
        let symmetric = !partial || SYMMETRIC_SHARE * self.stats.active > n;
        if partial {
            if symmetric {
                let tick = self.block.map_or(u64::MAX, |b| b.tick);
                let end = &self.particles.step_end;
                let owned = self.owned();
                self.ring.clear();
                self.ring.extend(
                    (owned.start as u32..owned.end as u32).filter(|&i| end[i as usize] != tick),
                );
            } else {
                self.select_ring();
            }
        }
        self.active.clear();
        let with_ring = partial && !symmetric;
        if with_ring {
            // The ring (the inactive particles near the updated ones) gets
            // its density with its drifted h, no iteration, so that the
            // updated particles' forces see their neighbours' rho, Omega
            // and flow as they are now (their Omega and viscosity strength
            // follow in `calc_forces`; no force or kick). Without it the
            // stale Omega makes the energy error first order in the step
            // (Sedov 64^2: energy drift 9.3e-4 at cfl 0.1, 5.9e-4 at 0.05;
            // with it -6.5e-4, -2.2e-4). In the same gather as the updated
            // particles' first pass: the two lists (disjoint, each in
            // index order) merged, so a cell's entries of both share its
            // j-blocks. Each a's sum is formed over the same blocks in the
            // same order whatever else the list holds: the bits of two
            // passes.
            merge_sorted(&self.updating, &self.ring, &mut self.active);
            let h = &self.particles.h;
            self.ring_h.clear();
            self.ring_h
                .extend(self.updating.iter().map(|&i| h[i as usize]));
        } else {
            self.active.extend_from_slice(&self.updating);
        }
        self.density_pass(symmetric);
        if with_ring {
            // Only the updated particles iterate.
            self.active.clear();
            self.active.extend_from_slice(&self.updating);
        }
        // Bracket of the root per active particle (aligned with `active`).
        let open = (T::splat(Default::default()), T::from_f64(f64::INFINITY));
        self.bracket.clear();
        self.bracket.resize(self.active.len(), open);
        let mut iterations = 0;
        loop {
            // Newton step for every active particle (in parallel, each
            // on its own), then keep the unconverged in list order.
            let (p, out) = (&self.particles, &self.density_out);
            let (active, bracket, newton) = (&self.active, &mut self.bracket, &mut self.newton);
            let neighbours = self.config.neighbours;
            in_pool(&self.pool, || {
                active
                    .par_iter()
                    .zip(bracket.par_iter_mut())
                    .with_min_len(1024)
                    .map(|(&i, br)| {
                        let i = i as usize;
                        let (mut lo, mut hi) = (br.0.to_f64(), br.1.to_f64());
                        let step = newton_h(
                            D,
                            p.h[i].to_f64(),
                            out[0][i].to_f64(),
                            out[1][i].to_f64(),
                            p.mass[i].to_f64(),
                            neighbours,
                            tol,
                            &mut lo,
                            &mut hi,
                        );
                        *br = (T::from_f64(lo), T::from_f64(hi));
                        match step {
                            HStep::Next(h) => T::from_f64(h),
                            HStep::Converged => T::from_f64(f64::NAN),
                        }
                    })
                    .collect_into_vec(newton);
            });
            let mut keep = 0;
            let mut outgrown = false;
            for j in 0..self.active.len() {
                let i = self.active[j] as usize;
                let next = self.newton[j];
                let h = self.particles.h[i];
                // The links of i's cell serve h below its reach.
                let reach = self.grid.cell_reach[self.grid.cell_of[i] as usize];
                let within = next < reach;
                if next.is_finite() && within && (next - h).abs() <= taylor_step * h {
                    // A small last step: move h and carry rho to it to
                    // first order, rho(h + dh) = rho + drho/dh dh; the
                    // neglected O(dh^2) term is far below what the
                    // tolerance allows, and a whole pass is saved.
                    let drho_dh = self.density_out[1][i];
                    self.density_out[0][i] += drho_dh * (next - h);
                    self.particles.h[i] = next;
                    continue;
                }
                if next.is_finite() {
                    self.particles.h[i] = next;
                    outgrown |= !within;
                    self.active[keep] = i as u32;
                    self.bracket[keep] = self.bracket[j];
                    // The h that rho belongs to, to go back to on a failure
                    // (keep <= j: entry j was read above).
                    self.newton[keep] = h;
                    keep += 1;
                }
            }
            self.active.truncate(keep);
            self.bracket.truncate(keep);
            let (still, outgrown) = match self.comm() {
                None => (self.active.len(), outgrown),
                Some(c) => {
                    let [a, o] =
                        crate::comm::sum_u64(c, [self.active.len() as u64, outgrown as u64]);
                    (a as usize, o > 0)
                }
            };
            if still == 0 {
                break;
            }
            iterations += 1;
            if iterations > self.config.max_h_iterations || regrids > 50 {
                self.restore_evaluated_h();
                let failed = match self.active.first() {
                    None => Ok(()),
                    Some(&i) => {
                        let (i, p) = (i as usize, &self.particles);
                        Err(Error::NotConverged {
                            id: p.id[i],
                            index: i,
                            h: p.h[i].to_f64(),
                            iterations,
                        })
                    }
                };
                return self.agreed(failed);
            }
            if outgrown {
                // New links for the grown h; everybody else's rho was
                // summed over links that covered their (unchanged) h.
                regrids += 1;
                let relinked = if self.dist.is_some() {
                    self.relink_keeping_iteration()
                } else {
                    self.relink()
                };
                if let Err(e) = relinked {
                    self.restore_evaluated_h();
                    return Err(e);
                }
            }
            // A symmetric pass visits each pair once, a gather twice: when
            // most particles are still iterating, redo everybody.
            self.density_pass(!partial && 2 * still > n);
        }
        self.stats.h_iterations += iterations;
        self.stats.regrids = regrids;
        // rho was computed in the particles' own buffer, lent to the pass.
        let p = &mut self.particles;
        std::mem::swap(&mut p.rho, &mut self.density_out[0]);
        let count = &self.density_out[2];
        let mut total: f64 = self
            .updating
            .iter()
            .map(|&i| count[i as usize].to_f64())
            .sum();
        let mut updated = self.updating.len();
        if let Some(c) = self.comm() {
            // Whole numbers: their sum is exact in any order.
            total = crate::comm::gather_values(c, &[total])
                .iter()
                .map(|r| r[0])
                .sum();
            updated = self.stats.active;
        }
        self.stats.mean_neighbours = total / updated.max(1) as f64;
        debug_assert_eq!(<DensitySums<T> as Accum<T>>::LEN, 3);
        Ok(())
    }

    /// After a failed iteration: every still-iterating particle goes back to
    /// the h its rho was summed with (kept in `newton`), so h and rho are one
    /// consistent state (the converged ones are within the tolerance).
    fn restore_evaluated_h(&mut self) {
        for (j, &i) in self.active.iter().enumerate() {
            self.particles.h[i as usize] = self.newton[j];
        }
    }

    /// Continuity option: rho is integrated (already predicted by DRIFT1);
    /// h follows from it.
    fn continuity_h_local(&mut self) -> Result<()> {
        let p = &mut self.particles;
        let vd = unit_ball_volume(D);
        for i in 0..p.len() {
            let rho = p.rho[i].to_f64();
            if !(rho.is_finite() && rho > 0.0) {
                return Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "rho",
                    value: rho,
                    expected: "finite and positive (continuity density)",
                });
            }
            let h = (self.config.neighbours * p.mass[i].to_f64() / (vd * rho)).powf(1.0 / D as f64);
            p.h[i] = T::from_f64(h);
        }
        Ok(())
    }

    pub(super) fn continuity_h(&mut self) -> Result<()> {
        let checked = self.continuity_h_local();
        match self.comm() {
            Some(_) => self.agreed(checked)?,
            None => checked?,
        }
        self.rebuild_grid()?;
        self.select_updating();
        Ok(())
    }
}

/// `a` and `b` (each ascending, no entry in both) merged into `out`,
/// ascending.
fn merge_sorted(a: &[u32], b: &[u32], out: &mut Vec<u32>) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
}

/// The density pass's outputs: rho, d rho/dh and the count, plus div v
/// and curl v when a viscosity switch needs them.
pub(super) fn density_slots<const D: usize>(config: &Config) -> usize {
    if config.needs_flow() {
        4 + crate::density::curl_len(D)
    } else {
        3
    }
}
