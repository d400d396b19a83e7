//! The time-bin driver (`TimeStepping::Bins`): blocks of time in which
//! each particle takes its own power-of-two fraction of the block, limited
//! against its neighbours'. Opening a block, the advance to the next end
//! of a step, the half kicks, the limiter, the wake-ups and the choice of
//! the particles a step updates. Apart from the global step because it
//! keeps its own state (`block`, the particles' steps) and invariants.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::global_step::particle_dt;
use super::neighbours::REACH_MARGIN;
use super::pool::in_pool;
use super::{Simulation, MIN_LEN};
use crate::error::{Error, Result};
use crate::real::Real;
use crate::timebins::{self, Block, NOT_WOKEN, TICKS};

impl<T: Real, const D: usize> Simulation<T, D> {
    /// Sets the block of time bins a restored simulation is in (None:
    /// synchronised), after checking it against the particles: a finite
    /// start and positive length, a tick inside it at the simulation's
    /// time, and every particle in a step that holds the tick. `restore`
    /// leaves the block None; a state saved between two ticks of a block
    /// needs it back, or the half-kicked velocities would be taken for
    /// synchronised ones.
    pub fn set_block(&mut self, block: Option<Block>) -> Result<()> {
        let Some(b) = block else {
            self.block = None;
            return Ok(());
        };
        if !(b.start.is_finite() && b.len.is_finite() && b.len > 0.0 && b.tick < TICKS)
            || b.time_at(b.tick) != self.time
        {
            return Err(Error::InvalidConfig {
                name: "block",
                value: format!("{b:?}"),
                reason: format!(
                    "needs a finite start, a positive length, a tick below {TICKS} and the \
                     simulation's time t = {} at its tick",
                    self.time
                ),
            });
        }
        let p = &self.particles;
        if let Some(i) = (0..p.len()).find(|&i| {
            !(p.step_begin[i] <= b.tick && b.tick < p.step_end[i] && p.step_end[i] <= TICKS)
        }) {
            return Err(Error::InvalidValue {
                id: p.id[i],
                index: i,
                field: "step_end",
                value: p.step_end[i] as f64,
                expected: "a step (step_begin..step_end) that holds the block's tick",
            });
        }
        self.block = Some(b);
        Ok(())
    }

    /// With bins: opens a block where the particles are synchronised, drifts
    /// everybody to the next end of a step, computes the particles whose
    /// step ends there, kicks them to the end of their step and (unless the
    /// block ends) into their next one.
    pub(super) fn advance_bins(&mut self, t_max: f64) -> Result<()> {
        self.check_canary(self.steps + 1)?;
        if self.block.is_none() {
            self.open_block(t_max)?;
        }
        let Some(mut block) = self.block else {
            unreachable!("a block was opened")
        };
        let mut cut = None;
        if block.time_at(TICKS) > t_max {
            // An end time inside the open block (a block opened by `step`,
            // or a resume with an earlier end): every step reaching past it
            // is cut to end there, so the particles meet at t_max.
            let ticks = ((t_max - block.start) / block.tick_len()).round();
            let end = (ticks.max(0.0) as u64).clamp(block.tick + 1, TICKS);
            for i in 0..self.particles.len() {
                if self.particles.step_end[i] > end {
                    self.cut_step(&block, i, end);
                }
            }
            cut = Some(end);
        }
        let now = block.tick;
        let next = self.next_end();
        if next <= now || next > TICKS {
            let p = &self.particles;
            let bad = match p.step_end.iter().position(|&e| e == next) {
                Some(i) => Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "step_end",
                    value: next as f64,
                    expected: "a tick after the block's current one and within the block",
                }),
                None => Ok(()),
            };
            self.agreed(bad)?;
        }
        self.drift_bins(&block, now, next);
        block.tick = next;
        self.block = Some(block);
        self.time = block.time_at(next);
        // In a distributed run the ghosts stay to the end of the limiter.
        self.calc_forces(0.0)?;
        let kicked = self.kick_active(&block, Kick::Close);
        self.agreed(kicked)?;
        self.steps += 1;
        self.updates += self.stats.active as u64;
        if next == TICKS || cut == Some(next) {
            // The block ends (or was cut to end here): every particle
            // finished its step here.
            self.drop_ghosts_keeping_steps();
            debug_assert_eq!(self.updating.len(), self.particles.len());
            if cut == Some(next) {
                // On t_max exactly (the tick is within len/2^41 of it).
                self.time = t_max;
            }
            self.stats.bins = self.count_bins(Some(&block));
            self.block = None;
            self.next_dt = self.courant_dt()?;
            return Ok(());
        }
        self.next_steps(&block)?;
        self.drop_ghosts_keeping_steps();
        let kicked = self.kick_active(&block, Kick::Open);
        self.agreed(kicked)?;
        self.wake_up(&block);
        self.stats.bins = self.count_bins(Some(&block));
        let first = self.next_end();
        self.next_dt = (first - next) as f64 * block.tick_len();
        Ok(())
    }

    /// Starts a block at the current (synchronised) time: each particle's
    /// step from its own criteria, rounded down to a power-of-two fraction
    /// of the block, limited against its neighbours'; then the opening half
    /// kicks. The block is the shortest step times the largest power of
    /// two that fits the longest, and ends at `t_max` at the latest.
    fn open_block(&mut self, t_max: f64) -> Result<()> {
        let n = self.particles.len();
        // The scratch is taken out while the steps are set (and dropped on
        // an error).
        let mut dts = std::mem::take(&mut self.dts);
        let got = self.particle_dts(&mut dts);
        self.agreed(got)?;
        let mut longest = dts.iter().copied().fold(0.0, f64::max);
        let mut shortest = dts.iter().copied().fold(f64::INFINITY, f64::min);
        if let Some(c) = self.comm() {
            [shortest, longest] = crate::comm::min_f64(c, [shortest, -longest]);
            longest = -longest;
        }
        // The shortest step times a power of two: the particles that set
        // the pace lose nothing to the rounding (a uniform flow steps as
        // with one global step).
        let cap = longest.min(t_max - self.time);
        let len = if shortest < cap {
            shortest * (cap / shortest).log2().floor().exp2()
        } else {
            cap
        };
        if !(len.is_finite() && len > 0.0) {
            return Err(Error::InvalidConfig {
                name: "dt",
                value: len.to_string(),
                reason: format!(
                    "no time left before t = {t_max} to step to, or no step to take \
                     (cold, static gas)"
                ),
            });
        }
        let block = Block {
            start: self.time,
            len,
            tick: 0,
        };
        self.span.clear();
        let mut too_short = Ok(());
        for (i, &dt) in dts.iter().enumerate() {
            let Some(s) = timebins::ticks_for(len, dt) else {
                let p = &self.particles;
                too_short = Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "dt",
                    value: dt,
                    expected: "at least 2^-40 of the longest step (a deeper hierarchy of \
                               time bins than the integer timeline holds)",
                });
                break;
            };
            self.span.push(s);
        }
        self.agreed(too_short)?;
        self.updating.clear();
        self.updating.extend(0..n as u32);
        let lo = self.span.iter().copied().min().unwrap_or(u64::MAX) as f64;
        let hi = self.span.iter().copied().max().unwrap_or(0) as f64;
        let uniform = match self.comm() {
            Some(c) => {
                let [lo, neg_hi] = crate::comm::min_f64(c, [lo, -hi]);
                lo == -neg_hi
            }
            None => lo == hi,
        };
        if uniform {
            // One step for all: nothing to limit (a uniform flow).
            self.new_steps.clone_from(&self.span);
        } else {
            // The limiter's neighbours (the grid of the last step is gone
            // after a restore, or stale if the caller moved particles); the
            // sort may reorder the particles, and their steps with them (a
            // distributed run holds the ghosts meanwhile).
            self.rebuild_grid()?;
            let got = self.particle_dts(&mut dts);
            self.agreed(got)?;
            self.span.clear();
            self.span.extend(
                dts.iter()
                    .map(|&dt| timebins::ticks_for(len, dt).unwrap_or(1)),
            );
            self.updating.clear();
            self.updating
                .extend(self.owned().start as u32..self.owned().end as u32);
            self.limit_steps();
        }
        let p = &mut self.particles;
        for (&i, &s) in self.updating.iter().zip(&self.new_steps) {
            p.step_begin[i as usize] = 0;
            p.step_end[i as usize] = s;
        }
        self.drop_ghosts_keeping_steps();
        self.block = Some(block);
        self.dts = dts;
        let kicked = self.kick_active(&block, Kick::Open);
        self.agreed(kicked)
    }

    /// Each particle's own step: the Courant condition on its signal
    /// velocity and the limit on the fall of u (see `courant_dt`).
    fn particle_dts(&self, dts: &mut Vec<f64>) -> Result<()> {
        let p = &self.particles;
        let (cfl, evolves) = (self.config.cfl, self.config.eos.evolves_energy());
        in_pool(&self.pool, || {
            (0..p.len())
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .map(|i| particle_dt(p, i, cfl, evolves))
                .collect_into_vec(dts)
        });
        // Own particles only: a ghost's owner checks it.
        let owned = self.owned();
        if let Some(i) = dts[owned.clone()]
            .iter()
            .position(|dt| !(dt.is_finite() && *dt > 0.0))
            .map(|k| k + owned.start)
        {
            return Err(Error::InvalidValue {
                id: p.id[i],
                index: i,
                field: "dt",
                value: dts[i],
                expected: "finite and positive (no signal velocity sets its step: cold, \
                           static gas needs a fixed global dt)",
            });
        }
        Ok(())
    }

    /// The limiter over `self.updating` (their candidate steps in
    /// `self.span` at their own index, everybody else's current step
    /// length there too): the steps into `self.new_steps`, wake-up flags
    /// into `self.wake`.
    fn limit_steps(&mut self) {
        let n = self.particles.len();
        if self.wake.len() != n {
            self.wake = (0..n).map(|_| AtomicU64::new(NOT_WOKEN)).collect();
        }
        let Some(ratio) = self.config.max_step_ratio else {
            self.new_steps.clear();
            let span = &self.span;
            self.new_steps
                .extend(self.updating.iter().map(|&i| span[i as usize]));
            return;
        };
        let start = Instant::now();
        self.grid.build_full_links();
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
        // Rounds until no step changes: particles updated together limit
        // each other in chains (a cold particle two neighbours from a hot
        // one). Then the wake-ups, once, with the final steps (see
        // `timebins::wake_neighbours`). In one process a round after the
        // first walks only the listed particles near a step the last round
        // changed (the cells of those and the cells linked to them): the
        // others would find what they found before, as their neighbours'
        // steps are the same. A distributed run walks all, the ghosts'
        // steps changing with their owners'.
        let worklist = self.dist.is_none();
        let mut full_spans = true;
        for round in 0..=64 {
            if self.dist.is_some() {
                // The ghosts' steps as their owners have them this round.
                let mut span = std::mem::take(&mut self.span);
                self.ghost_values(&mut span);
                self.span = span;
            }
            // The whole list, or the listed particles near a change.
            let whole = round == 0 || !worklist;
            if !whole {
                self.retry_near_changed();
            }
            let (list, steps) = match whole {
                true => (&self.updating, &mut self.new_steps),
                false => (&self.retry, &mut self.retry_steps),
            };
            timebins::cell_spans(&self.grid, &self.span, list, &mut self.spans);
            let (p, grid, span, spans) = (&self.particles, &self.grid, &self.span, &self.spans);
            in_pool(&self.pool, || {
                timebins::limit(grid, &p.pos, &p.h, list, span, spans, ratio, steps)
            });
            if !whole {
                for (&j, &s) in self.retry_at.iter().zip(&self.retry_steps) {
                    self.new_steps[j as usize] = s;
                }
            }
            full_spans = whole;
            let mut changed = false;
            self.retry_changed.clear();
            for (&i, &s) in self.updating.iter().zip(&self.new_steps) {
                let old = &mut self.span[i as usize];
                if s != *old {
                    changed = true;
                    self.retry_changed.push(i);
                }
                *old = s;
            }
            if let Some(c) = self.comm() {
                changed = crate::comm::any(c, changed);
            }
            if !changed {
                break;
            }
        }
        if !full_spans {
            // The wake-ups read every listed particle's neighbourhood:
            // the spans of all, as the last round (which changed none)
            // would have had them with the whole list.
            timebins::cell_spans(&self.grid, &self.span, &self.updating, &mut self.spans);
        }
        let Some(block) = self.block else {
            // Opening a block: every particle is listed, nobody to wake.
            return;
        };
        let p = &self.particles;
        let listed = |b: usize| p.step_end[b] == block.tick;
        let (grid, span, spans, list, steps, wake, woke) = (
            &self.grid,
            &self.span,
            &self.spans,
            &self.updating,
            &self.new_steps,
            &self.wake,
            &self.woke,
        );
        in_pool(&self.pool, || {
            timebins::wake_neighbours(
                grid, &p.pos, &p.h, list, steps, span, spans, ratio, wake, woke, listed,
            )
        });
    }

    /// The listed particles (`self.updating`) in the cells of the
    /// particles whose step the last limiter round changed
    /// (`self.retry_changed`) or in cells linked to those: into
    /// `self.retry`, their places in the list into `self.retry_at`.
    fn retry_near_changed(&mut self) {
        let grid = &self.grid;
        let marks = &mut self.cell_mark;
        mark_neighbourhood(
            grid,
            &self.retry_changed,
            [1, 1],
            marks,
            &mut self.retry_cells,
        );
        self.retry.clear();
        self.retry_at.clear();
        for (j, &i) in self.updating.iter().enumerate() {
            if marks[grid.cell_of[i as usize] as usize] != 0 {
                self.retry.push(i);
                self.retry_at.push(j as u32);
            }
        }
    }

    /// The next step of every particle whose step ended now: its own
    /// criteria, no longer than the hierarchy allows from this tick, then
    /// the limiter.
    fn next_steps(&mut self, block: &Block) -> Result<()> {
        let p = &self.particles;
        let (cfl, evolves) = (self.config.cfl, self.config.eos.evolves_energy());
        let longest = timebins::longest_from(block.tick);
        // Every particle's step length, in parallel pieces (each a plain
        // loop, which vectorises).
        self.span.resize(p.len(), 0);
        let span = &mut self.span;
        in_pool(&self.pool, || {
            span.par_chunks_mut(BIN_PIECE)
                .zip(p.step_begin.par_chunks(BIN_PIECE))
                .zip(p.step_end.par_chunks(BIN_PIECE))
                .for_each(|((s, b), e)| {
                    for ((s, &b), &e) in s.iter_mut().zip(b).zip(e) {
                        *s = e - b;
                    }
                });
        });
        let mut bad = Ok(());
        for &i in &self.updating {
            let i = i as usize;
            let dt = particle_dt(p, i, cfl, evolves);
            let Some(s) = timebins::ticks_for(block.len, dt) else {
                bad = Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "dt",
                    value: dt,
                    expected: "finite, positive and at least 2^-40 of the block \
                               (a deeper hierarchy than the integer timeline holds)",
                });
                break;
            };
            self.span[i] = s.min(longest);
        }
        self.agreed(bad)?;
        self.limit_steps();
        if self.dist.is_some() {
            // Ghosts woken here are woken by their owners.
            self.send_wakes_home();
        }
        let p = &mut self.particles;
        for (j, &i) in self.updating.iter().enumerate() {
            let i = i as usize;
            p.step_begin[i] = block.tick;
            p.step_end[i] = block.tick + self.new_steps[j];
        }
        Ok(())
    }

    /// The particles the limiter flagged, in the middle of a step that
    /// would last too long next to a neighbour's new short one: their step
    /// is cut to end at the first tick of the time line of the longest step
    /// their wakers allow (`timebins::woken_end`), and the part of their
    /// opening half kick (and of the drift with it) for the time they will
    /// not run is taken back.
    fn wake_up(&mut self, block: &Block) {
        if !self.woke.swap(false, Ordering::Relaxed) {
            return;
        }
        // The pieces that hold a woken particle, found in parallel (few
        // do); then those pieces in index order.
        let wake = &mut self.wake;
        in_pool(&self.pool, || {
            wake.par_chunks_mut(BIN_PIECE)
                .map(|w| w.iter_mut().any(|c| *c.get_mut() != NOT_WOKEN))
                .collect_into_vec(&mut self.woken_pieces)
        });
        for j in 0..self.woken_pieces.len() {
            if !self.woken_pieces[j] {
                continue;
            }
            let first = j * BIN_PIECE;
            for i in first..(first + BIN_PIECE).min(self.particles.len()) {
                // Plain memory (the limiter is done): no atomic swap per
                // particle.
                let cap = std::mem::replace(self.wake[i].get_mut(), NOT_WOKEN);
                if cap == NOT_WOKEN {
                    continue;
                }
                let end = timebins::woken_end(block.tick, cap);
                if self.particles.step_end[i] > end {
                    self.cut_step(block, i, end);
                }
            }
        }
    }

    /// Ends particle i's step at tick `end` (before its planned end): the
    /// half kick it got for the part cut off, and the drift with it so far,
    /// are taken back, so it has run a kick-drift-kick step to `end`.
    fn cut_step(&mut self, block: &Block, i: usize, end: u64) {
        let p = &mut self.particles;
        let tick = block.tick_len();
        // Half the velocity change of the part of the step cut off.
        let back = 0.5 * (p.step_end[i] - end) as f64 * tick;
        let ran = (block.tick - p.step_begin[i]) as f64 * tick;
        for k in 0..D {
            let dv = p.acc[k][i].to_f64() * back;
            p.vel[k][i] = T::from_f64(p.vel[k][i].to_f64() - dv);
            let x = T::from_f64(p.pos[k][i].to_f64() - dv * ran);
            p.pos[k][i] = self.domain.wrap(k, x);
        }
        if self.config.eos.evolves_energy() {
            p.u[i] = T::from_f64(p.u[i].to_f64() - p.du_dt[i].to_f64() * back);
        }
        p.step_end[i] = end;
    }

    /// The next tick at which some particle's step ends (with bins).
    fn next_end(&self) -> u64 {
        let end = &self.particles.step_end;
        let mine = in_pool(&self.pool, || {
            end.par_iter()
                .with_min_len(MIN_LEN)
                .copied()
                .min()
                .unwrap_or(TICKS)
        });
        match self.comm() {
            // Ticks are below 2^53: exact as f64.
            Some(c) => crate::comm::min_f64(c, [mine as f64])[0] as u64,
            None => mine,
        }
    }

    /// The number of distinct step lengths in use (with bins).
    fn count_bins(&self, block: Option<&Block>) -> usize {
        let Some(_) = block else {
            return 1;
        };
        let p = &self.particles;
        let used = in_pool(&self.pool, || {
            (p.step_begin.par_iter(), p.step_end.par_iter())
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .map(|(b, e)| 1u64 << (63 - (e - b).max(1).leading_zeros()))
                .reduce(|| 0, |x, y| x | y)
        });
        let used = match self.comm() {
            Some(c) => crate::comm::gather_values(c, &[used])
                .iter()
                .fold(0, |all, r| all | r[0]),
            None => used,
        };
        used.count_ones() as usize
    }

    /// Drifts every particle from tick `from` to `to` (see `timebins::drift`).
    fn drift_bins(&mut self, block: &Block, from: u64, to: u64) {
        let (p, since_mid) = (&mut self.particles, &mut self.per_particle);
        let domain = &self.domain;
        in_pool(&self.pool, || {
            timebins::drift(block, from, to, domain, p, since_mid)
        });
    }

    /// The half kicks of the updated particles: closing their step (with
    /// the forces just computed) or opening the next one.
    fn kick_active(&mut self, block: &Block, kick: Kick) -> Result<()> {
        let p = &mut self.particles;
        let tick = block.tick_len();
        let evolves = self.config.eos.evolves_energy();
        let zero = T::splat(Default::default());
        for &i in &self.updating {
            let i = i as usize;
            let half = T::from_f64(0.5 * (p.step_end[i] - p.step_begin[i]) as f64 * tick);
            for k in 0..D {
                p.vel[k][i] += p.acc[k][i] * half;
            }
            if evolves {
                p.u[i] += p.du_dt[i] * half;
            }
            if kick == Kick::Close {
                // The particle is synchronised here: its predicted values
                // are its values.
                for k in 0..D {
                    p.vel_pred[k][i] = p.vel[k][i];
                }
                p.u_pred[i] = p.u[i];
            }
            let u = p.u[i];
            if !(u > zero && u.is_finite()) {
                return Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "u",
                    value: u.to_f64(),
                    expected: "positive after the kick (time step too large for the energy \
                               equation)",
                });
            }
        }
        Ok(())
    }

    /// The particles this step updates: with bins those whose step ends at
    /// the block's tick, otherwise all (after the sort: in its order).
    pub(super) fn select_updating(&mut self) {
        let owned = self.owned();
        let owned = owned.start as u32..owned.end as u32;
        self.updating.clear();
        match self.block {
            Some(b) => {
                // Eight at a time, each eight tested whole first (a
                // compare of vectors): most hold no particle whose step
                // ends now.
                const CHUNK: usize = 8;
                let end = &self.particles.step_end[owned.start as usize..owned.end as usize];
                for (j, c) in end.chunks(CHUNK).enumerate() {
                    if c.iter().fold(false, |any, &e| any | (e == b.tick)) {
                        let first = owned.start + (j * CHUNK) as u32;
                        extend_where(&mut self.updating, first, c.iter().map(|&e| e == b.tick));
                    }
                }
            }
            None => self.updating.extend(owned),
        }
        self.stats.active = match self.comm() {
            Some(c) => crate::comm::sum_u64(c, [self.updating.len() as u64])[0] as usize,
            None => self.updating.len(),
        };
        // Over all ranks: every rank takes the single process's passes.
        self.partial = self.stats.active < self.n_total();
    }

    /// With bins, the inactive particles near the updated ones (`self.ring`,
    /// in index order): those with an updated particle (owned or ghost)
    /// within reach, r < max(h_a, h_b) REACH_MARGIN with the drifted h
    /// (the margin for the updated h's iteration, as the links have it):
    /// the pairs the updated particles' forces will read. The cells of updated
    /// particles and the cells linked to them hold every such particle;
    /// each of theirs is then tested against the updated particles of
    /// those cells.
    pub(super) fn select_ring(&mut self) {
        let start = Instant::now();
        self.grid.build_full_links();
        let owned = self.owned();
        let grid = &self.grid;
        let cells = grid.cell_start.len();
        let p = &self.particles;
        let tick = self.block.map_or(u64::MAX, |b| b.tick);
        // The updated particles, own and ghosts (a ghost updated by its
        // owner marks its cell too: an owned particle next to it is in the
        // ring as in one process), listed by cell.
        let updated = &mut self.ring_updated;
        updated.clear();
        updated.extend_from_slice(&self.updating);
        updated.extend(
            (0..owned.start)
                .chain(owned.end..p.len())
                .filter(|&i| p.step_end[i] == tick)
                .map(|i| i as u32),
        );
        let cell_of = &grid.cell_of;
        // By the cells' places in memory: in one process the updated
        // particles come so already (in index order), and no sort is needed.
        let place = |i: u32| (grid.cell_start[cell_of[i as usize] as usize], i);
        if !updated.windows(2).all(|w| place(w[0]) < place(w[1])) {
            updated.sort_unstable_by_key(|&i| place(i));
        }
        let marks = &mut self.cell_mark;
        // The cells of updated particles (mark 1), then those linked to
        // them (mark 2): the candidates are their particles, found without
        // a scan of all.
        let marked = &mut self.ring_cells;
        mark_neighbourhood(grid, updated, [1, 2], marks, marked);
        // The cells' ranges are disjoint: by their starts, the candidates
        // come in index order.
        marked.sort_unstable_by_key(|&c| grid.cell_start[c as usize]);
        // Each kept unless updated.
        self.ring.clear();
        for &c in marked.iter() {
            let r = grid.range(c as usize);
            // (Empty for a ghost cell: its particles are not owned.)
            let from = r.start.max(owned.start);
            let own = from..r.end.min(owned.end).max(from);
            let inactive = p.step_end[own].iter().map(|&e| e != tick);
            extend_where(&mut self.ring, from as u32, inactive);
        }
        // Of these, those with an updated particle within reach. Each
        // test reads only positions, h and steps, so the set is the same
        // for any thread count and, with the ghosts, on any rank.
        // Per cell of updated particles: its span of them, and their
        // bounding box and largest h, so that a cell beyond reach of a
        // candidate is passed over whole.
        let spans = &mut self.cell_updated;
        spans.resize(cells, [0, 0, 0]);
        let boxes = &mut self.ring_boxes;
        boxes.clear();
        let mut j = 0;
        while j < updated.len() {
            let c = cell_of[updated[j] as usize];
            let from = j;
            let inf = T::from_f64(f64::INFINITY);
            let mut bx = ([inf; D], [-inf; D], T::splat(Default::default()));
            while j < updated.len() && cell_of[updated[j] as usize] == c {
                let a = updated[j] as usize;
                for k in 0..D {
                    bx.0[k] = bx.0[k].min(p.pos[k][a]);
                    bx.1[k] = bx.1[k].max(p.pos[k][a]);
                }
                bx.2 = bx.2.max(p.h[a]);
                j += 1;
            }
            spans[c as usize] = [from as u32, j as u32, boxes.len() as u32];
            boxes.push(bx);
        }
        let (marks, spans, updated, boxes) = (&*marks, &*spans, &*updated, &*boxes);
        let zero = T::splat(Default::default());
        // The updated particles' h may still grow in their iteration: as
        // far as the links serve it.
        let margin = T::from_f64(REACH_MARGIN);
        let near_updated = |b: usize| -> bool {
            let cell = cell_of[b] as usize;
            let own = (marks[cell] == 1).then_some((cell, 0u32));
            let links = grid.full(grid.occupied_pos[cell] as usize);
            let linked = links
                .iter()
                .filter(|l| marks[l.cell as usize] == 1)
                .map(|l| (l.cell as usize, l.image));
            let hb = p.h[b];
            own.into_iter().chain(linked).any(|(c, image)| {
                let shift = grid.shift(image);
                let [from, to, at] = spans[c];
                let (lo, hi, h_most) = &boxes[at as usize];
                // The gap from b to the box (shifted): no pair closer.
                let mut gap2 = zero;
                for k in 0..D {
                    let x = p.pos[k][b];
                    let g = (lo[k] + shift[k] - x).max(x - (hi[k] + shift[k])).max(zero);
                    gap2 += g * g;
                }
                let reach = h_most.max(hb) * margin;
                if gap2 >= reach * reach {
                    return false;
                }
                updated[from as usize..to as usize].iter().any(|&a| {
                    let a = a as usize;
                    let mut r2 = zero;
                    for k in 0..D {
                        let d = p.pos[k][b] - (p.pos[k][a] + shift[k]);
                        r2 += d * d;
                    }
                    let h = p.h[a].max(hb) * margin;
                    r2 < h * h
                })
            })
        };
        let keep = &mut self.ring_keep;
        keep.clear();
        keep.resize(self.ring.len(), false);
        let ring = &self.ring;
        in_pool(&self.pool, || {
            keep.par_iter_mut()
                .zip(ring.par_iter())
                .with_min_len(256)
                .for_each(|(k, &b)| *k = near_updated(b as usize));
        });
        let mut j = 0;
        self.ring.retain(|_| {
            j += 1;
            keep[j - 1]
        });
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
    }
}

/// Appends to `out` the indices from `first` on whose flag is set,
/// without a branch per index: each is written, and kept when its flag is
/// (updated and inactive particles alternate unpredictably near a shock).
fn extend_where(out: &mut Vec<u32>, first: u32, flags: impl ExactSizeIterator<Item = bool>) {
    let mut kept = out.len();
    out.resize(kept + flags.len(), 0);
    for (i, set) in (first..).zip(flags) {
        out[kept] = i;
        kept += set as usize;
    }
    out.truncate(kept);
}

/// Particles per piece of the time-bin driver's parallel scans over all
/// particles (a few microseconds of work each).
const BIN_PIECE: usize = 4096;

/// Which half kick of a step.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kick {
    /// At the end of the step, with its new forces.
    Close,
    /// At the start of the next step.
    Open,
}

/// Marks the cells of the particles of `list` with `mark[0]` and then the
/// cells linked to those with `mark[1]` (in `marks`, per cell, zero
/// elsewhere), listing each cell once in `cells` as it is marked. Needs
/// the grid's full links.
fn mark_neighbourhood<T: Real, const D: usize>(
    grid: &crate::grid::CellGrid<T, D>,
    list: &[u32],
    mark: [u8; 2],
    marks: &mut Vec<u8>,
    cells: &mut Vec<u32>,
) {
    marks.clear();
    marks.resize(grid.cell_start.len(), 0);
    cells.clear();
    for &i in list {
        let c = grid.cell_of[i as usize];
        if marks[c as usize] == 0 {
            marks[c as usize] = mark[0];
            cells.push(c);
        }
    }
    for k in 0..cells.len() {
        let c = cells[k] as usize;
        for l in grid.full(grid.occupied_pos[c] as usize) {
            let m = &mut marks[l.cell as usize];
            if *m == 0 {
                *m = mark[1];
                cells.push(l.cell);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{ic, Config, Simulation, TimeStepping};

    /// The ring is exactly the inactive particles with an updated one
    /// within max(h_a, h_b) REACH_MARGIN (nearest periodic image), found by brute force
    /// over every pair, for updated sets of several shapes on a grid left
    /// mid-block by a Sedov run.
    /// Whether b lies within `margin` max(h_a, h_b) of a (the nearest
    /// periodic image): the brute force the tests compare with.
    fn within(
        p: &crate::particles::Particles<f64, 2>,
        dom: &crate::domain::Domain<f64, 2>,
        a: usize,
        b: usize,
        margin: f64,
    ) -> bool {
        let mut r2 = 0.0;
        for k in 0..2 {
            let len = dom.hi[k] - dom.lo[k];
            let mut d = p.pos[k][b] - p.pos[k][a];
            if dom.periodic[k] {
                d -= len * (d / len).round();
            }
            r2 += d * d;
        }
        let h = p.h[a].max(p.h[b]) * margin;
        r2 < h * h
    }

    #[test]
    fn ring_is_the_inactive_particles_within_reach_of_updated_ones() {
        let s = ic::sedov::<f64, 2>(24, 1.0, 1.0, 5.0 / 3.0).unwrap();
        let mut cfg = Config::new(2, 5.0 / 3.0);
        cfg.timestep = TimeStepping::Bins;
        let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
        let mut partial_seen = false;
        for _ in 0..40 {
            sim.step().unwrap();
            if sim.block.is_some() && sim.partial {
                partial_seen = true;
                break;
            }
        }
        assert!(
            partial_seen,
            "the run left no block open after a partial step"
        );
        let tick = sim.block.unwrap().tick;
        let n = sim.particles.len();
        // After its step every particle ends its step after this tick.
        assert!(sim.particles.step_end.iter().all(|&e| e != tick));
        let dom = sim.domain;
        for pick in [3usize, 17, 101, n] {
            // Every pick-th particle, and (pick = n) one block of them.
            let chosen: Vec<u32> = if pick == n {
                (n as u32 / 3..n as u32 / 3 + 40).collect()
            } else {
                (0..n as u32).step_by(pick).collect()
            };
            let saved: Vec<u64> = chosen
                .iter()
                .map(|&i| sim.particles.step_end[i as usize])
                .collect();
            for &i in &chosen {
                sim.particles.step_end[i as usize] = tick;
            }
            sim.updating = chosen.clone();
            sim.select_ring();
            let p = &sim.particles;
            let near = |b: usize, a: usize| within(p, &dom, a, b, super::REACH_MARGIN);
            let expected: Vec<u32> = (0..n as u32)
                .filter(|&b| {
                    p.step_end[b as usize] != tick
                        && chosen.iter().any(|&a| near(b as usize, a as usize))
                })
                .collect();
            assert!(!expected.is_empty());
            assert_eq!(sim.ring, expected, "every {pick}-th particle updated");
            for (&i, &e) in chosen.iter().zip(&saved) {
                sim.particles.step_end[i as usize] = e;
            }
        }
    }

    /// The limiter's walk gives each listed particle its own span capped
    /// by `ratio_cap` of the shortest span within max(h_a, h_b) of it (a
    /// brute force over every pair), for spans that differ by up to 2^10
    /// between neighbours and lists from a few particles to all.
    #[test]
    fn limit_is_the_capped_shortest_neighbour_span() {
        let s = ic::sedov::<f64, 2>(24, 1.0, 1.0, 5.0 / 3.0).unwrap();
        let mut cfg = Config::new(2, 5.0 / 3.0);
        cfg.timestep = TimeStepping::Bins;
        let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
        for _ in 0..5 {
            sim.step().unwrap();
        }
        sim.grid.build_full_links();
        let (p, dom, n) = (&sim.particles, sim.domain, sim.particles.len());
        let near = |b: usize, a: usize| within(p, &dom, a, b, 1.0);
        let ratio = 4.0;
        for (seed, pick) in [(1u64, 1usize), (2, 7), (3, 61), (4, 1), (5, 13)] {
            // Spans 2^k ticks, k from a hash of the index: neighbours'
            // steps apart by factors 1 to 2^10.
            let span: Vec<u64> = (0..n as u64)
                .map(|i| {
                    let x = (i ^ seed).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 60;
                    1u64 << (20 + (x % 11))
                })
                .collect();
            let list: Vec<u32> = (0..n as u32).step_by(pick).collect();
            let mut spans = crate::timebins::CellSpans::default();
            crate::timebins::cell_spans(&sim.grid, &span, &list, &mut spans);
            let mut steps = Vec::new();
            crate::timebins::limit(
                &sim.grid, &p.pos, &p.h, &list, &span, &spans, ratio, &mut steps,
            );
            let mut capped = 0;
            for (&a, &got) in list.iter().zip(&steps) {
                let a = a as usize;
                let shortest = (0..n)
                    .filter(|&b| near(b, a))
                    .map(|b| span[b])
                    .min()
                    .unwrap();
                let want = span[a].min(crate::timebins::ratio_cap(shortest, ratio));
                assert_eq!(
                    got, want,
                    "particle {a}, seed {seed}, every {pick}-th listed"
                );
                capped += (want < span[a]) as usize;
            }
            assert!(
                capped > 0 && capped < list.len(),
                "{capped} of {} capped",
                list.len()
            );
        }
    }
}
