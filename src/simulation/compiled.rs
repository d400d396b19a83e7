//! The entry points that reach the passes, compiled once, in this crate,
//! for the six instances a simulation can be (f32 and f64 in 1, 2 and 3
//! dimensions).
//!
//! Rust compiles a generic function in every crate that calls it with
//! concrete types (release builds share no instances across crates), and
//! the step is the whole generic engine: three kernels, three interactions,
//! the lane and scalar passes. Called from the command line, the C and
//! Python layer and every test binary, it was optimised once per crate:
//! most of the build. So [`Simulation::new`], [`Simulation::step`] and
//! [`Simulation::step_to`] are thin generic wrappers that hand the
//! simulation to a non-generic function here as `&mut dyn Any`; it finds
//! the concrete instance and runs the body. The bodies are then compiled
//! here only, and every other crate links to them. The cost is one type
//! comparison per call; the numbers are the same code's.
//!
//! The library's own unit tests (`cfg(test)`, a crate of their own) call
//! the bodies directly: routed, their build would compile all six
//! instances a second time for tests that step none of them. Every
//! integration test goes through the routing.

#[cfg(not(test))]
use std::any::Any;
use std::sync::Arc;

use super::{Diagnostics, Simulation};
use crate::comm::Comm;
use crate::config::Config;
use crate::domain::Domain;
#[cfg(not(test))]
use crate::error::Error;
use crate::error::Result;
use crate::particles::Particles;
use crate::real::Real;

/// Calls `$body!(T, D)` for each of the six instances.
#[cfg(not(test))]
macro_rules! each_instance {
    ($body:ident) => {
        $body!(f32, 1);
        $body!(f32, 2);
        $body!(f32, 3);
        $body!(f64, 1);
        $body!(f64, 2);
        $body!(f64, 3);
    };
}

/// The error for a simulation of another precision or dimension (only
/// f32 and f64 in 1 to 3 dimensions exist).
#[cfg(not(test))]
fn not_an_instance<T: Real, const D: usize>() -> Error {
    Error::InvalidConfig {
        name: "dimension",
        value: format!("{} in {D}D", T::NAME),
        reason: "a simulation is f32 or f64 in 1, 2 or 3 dimensions".into(),
    }
}

/// [`Simulation::new`] (`comm` None) or [`Simulation::new_distributed`]
/// over more than one rank.
pub(super) fn new<T: Real, const D: usize>(
    particles: Particles<T, D>,
    domain: Domain<T, D>,
    config: Config,
    comm: Option<Arc<dyn Comm>>,
) -> Result<Simulation<T, D>> {
    #[cfg(test)]
    return match comm {
        None => Simulation::new_here(particles, domain, config),
        Some(c) => Simulation::new_on_ranks(particles, domain, config, c),
    };
    #[cfg(not(test))]
    {
        let mut args = Some((particles, domain, config, comm));
        let mut out: Option<Result<Simulation<T, D>>> = None;
        new_any(&mut args, &mut out);
        out.unwrap_or_else(|| Err(not_an_instance::<T, D>()))
    }
}

/// Takes the arguments out of `args` (an `Option` of the tuple of
/// [`new`]) and puts the result into `out`, for the instance they belong
/// to; leaves `out` as it is for no instance.
#[cfg(not(test))]
#[inline(never)]
fn new_any(args: &mut dyn Any, out: &mut dyn Any) {
    macro_rules! try_instance {
        ($t:ty, $d:literal) => {{
            type Args = Option<(
                Particles<$t, $d>,
                Domain<$t, $d>,
                Config,
                Option<Arc<dyn Comm>>,
            )>;
            if let Some(args) = args.downcast_mut::<Args>() {
                let (particles, domain, config, comm) =
                    args.take().expect("the arguments are taken once");
                let made = match comm {
                    None => Simulation::<$t, $d>::new_here(particles, domain, config),
                    Some(c) => Simulation::<$t, $d>::new_on_ranks(particles, domain, config, c),
                };
                if let Some(out) = out.downcast_mut::<Option<Result<Simulation<$t, $d>>>>() {
                    *out = Some(made);
                }
                return;
            }
        }};
    }
    each_instance!(try_instance);
}

/// [`Simulation::step_to`] (`Some(t_max)`) or [`Simulation::step`].
pub(super) fn step<T: Real, const D: usize>(
    sim: &mut Simulation<T, D>,
    t_max: Option<f64>,
) -> Result<Diagnostics<D>> {
    #[cfg(test)]
    return sim.step_here(t_max);
    #[cfg(not(test))]
    {
        let mut out: Option<Result<Diagnostics<D>>> = None;
        step_any(sim, t_max, &mut out);
        out.unwrap_or_else(|| Err(not_an_instance::<T, D>()))
    }
}

/// Steps `sim` (a [`Simulation`]) and puts the result into `out`; leaves
/// `out` as it is for no instance.
#[cfg(not(test))]
#[inline(never)]
fn step_any(sim: &mut dyn Any, t_max: Option<f64>, out: &mut dyn Any) {
    macro_rules! try_instance {
        ($t:ty, $d:literal) => {
            if let Some(sim) = sim.downcast_mut::<Simulation<$t, $d>>() {
                let stepped = sim.step_here(t_max);
                if let Some(out) = out.downcast_mut::<Option<Result<Diagnostics<$d>>>>() {
                    *out = Some(stepped);
                }
                return;
            }
        };
    }
    each_instance!(try_instance);
}
