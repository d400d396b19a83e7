//! A simulation spread over ranks: domain decomposition along the Morton
//! curve, halos of whole cells, sums formed in the single-process order.
//! (docs/ARCHITECTURE.md, "Beyond one machine").

use crate::comm::Comm;
use crate::config::Config;
use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::real::Real;
use crate::simulation::Simulation;
use std::sync::Arc;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// A simulation over the ranks of `comm` (collective). Rank r passes
    /// its contiguous share of the particles, in the order a single
    /// process would be given them (ranks 0, 1, ... concatenated); every
    /// result is then the one `Simulation::new` gives with all of them.
    pub fn new_distributed(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        comm: Arc<dyn Comm>,
    ) -> Result<Self> {
        if comm.size() == 1 {
            return Self::new(particles, domain, config);
        }
        Err(Error::InvalidConfig {
            name: "ranks",
            value: comm.size().to_string(),
            reason: "distributed runs are being built".into(),
        })
    }

    /// [`Simulation::restore`] over the ranks of `comm` (collective), each
    /// with its contiguous share of the checkpoint's particles.
    pub fn restore_distributed(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        time: f64,
        steps: u64,
        next_dt: f64,
        comm: Arc<dyn Comm>,
    ) -> Result<Self> {
        if comm.size() == 1 {
            return Self::restore(particles, domain, config, time, steps, next_dt);
        }
        Err(Error::InvalidConfig {
            name: "ranks",
            value: comm.size().to_string(),
            reason: "distributed runs are being built".into(),
        })
    }

    /// The whole simulation on rank 0, as one process would hold it (the
    /// particles in its order, the time, steps and next step), for writing
    /// outputs with the single-process code; `None` on the other ranks.
    /// Collective in a distributed run.
    pub fn gathered(&self) -> Result<Option<Simulation<T, D>>> {
        let mut s = Self::restore(
            self.particles.clone(),
            self.domain,
            self.config.clone(),
            self.time,
            self.steps,
            self.next_dt,
        )?;
        s.updates = self.updates;
        s.stats = self.stats;
        Ok(Some(s))
    }
}
