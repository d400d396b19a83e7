//! The simulation: particles, box, configuration and time, advanced by the
//! seed's leapfrog (SEED-NOTES.md, "Leapfrog"):
//!
//!   DRIFT1(dt/2)  r += v dt/2; v_pred = v + a dt/2; u_pred = u + du/dt dt/2
//!   CALCFORCES    Morton sort + cell grid, density and h, EOS, forces
//!   KICK(dt)      v += a dt; u += du/dt dt
//!   DRIFT2(dt/2)  r += v dt/2
//!
//! and the next dt from the Courant condition on the signal velocity.
//!
//! This file holds the `Simulation` type and its fields, `Diagnostics` and
//! `StepStats`, the construction (`new`, `restore`, the start state and
//! the first forces) and the small public surface; one impl block per
//! concept in the other files:
//!
//! - `global_step.rs`: `step`, `step_to`, `run_until` and the global
//!   leapfrog (drift, kick, drift; the Courant dt)
//! - `bins.rs`: the time-bin driver (blocks, the limiter, wake-ups)
//! - `forces.rs`: CALCFORCES (EOS, Omega, the force pass)
//! - `h_solve.rs`: the density and the h iteration
//! - `neighbours.rs`: the checks on h, the cell grid's rebuild and relink
//! - `switch.rs`: the viscosity switches
//! - `passes.rs`: how a pair pass runs (lanes or scalar, symmetric or gather)
//! - `diagnostics.rs`: the diagnostics and the NaN canary
//! - `pool.rs`: the thread pools
//! - `distributed.rs`: a simulation spread over ranks

use crate::config::{Config, DensityMethod};
use crate::domain::Domain;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::grid::CellGrid;
use crate::kernel::unit_ball_volume;
use crate::particles::Particles;
use crate::real::Real;
use crate::timebins::Block;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64};

use h_solve::density_slots;
use pool::{thread_pool, Pool};

/// Particles per rayon task in the per-particle loops: element-wise, so the
/// result is the same for any split; large enough to pay for the task.
const MIN_LEN: usize = 4096;

/// A step with bins that updates more than 1 / `SYMMETRIC_SHARE` of the
/// particles runs the symmetric passes over everybody (each pair once)
/// rather than gathers over the updated ones and their ring.
const SYMMETRIC_SHARE: usize = 2;

/// Conserved quantities and energies at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics<const D: usize> {
    /// Time.
    pub time: f64,
    /// The step that led here (0 at start).
    pub dt: f64,
    /// Total mass.
    pub mass: f64,
    /// Total momentum sum m v.
    pub momentum: [f64; D],
    /// Sum m |v| (the scale of momentum round-off).
    pub momentum_scale: f64,
    /// Kinetic energy sum m v^2 / 2.
    pub kinetic: f64,
    /// Thermal energy sum m u.
    pub thermal: f64,
    /// Kinetic plus thermal.
    pub total: f64,
}

/// Counters of the last force computation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    /// Newton iterations of the h solve (passes over unconverged particles).
    pub h_iterations: usize,
    /// Times the cell links had to be rebuilt because an h outgrew its cell's reach.
    pub regrids: usize,
    /// Mean number of neighbours inside each particle's support (self included).
    pub mean_neighbours: f64,
    /// Seconds spent on the neighbour structure (grid plan, Morton sort, cells).
    pub time_neighbours: f64,
    /// Seconds in the density passes and the h iteration.
    pub time_density: f64,
    /// Seconds in the equation of state and the force pass.
    pub time_force: f64,
    /// Seconds in the rest of the step (drift, kick, time step, diagnostics).
    pub time_other: f64,
    /// Particles updated (density, forces, kick) in the step: all of them
    /// with a global step, the active ones with bins.
    pub active: usize,
    /// With bins: the number of distinct step lengths in use after the step
    /// (1 with a global step).
    pub bins: usize,
    /// Lane use of the density passes (and the h iteration's) on the lane
    /// engine (zero on the scalar path).
    pub lanes_density: crate::engine::LaneUse,
    /// Lane use of the force pass on the lane engine.
    pub lanes_force: crate::engine::LaneUse,
}

/// A running SPH simulation.
pub struct Simulation<T: Real, const D: usize> {
    /// The particle state (in Morton order; use `id` to find a particle).
    pub particles: Particles<T, D>,
    /// The box.
    pub domain: Domain<T, D>,
    /// Parameters.
    pub config: Config,
    /// Current time.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// The time step the next `step` will take (before clipping to an end time).
    pub next_dt: f64,
    /// Counters of the last force computation.
    pub stats: StepStats,
    /// Particle-updates so far: the sum over steps of the particles whose
    /// density and force were computed (N per global step).
    pub updates: u64,
    /// With bins, the block of time the particles' steps are counted in;
    /// None where every particle is synchronised (between blocks, and
    /// always with a global step). After `restore`, set it with
    /// [`Simulation::set_block`], which checks it.
    pub block: Option<Block>,
    /// An external acceleration per particle, indexed by id, added to the
    /// SPH acceleration at every force computation (None: none); set with
    /// [`Simulation::set_external_acceleration`].
    external: Option<[Vec<T>; D]>,
    grid: CellGrid<T, D>,
    scratch: Vec<T>,
    density_out: Vec<Vec<T>>,
    force_out: Vec<Vec<T>>,
    active: Vec<u32>,
    bracket: Vec<(T, T)>,
    engine: Engine<T>,
    pool: Pool,
    /// Per active particle: the next h (NaN when converged).
    newton: Vec<T>,
    /// A sample of h, for the typical h that sizes the cells.
    h_sample: Vec<f64>,
    /// The last typical h `check_h` selected (0: none yet).
    last_typical: f64,
    /// 1/h per particle for the passes (see `Force::with_derived`).
    h_inv: Vec<T>,
    /// The particles updated in this step (all, or the active ones).
    updating: Vec<u32>,
    /// Whether some particles are not updated in this step (bins).
    partial: bool,
    /// Per particle, its step length (the limiter's input).
    span: Vec<u64>,
    /// Scratch of one value per particle (the new Omega; the drift's time
    /// from the middle of each particle's step).
    per_particle: Vec<T>,
    /// With bins, the inactive particles whose density is refreshed.
    ring: Vec<u32>,
    /// The updated particles' h when this step's ring was chosen (aligned
    /// with `updating`; empty when no ring was chosen this step): whether
    /// the ring still holds every neighbour their forces read.
    ring_h: Vec<T>,
    /// Per cell, a mark (scratch of `select_ring` and
    /// `retry_near_changed`).
    cell_mark: Vec<u8>,
    /// The limiter's later rounds: the listed particles whose step the
    /// last round changed, those near them (and their places in the
    /// list), their steps, the cells marked to find them.
    retry_changed: Vec<u32>,
    retry: Vec<u32>,
    retry_at: Vec<u32>,
    retry_steps: Vec<u64>,
    retry_cells: Vec<u32>,
    /// The cells `select_ring` marked.
    ring_cells: Vec<u32>,
    /// Per candidate of the ring, whether it is kept (scratch of
    /// `select_ring`).
    ring_keep: Vec<bool>,
    /// The updated particles (owned and ghosts) by cell; per cell its
    /// span of them and the index of their box; the boxes (lower and upper
    /// corner, largest h). Scratch of `select_ring`.
    ring_updated: Vec<u32>,
    cell_updated: Vec<[u32; 3]>,
    ring_boxes: Vec<([T; D], [T; D], T)>,
    /// Per particle, its own step (scratch of `open_block`).
    dts: Vec<f64>,
    /// The (shortest, longest) spans of the cells and neighbourhoods the
    /// limiter looks at.
    spans: crate::timebins::CellSpans,
    /// Whether the limiter woke any particle up.
    woke: AtomicBool,
    /// Per piece of `BIN_PIECE` particles, whether it holds a particle
    /// the limiter woke (scratch of `wake_up`).
    woken_pieces: Vec<bool>,
    /// The units of the last diagnostics' sums (`diagnostics_and_canary`
    /// tries them first; `i32::MIN`: none yet).
    diag_units: [AtomicI32; 7],
    /// Per particle, the longest step a waker allows it (the limiter's
    /// wake-ups; `timebins::NOT_WOKEN` if none).
    wake: Vec<AtomicU64>,
    /// Per updated particle, its next step (the limiter's output).
    new_steps: Vec<u64>,
    /// Per updated particle, values of the viscosity switch.
    switched: Vec<(T, T, T)>,
    /// In a distributed run, the ranks and this rank's share.
    dist: Option<distributed::Dist>,
}

mod bins;
mod compiled;
mod diagnostics;
mod distributed;
mod forces;
mod global_step;
mod h_solve;
mod neighbours;
mod passes;
mod pool;
mod switch;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// Checks the input, estimates h where all h are zero, and computes the
    /// forces at t = 0 (the seed's DRIFT1(0); CALCFORCES()).
    pub fn new(particles: Particles<T, D>, domain: Domain<T, D>, config: Config) -> Result<Self> {
        compiled::new(particles, domain, config, None)
    }

    /// The body of [`Simulation::new`], which [`compiled`] compiles once
    /// for every instance.
    fn new_here(particles: Particles<T, D>, domain: Domain<T, D>, config: Config) -> Result<Self> {
        if !(1..=3).contains(&D) {
            return Err(Error::InvalidConfig {
                name: "dimension",
                value: D.to_string(),
                reason: "must be 1, 2 or 3".into(),
            });
        }
        config.validate()?;
        check_config_dim::<D>(&config)?;
        let pool = thread_pool(&config)?;
        let zero = T::splat(Default::default());
        let estimate_h = particles.h.iter().all(|&h| h == zero);
        particles.validate(&domain, !estimate_h)?;
        let mut sim = Self::assemble(particles, domain, config, 0.0, 0, 0.0, pool);
        if estimate_h {
            sim.estimate_h()?;
        }
        sim.start_state();
        sim.first_forces()?;
        sim.next_dt = sim.courant_dt()?;
        Ok(sim)
    }

    /// The predicted values and the viscosity at the start of a run.
    fn start_state(&mut self) {
        let sim = self;
        let p = &mut sim.particles;
        p.rho_state.clone_from(&p.rho);
        for k in 0..D {
            p.vel_pred[k].clone_from(&p.vel[k]);
        }
        p.u_pred.clone_from(&p.u);
        if sim.config.alpha_min.is_some() {
            // The time-dependent viscosity starts at alpha_min: the first
            // converging steps raise it where a shock forms (decaying from
            // alpha_max instead damps every other flow for ~1/DECAY
            // sound-crossing times of h).
            let a = T::from_f64(sim.config.alpha_min.unwrap_or(sim.config.alpha));
            p.alpha.iter_mut().for_each(|x| *x = a);
        }
    }

    /// The forces at t = 0 (the continuity option starts from the
    /// summation density).
    fn first_forces(&mut self) -> Result<()> {
        let sim = self;
        if sim.config.density == DensityMethod::Continuity {
            // The continuity option starts from the summation density.
            sim.config.density = DensityMethod::Summation;
            sim.calc_forces(0.0)?;
            sim.config.density = DensityMethod::Continuity;
            let p = &mut sim.particles;
            p.rho_state.clone_from(&p.rho);
        } else {
            sim.calc_forces(0.0)?;
        }
        Ok(())
    }

    /// A first h for every particle from the mean number density of the box
    /// (periodic) or of the particles' bounding box (open axes).
    fn estimate_h(&mut self) -> Result<()> {
        let p = &self.particles;
        let n = self.n_total() as f64;
        let mut volume = 1.0;
        for k in 0..D {
            let len = if self.domain.periodic[k] {
                self.domain.length(k).to_f64()
            } else {
                let (mut mn, mut mx) = p.pos[k]
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x.to_f64()), b.max(x.to_f64()))
                    });
                if let Some(c) = self.comm() {
                    [mn, mx] = [
                        crate::comm::min_f64(c, [mn])[0],
                        crate::comm::max_f64(c, [mx])[0],
                    ];
                }
                (mx - mn) * (n / (n - 1.0).max(1.0))
            };
            volume *= len;
        }
        let h = (self.config.neighbours * volume / (n * unit_ball_volume(D))).powf(1.0 / D as f64);
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::InvalidConfig {
                name: "h",
                value: h.to_string(),
                reason: "cannot estimate h: the particles span no volume; give h explicitly".into(),
            });
        }
        let h = T::from_f64(h);
        self.particles.h.iter_mut().for_each(|x| *x = h);
        Ok(())
    }

    /// Sets (or with None removes) an external acceleration: one value
    /// per particle and axis, indexed by particle id (so the ids must be
    /// 0..n), added to the SPH acceleration from now on, including the
    /// accelerations the next step starts from. It is not part of a
    /// checkpoint. Refused mid-block (bins), where the particles' current
    /// accelerations belong to different times. In a distributed run it
    /// is collective: every rank passes the whole run's values (n the
    /// particles of all ranks).
    pub fn set_external_acceleration(&mut self, acc: Option<[Vec<T>; D]>) -> Result<()> {
        let checked = self.check_external_acceleration(&acc);
        self.agreed(checked)?;
        // The current accelerations trade the old external part for the new.
        let p = &mut self.particles;
        for i in 0..p.len() {
            let id = p.id[i] as usize;
            for k in 0..D {
                let old = self
                    .external
                    .as_ref()
                    .map_or(T::splat(Default::default()), |e| e[k][id]);
                let new = acc
                    .as_ref()
                    .map_or(T::splat(Default::default()), |e| e[k][id]);
                p.acc[k][i] = p.acc[k][i] - old + new;
            }
        }
        self.external = acc;
        Ok(())
    }

    /// The checks of `set_external_acceleration` on this rank.
    fn check_external_acceleration(&self, acc: &Option<[Vec<T>; D]>) -> Result<()> {
        if let Some(b) = self.block {
            return Err(Error::InvalidConfig {
                name: "external acceleration",
                value: format!("at t = {} inside the block from t = {}", self.time, b.start),
                reason: "set it between blocks, where every particle is synchronised".into(),
            });
        }
        let n = self.n_total();
        if let Some(a) = acc {
            for k in 0..D {
                if a[k].len() != n {
                    return Err(Error::LengthMismatch {
                        field: ["external ax", "external ay", "external az"][k],
                        expected: n,
                        found: a[k].len(),
                    });
                }
                if let Some(i) = a[k].iter().position(|x| !x.to_f64().is_finite()) {
                    return Err(Error::InvalidValue {
                        id: i as u64,
                        index: self
                            .particles
                            .id
                            .iter()
                            .position(|&id| id == i as u64)
                            .unwrap_or(i),
                        field: ["external ax", "external ay", "external az"][k],
                        value: a[k][i].to_f64(),
                        expected: "finite",
                    });
                }
            }
            let p = &self.particles;
            if let Some(i) = (0..p.len()).find(|&i| p.id[i] >= n as u64) {
                return Err(Error::InvalidValue {
                    id: p.id[i],
                    index: i,
                    field: "id",
                    value: p.id[i] as f64,
                    expected: "below the number of particles (an external acceleration is \
                               indexed by id)",
                });
            }
        }
        Ok(())
    }

    /// The external acceleration, indexed by id (see
    /// [`Simulation::set_external_acceleration`]).
    pub fn external_acceleration(&self) -> Option<&[Vec<T>; D]> {
        self.external.as_ref()
    }

    /// The seed's interpolation of `field` (one value per particle, current
    /// order) at every particle: A_a and grad A_a (see `interpolate::at_particles`).
    pub fn interpolate(&self, field: &[T]) -> Result<(Vec<T>, [Vec<T>; D])> {
        if self.dist.is_some() {
            return Err(Error::InvalidConfig {
                name: "interpolate",
                value: "distributed".into(),
                reason: "interpolate the gathered simulation (`gathered`) instead".into(),
            });
        }
        crate::interpolate::at_particles(&self.particles, &self.domain, field)
    }

    /// The current cell grid (valid after a step).
    pub fn grid(&self) -> &CellGrid<T, D> {
        &self.grid
    }
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// Rebuilds a simulation from checkpointed state without recomputing
    /// anything: the next `step` continues exactly as the original run would
    /// have (the grid and scratch buffers are rebuilt inside every step).
    pub fn restore(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        time: f64,
        steps: u64,
        next_dt: f64,
    ) -> Result<Self> {
        config.validate()?;
        check_config_dim::<D>(&config)?;
        particles.validate(&domain, true)?;
        if !(time.is_finite() && next_dt.is_finite() && next_dt > 0.0) {
            return Err(Error::InvalidConfig {
                name: "checkpoint time",
                value: format!("t = {time}, dt = {next_dt}"),
                reason: "time must be finite and the next dt finite and positive".into(),
            });
        }
        let pool = thread_pool(&config)?;
        Ok(Self::assemble(
            particles, domain, config, time, steps, next_dt, pool,
        ))
    }
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// The simulation struct with empty scratch buffers (they are sized at
    /// the first step): the one place that lists the fields.
    fn assemble(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        time: f64,
        steps: u64,
        next_dt: f64,
        pool: Pool,
    ) -> Self {
        let density_slots = density_slots::<D>(&config);
        Simulation {
            particles,
            domain,
            config,
            time,
            steps,
            next_dt,
            stats: StepStats::default(),
            grid: CellGrid::new(1),
            scratch: Vec::new(),
            density_out: vec![Vec::new(); density_slots],
            force_out: vec![Vec::new(); D + 3],
            active: Vec::new(),
            bracket: Vec::new(),
            engine: Engine::new(),
            pool,
            newton: Vec::new(),
            h_sample: Vec::new(),
            last_typical: 0.0,
            h_inv: Vec::new(),
            updating: Vec::new(),
            partial: false,
            span: Vec::new(),
            spans: Default::default(),
            dts: Vec::new(),
            ring: Vec::new(),
            ring_h: Vec::new(),
            cell_mark: Vec::new(),
            retry_changed: Vec::new(),
            retry: Vec::new(),
            retry_at: Vec::new(),
            retry_steps: Vec::new(),
            retry_cells: Vec::new(),
            ring_cells: Vec::new(),
            ring_keep: Vec::new(),
            ring_updated: Vec::new(),
            cell_updated: Vec::new(),
            ring_boxes: Vec::new(),
            per_particle: Vec::new(),
            wake: Vec::new(),
            woke: AtomicBool::new(false),
            woken_pieces: Vec::new(),
            diag_units: std::array::from_fn(|_| AtomicI32::new(i32::MIN)),
            new_steps: Vec::new(),
            switched: Vec::new(),
            external: None,
            updates: 0,
            block: None,
            dist: None,
        }
    }
}

/// A config made for another dimension (`Config::new(dim, ..)`) would
/// silently give that dimension's neighbour target.
fn check_config_dim<const D: usize>(config: &Config) -> Result<()> {
    if config.dim != D {
        return Err(Error::InvalidConfig {
            name: "Config::dim",
            value: config.dim.to_string(),
            reason: format!(
                "the config was made for {} dimensions but the simulation is {D}-dimensional \
                 (use Config::new({D}, gamma))",
                config.dim
            ),
        });
    }
    Ok(())
}
