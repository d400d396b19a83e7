//! The structure-of-arrays particle store.
//!
//! One `Vec` per field, all of the same length, kept in Morton order of the
//! particles' cells (see `morton`). `id` is stable: it survives every
//! reordering, so a caller can find its particles again.

use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::real::Real;

/// All per-particle state: primary (pos, vel, mass, u, h, id), derived
/// (rho, pressure, sound speed) and per-step (acceleration, du/dt, predicted
/// velocity and energy, signal velocity).
#[derive(Debug, Clone, PartialEq)]
pub struct Particles<T: Real, const D: usize> {
    /// Stable identifier chosen by the caller (or 0..n).
    pub id: Vec<u64>,
    /// Position r, one array per axis.
    pub pos: [Vec<T>; D],
    /// Velocity v.
    pub vel: [Vec<T>; D],
    /// Mass m.
    pub mass: Vec<T>,
    /// Specific internal energy u (the seed's e).
    pub u: Vec<T>,
    /// Smoothing length h: the kernel's support radius (W = 0 for r >= h).
    pub h: Vec<T>,
    /// Density rho (summation), or the integrated density (continuity option).
    pub rho: Vec<T>,
    /// Pressure P from the equation of state.
    pub pressure: Vec<T>,
    /// Sound speed c.
    pub sound_speed: Vec<T>,
    /// Acceleration a = dv/dt.
    pub acc: [Vec<T>; D],
    /// du/dt.
    pub du_dt: Vec<T>,
    /// d rho / dt from the continuity equation (always computed; used by the
    /// continuity option and to predict h).
    pub drho_dt: Vec<T>,
    /// Largest pairwise signal velocity seen by the particle (time step).
    pub v_sig: Vec<T>,
    /// Predicted velocity v_pred (seed DRIFT1).
    pub vel_pred: [Vec<T>; D],
    /// Predicted specific energy u_pred (seed DRIFT1).
    pub u_pred: Vec<T>,
    /// Density state integrated by the continuity option (unused otherwise).
    pub rho_state: Vec<T>,
    /// Viscosity alpha of the particle, evolved by the time-dependent
    /// viscosity (`Config::alpha_min`; unused otherwise).
    pub alpha: Vec<T>,
    /// div v of the last step, for the time-dependent viscosity's
    /// compression rate (`AlphaSource::CompressionRate`; unused otherwise).
    pub div_v: Vec<T>,
    /// The grad-h factor Omega = 1 + h/(d rho) d rho/dh (floored at 0.2)
    /// of the particle's last density (unused without grad-h).
    pub omega: Vec<T>,
    /// Viscosity strength of the particle's last force computation: alpha
    /// times the Balsara factor (unused without a switch).
    pub strength: Vec<T>,
    /// With time bins: the tick of the current block at which the
    /// particle's step began (see `timebins`; unused with a global step).
    pub step_begin: Vec<u64>,
    /// With time bins: the tick at which the particle's step ends.
    pub step_end: Vec<u64>,
}

/// The most particles a simulation holds: the engine, the cells and the
/// sort index particles with u32.
pub const MAX_PARTICLES: usize = u32::MAX as usize;

/// Refuses more particles than [`MAX_PARTICLES`].
pub fn check_count(n: usize) -> Result<()> {
    if n > MAX_PARTICLES {
        return Err(Error::InvalidConfig {
            name: "particles",
            value: n.to_string(),
            reason: format!("at most {MAX_PARTICLES} (particle indices are 32-bit)"),
        });
    }
    Ok(())
}

impl<T: Real, const D: usize> Particles<T, D> {
    /// `n` particles with every field zero and ids 0..n.
    pub fn zeros(n: usize) -> Self {
        let z = || vec![T::splat(Default::default()); n];
        Particles {
            id: (0..n as u64).collect(),
            pos: std::array::from_fn(|_| z()),
            vel: std::array::from_fn(|_| z()),
            mass: z(),
            u: z(),
            h: z(),
            rho: z(),
            pressure: z(),
            sound_speed: z(),
            acc: std::array::from_fn(|_| z()),
            du_dt: z(),
            drho_dt: z(),
            v_sig: z(),
            vel_pred: std::array::from_fn(|_| z()),
            u_pred: z(),
            rho_state: z(),
            alpha: z(),
            div_v: z(),
            omega: vec![T::from_f64(1.0); n],
            strength: z(),
            step_begin: vec![0; n],
            step_end: vec![0; n],
        }
    }

    /// Particles from the caller's primary arrays; `h` may be empty (it is
    /// then estimated from the density at the first step). Checks lengths.
    pub fn from_arrays(
        pos: [Vec<T>; D],
        vel: [Vec<T>; D],
        mass: Vec<T>,
        u: Vec<T>,
        h: Vec<T>,
    ) -> Result<Self> {
        check_dimension::<D>()?;
        let n = mass.len();
        if n == 0 {
            return Err(Error::Empty);
        }
        let check = |field: &'static str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(Error::LengthMismatch {
                    field,
                    expected: n,
                    found: len,
                })
            }
        };
        for k in 0..D {
            check(["x", "y", "z"][k], pos[k].len())?;
            check(["vx", "vy", "vz"][k], vel[k].len())?;
        }
        check("u", u.len())?;
        if !h.is_empty() {
            check("h", h.len())?;
        }
        let mut p = Self::zeros(n);
        p.pos = pos;
        p.vel = vel;
        p.mass = mass;
        p.u = u;
        if !h.is_empty() {
            p.h = h;
        }
        Ok(p)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.mass.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }

    /// Every floating-point field with its name, in a fixed order: the one
    /// list that reordering and checkpoints walk, so no field can be forgotten.
    pub fn real_fields_mut(&mut self) -> Vec<(&'static str, &mut Vec<T>)> {
        let mut f: Vec<(&'static str, &mut Vec<T>)> = Vec::with_capacity(15 + 4 * D);
        self.for_each_real_field(|name, field| f.push((name, field)));
        f
    }

    /// Calls `f` with every floating-point field and its name, in the
    /// order of [`Particles::real_fields_mut`] (without collecting them).
    pub fn for_each_real_field<'a>(&'a mut self, mut f: impl FnMut(&'static str, &'a mut Vec<T>)) {
        const POS: [&str; 3] = ["x", "y", "z"];
        const VEL: [&str; 3] = ["vx", "vy", "vz"];
        const ACC: [&str; 3] = ["ax", "ay", "az"];
        const VEL_PRED: [&str; 3] = ["vx_pred", "vy_pred", "vz_pred"];
        for (name, field) in POS.into_iter().zip(self.pos.iter_mut()) {
            f(name, field);
        }
        for (name, field) in VEL.into_iter().zip(self.vel.iter_mut()) {
            f(name, field);
        }
        for (name, field) in ACC.into_iter().zip(self.acc.iter_mut()) {
            f(name, field);
        }
        for (name, field) in VEL_PRED.into_iter().zip(self.vel_pred.iter_mut()) {
            f(name, field);
        }
        for (name, field) in [
            ("mass", &mut self.mass),
            ("u", &mut self.u),
            ("h", &mut self.h),
            ("rho", &mut self.rho),
            ("pressure", &mut self.pressure),
            ("sound_speed", &mut self.sound_speed),
            ("du_dt", &mut self.du_dt),
            ("drho_dt", &mut self.drho_dt),
            ("v_sig", &mut self.v_sig),
            ("u_pred", &mut self.u_pred),
            ("rho_state", &mut self.rho_state),
            ("alpha", &mut self.alpha),
            ("div_v", &mut self.div_v),
            ("omega", &mut self.omega),
            ("strength", &mut self.strength),
        ] {
            f(name, field);
        }
    }

    /// Applies the permutation `order` (new index i takes old index
    /// `order[i]`) to every field, with one gather per field through `scratch`.
    pub fn permute(&mut self, order: &[u32], scratch: &mut Vec<T>) {
        self.permute_with(order, scratch, &mut Vec::new());
    }

    /// [`Particles::permute`] with a scratch for the ids too, so that a
    /// caller who keeps both scratches allocates nothing.
    pub fn permute_with(&mut self, order: &[u32], scratch: &mut Vec<T>, id_scratch: &mut Vec<u64>) {
        debug_assert_eq!(order.len(), self.len());
        self.for_each_real_field(|_, field| gather(field, order, scratch));
        gather(&mut self.id, order, id_scratch);
        gather(&mut self.step_begin, order, id_scratch);
        gather(&mut self.step_end, order, id_scratch);
    }

    /// [`Particles::permute_with`] for an order given also as its runs
    /// ([`order_runs`]): when there are few (a sort after a few particles
    /// changed cell moves whole stretches by one place), each field is
    /// copied run by run, a memcpy each, instead of element by element.
    /// The fields in two halves of about equal bytes, in parallel (in the
    /// current rayon pool), each half with its own scratch.
    pub fn permute_runs(
        &mut self,
        order: &[u32],
        runs: &[Run],
        kept: &[bool],
        scratch: [&mut Vec<T>; 2],
        id_scratch: &mut Vec<u64>,
    ) {
        debug_assert_eq!(order.len(), self.len());
        let [scratch, second] = scratch;
        if !few_runs(runs, order.len()) {
            return self.permute_with(order, scratch, id_scratch);
        }
        let mut ids = [
            std::mem::take(&mut self.id),
            std::mem::take(&mut self.step_begin),
            std::mem::take(&mut self.step_end),
        ];
        let mut fields: [Option<&mut Vec<T>>; MAX_REAL_FIELDS] = std::array::from_fn(|_| None);
        let mut count = 0;
        self.for_each_real_field(|_, f| {
            fields[count] = Some(f);
            count += 1;
        });
        // The u64 fields go with the second half: it takes fewer real ones.
        let id_weight = ids.len() * std::mem::size_of::<u64>() / std::mem::size_of::<T>();
        let (first, rest) = fields[..count].split_at_mut(((count + id_weight) / 2).min(count));
        crate::parallel::join(
            || {
                for f in first.iter_mut().flatten() {
                    copy_runs(f, runs, kept, scratch);
                }
            },
            || {
                for f in rest.iter_mut().flatten() {
                    copy_runs(f, runs, kept, second);
                }
                for f in &mut ids {
                    copy_runs(f, runs, kept, id_scratch);
                }
            },
        );
        [self.id, self.step_begin, self.step_end] = ids;
    }

    /// Checks the primary state: finite positions and velocities, positive
    /// mass and u, positive h where given (`h_required`), and every
    /// coordinate inside the box on periodic axes.
    pub fn validate(&self, domain: &Domain<T, D>, h_required: bool) -> Result<()> {
        check_dimension::<D>()?;
        if self.is_empty() {
            return Err(Error::Empty);
        }
        check_count(self.len())?;
        // The fields are public: check that they agree before indexing them.
        let n = self.len();
        let mut lengths = vec![
            ("id", self.id.len()),
            ("u", self.u.len()),
            ("h", self.h.len()),
            ("rho", self.rho.len()),
            ("pressure", self.pressure.len()),
            ("sound_speed", self.sound_speed.len()),
            ("du_dt", self.du_dt.len()),
            ("drho_dt", self.drho_dt.len()),
            ("v_sig", self.v_sig.len()),
            ("u_pred", self.u_pred.len()),
            ("rho_state", self.rho_state.len()),
            ("alpha", self.alpha.len()),
            ("div_v", self.div_v.len()),
            ("omega", self.omega.len()),
            ("strength", self.strength.len()),
            ("step_begin", self.step_begin.len()),
            ("step_end", self.step_end.len()),
        ];
        for k in 0..D {
            lengths.push((["x", "y", "z"][k], self.pos[k].len()));
            lengths.push((["vx", "vy", "vz"][k], self.vel[k].len()));
            lengths.push((["ax", "ay", "az"][k], self.acc[k].len()));
            lengths.push((["vx_pred", "vy_pred", "vz_pred"][k], self.vel_pred[k].len()));
        }
        if let Some(&(field, found)) = lengths.iter().find(|&&(_, len)| len != n) {
            return Err(Error::LengthMismatch {
                field,
                expected: n,
                found,
            });
        }
        let bad =
            |i: usize, field: &'static str, v: T, expected: &'static str| Error::InvalidValue {
                id: self.id[i],
                index: i,
                field,
                value: v.to_f64(),
                expected,
            };
        let zero = T::splat(Default::default());
        for i in 0..self.len() {
            for k in 0..D {
                let x = self.pos[k][i];
                if !x.is_finite() {
                    return Err(bad(i, ["x", "y", "z"][k], x, "finite"));
                }
                if domain.periodic[k] && !(x >= domain.lo[k] && x < domain.hi[k]) {
                    return Err(Error::OutsideBox {
                        id: self.id[i],
                        index: i,
                        axis: k,
                        value: x.to_f64(),
                        lo: domain.lo[k].to_f64(),
                        hi: domain.hi[k].to_f64(),
                    });
                }
                let v = self.vel[k][i];
                if !v.is_finite() {
                    return Err(bad(i, ["vx", "vy", "vz"][k], v, "finite"));
                }
            }
            let m = self.mass[i];
            if !(m.is_finite() && m > zero) {
                return Err(bad(i, "mass", m, "finite and positive"));
            }
            let u = self.u[i];
            if !(u.is_finite() && u > zero) {
                return Err(bad(i, "u", u, "finite and positive"));
            }
            let h = self.h[i];
            if h_required && !(h.is_finite() && h > zero) {
                return Err(bad(i, "h", h, "finite and positive"));
            }
        }
        Ok(())
    }
}

/// Particles exist in 1, 2 or 3 dimensions only (field names, kernels and
/// Morton keys are defined for those).
fn check_dimension<const D: usize>() -> Result<()> {
    if (1..=3).contains(&D) {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            name: "dimension",
            value: D.to_string(),
            reason: "must be 1, 2 or 3".into(),
        })
    }
}

/// A run of an order: `len` destinations from `dst` take the sources
/// from `src` (order[dst + j] = src + j).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// The first destination.
    pub dst: u32,
    /// Its source.
    pub src: u32,
    /// Destinations in the run.
    pub len: u32,
}

/// Runs are copied run by run below one per this many particles.
const FEW_RUNS: usize = 16;

/// The most real fields a particle has ([`Particles::for_each_real_field`]:
/// four of D components and fifteen scalars).
const MAX_REAL_FIELDS: usize = 4 * 3 + 15;

/// The runs of `order`, in destination order, into `runs`. After a sort
/// that moved few particles the runs are long: past each entry, whole
/// pieces that continue its run are taken at once (one comparison of a
/// piece with the run's next sources, which compiles to a few vector
/// compares), the entries one at a time only where a run may end.
pub fn order_runs(order: &[u32], runs: &mut Vec<Run>) {
    const PIECE: usize = 16;
    runs.clear();
    let n = order.len();
    let mut i = 0;
    while i < n {
        let o = order[i];
        let r = match runs.last_mut() {
            Some(r) if r.src + r.len == o => r,
            _ => {
                runs.push(Run {
                    dst: i as u32,
                    src: o,
                    len: 0,
                });
                runs.last_mut().expect("just pushed")
            }
        };
        r.len += 1;
        i += 1;
        while i + PIECE <= n {
            let next = r.src + r.len;
            let piece = &order[i..i + PIECE];
            let continues = (0..PIECE as u32)
                .zip(piece)
                .fold(true, |ok, (k, &x)| ok & (x == next.wrapping_add(k)));
            if !continues {
                break;
            }
            r.len += PIECE as u32;
            i += PIECE;
        }
    }
}

/// Runs shorter than this go through the scratch in [`copy_runs`] (a
/// particle that changed cell is a run of one or a few).
const KEPT_LEN: u32 = 8;

/// Per run of `runs` (in destination order), whether [`copy_runs`] moves
/// it in place: the long runs that move, taken while their sources keep
/// the order of their destinations (the particles that kept their cell
/// do: a sort after a few changed cell shifts stretches of them by a few
/// places). Once per order, for all its fields.
pub fn kept_runs(runs: &[Run], kept: &mut Vec<bool>) {
    kept.clear();
    // Where the sources of the runs kept so far end.
    let mut end = 0;
    kept.extend(runs.iter().map(|r| {
        let keep = r.dst != r.src && r.len >= KEPT_LEN && r.src >= end;
        if keep {
            end = r.src + r.len;
        }
        keep
    }));
}

/// `field` permuted by the order whose runs are `runs`, in place, with
/// each long run copied once: the runs not kept (`kept`, from
/// [`kept_runs`]) are saved into `scratch` first; then the kept ones are
/// moved within the field, those moving down in destination order and
/// those moving up in reverse order, so that none overwrites a source
/// still to be read (their sources and destinations are in the same
/// order: a run's destination can only overlap its own source or that of
/// a run moved before it); then the saved ones are put in place. Runs
/// that stay where they are are not touched.
fn copy_runs<T: Copy>(field: &mut [T], runs: &[Run], kept: &[bool], scratch: &mut Vec<T>) {
    debug_assert_eq!(runs.len(), kept.len());
    let span = |r: &Run, at: u32| at as usize..(at + r.len) as usize;
    let saved = |(r, &k): &(&Run, &bool)| !k && r.dst != r.src;
    // The scratch keeps its length (at least what is saved): the callers
    // lend buffers of N (P/rho^2 of the force pass, the sort's keys) that
    // would otherwise be cleared to N again, a memset of every particle.
    let mut at = 0;
    for (r, _) in runs.iter().zip(kept).filter(saved) {
        let from = &field[span(r, r.src)];
        match scratch.get_mut(at..at + from.len()) {
            Some(to) => to.copy_from_slice(from),
            None => {
                scratch.truncate(at);
                scratch.extend_from_slice(from);
            }
        }
        at += from.len();
    }
    for (r, _) in runs.iter().zip(kept).filter(|&(r, &k)| k && r.dst < r.src) {
        field.copy_within(span(r, r.src), r.dst as usize);
    }
    for (r, _) in runs
        .iter()
        .zip(kept)
        .rev()
        .filter(|&(r, &k)| k && r.dst > r.src)
    {
        field.copy_within(span(r, r.src), r.dst as usize);
    }
    at = 0;
    for (r, _) in runs.iter().zip(kept).filter(saved) {
        let len = r.len as usize;
        field[span(r, r.dst)].copy_from_slice(&scratch[at..at + len]);
        at += len;
    }
}

/// `src` permuted by the order whose runs are `runs`, into `out`: a copy
/// per run.
fn permuted_into<T: Copy>(src: &[T], runs: &[Run], out: &mut Vec<T>) {
    out.clear();
    for r in runs {
        out.extend_from_slice(&src[r.src as usize..(r.src + r.len) as usize]);
    }
}

/// `out[i] = src[order[i]]`: a copy per run where `runs` (of `order`) are
/// few, else a parallel gather.
pub fn permuted<T: Copy + Send + Sync>(src: &[T], order: &[u32], runs: &[Run], out: &mut Vec<T>) {
    if few_runs(runs, order.len()) {
        permuted_into(src, runs, out);
    } else {
        gathered_into(src, order, out);
    }
}

/// `out[i] = src[order[i]]`, in parallel (in the current rayon pool;
/// element-wise, so the same for any split).
fn gathered_into<T: Copy + Send + Sync>(src: &[T], order: &[u32], out: &mut Vec<T>) {
    use rayon::prelude::*;
    order
        .par_iter()
        .with_min_len(4096)
        .map(|&o| src[o as usize])
        .collect_into_vec(out);
}

/// Whether `runs` are few enough for [`permuted_into`] to beat a gather.
fn few_runs(runs: &[Run], n: usize) -> bool {
    runs.len() * FEW_RUNS <= n
}

/// `field[i] = field[order[i]]` through a scratch buffer, in parallel (in
/// the current rayon pool; element-wise, so the same for any split).
fn gather<T: Copy + Send + Sync>(field: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    gathered_into(field, order, scratch);
    std::mem::swap(field, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An order that moves a few particles far (as a sort after a few
    /// changed cell does), and a shuffle: permuting run by run gives what
    /// the element-by-element gather gives, every field and the ids.
    #[test]
    fn permuting_by_runs_is_the_gather() {
        check::<f32, 1>();
        check::<f32, 2>();
        check::<f64, 3>();
    }

    /// [`permuting_by_runs_is_the_gather`] in one precision and dimension:
    /// every field its own values, so a field copied with another's runs
    /// or left out shows.
    fn check<T: Real, const D: usize>() {
        let n = 4096;
        let mut base = Particles::<T, D>::zeros(n);
        let mut field = 0;
        base.for_each_real_field(|_, f| {
            for (i, x) in f.iter_mut().enumerate() {
                *x = T::from_f64(i as f64 * 0.5 + 1.0 + 1e4 * field as f64);
            }
            field += 1;
        });
        for (i, id) in base.id.iter_mut().enumerate() {
            *id = 3 * i as u64 + 7;
        }
        for (i, (b, e)) in base
            .step_begin
            .iter_mut()
            .zip(&mut base.step_end)
            .enumerate()
        {
            (*b, *e) = (i as u64, 2 * i as u64 + 1);
        }
        let mut few: Vec<u32> = (0..n as u32).collect();
        // Particle 10 to place 3000, particle 2500 to place 7, 4000 to 4001.
        let moved = few.remove(10);
        few.insert(3000, moved);
        let moved = few.remove(2500);
        few.insert(7, moved);
        few.swap(4000, 4001);
        let mut shuffle: Vec<u32> = (0..n as u32).collect();
        let mut x = 12345u64;
        for i in (1..n).rev() {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            shuffle.swap(i, (x >> 33) as usize % (i + 1));
        }
        for (order, expect_few) in [(few, true), (shuffle, false)] {
            let mut runs = Vec::new();
            order_runs(&order, &mut runs);
            assert_eq!(few_runs(&runs, n), expect_few, "{} runs", runs.len());
            let total: u32 = runs.iter().map(|r| r.len).sum();
            assert_eq!(total as usize, n);
            let mut kept = Vec::new();
            kept_runs(&runs, &mut kept);
            let (mut a, mut b) = (base.clone(), base.clone());
            a.permute_with(&order, &mut Vec::new(), &mut Vec::new());
            b.permute_runs(
                &order,
                &runs,
                &kept,
                [&mut Vec::new(), &mut Vec::new()],
                &mut Vec::new(),
            );
            assert_eq!(a, b);
            // And the runs path itself, whatever their number.
            let mut c = base.clone();
            c.for_each_real_field(|_, f| copy_runs(f, &runs, &kept, &mut Vec::new()));
            copy_runs(&mut c.id, &runs, &kept, &mut Vec::new());
            copy_runs(&mut c.step_begin, &runs, &kept, &mut Vec::new());
            copy_runs(&mut c.step_end, &runs, &kept, &mut Vec::new());
            assert_eq!(a, c);
        }
    }

    /// The in-place copy of runs gives the gather's permutation for orders
    /// made of stretches moved up and down, long and short, crossing each
    /// other: those a sort after some particles changed cell makes, and
    /// worse.
    #[test]
    fn runs_moved_in_place_are_the_permutation() {
        let n = 3000usize;
        let base: Vec<u64> = (0..n as u64).map(|i| i * 7 + 1).collect();
        let mut x = 99u64;
        let mut next = |m: usize| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) as usize % m
        };
        for case in 0..300 {
            let mut order: Vec<u32> = (0..n as u32).collect();
            for _ in 0..1 + case % 12 {
                let len = 1 + next(if case % 3 == 0 { 400 } else { 20 });
                let from = next(n - len);
                let piece: Vec<u32> = order.drain(from..from + len).collect();
                let to = next(order.len() + 1);
                order.splice(to..to, piece);
            }
            let mut runs = Vec::new();
            order_runs(&order, &mut runs);
            let mut kept = Vec::new();
            kept_runs(&runs, &mut kept);
            let want: Vec<u64> = order.iter().map(|&o| base[o as usize]).collect();
            let mut got = base.clone();
            copy_runs(&mut got, &runs, &kept, &mut Vec::new());
            assert_eq!(got, want, "case {case}");
        }
    }

    /// The runs are the maximal runs of the order, found one entry at a
    /// time: for orders of every length around the pieces, with breaks at
    /// every place in and around them.
    #[test]
    fn order_runs_are_the_maximal_runs() {
        fn one_at_a_time(order: &[u32]) -> Vec<Run> {
            let mut runs: Vec<Run> = Vec::new();
            for (i, &o) in order.iter().enumerate() {
                match runs.last_mut() {
                    Some(r) if r.src + r.len == o => r.len += 1,
                    _ => runs.push(Run {
                        dst: i as u32,
                        src: o,
                        len: 1,
                    }),
                }
            }
            runs
        }
        let mut runs = Vec::new();
        for n in [0usize, 1, 2, 15, 16, 17, 31, 32, 33, 50, 100] {
            let identity: Vec<u32> = (0..n as u32).collect();
            let reversed: Vec<u32> = (0..n as u32).rev().collect();
            let mut orders = vec![identity.clone(), reversed];
            for a in 0..n {
                for b in [a + 1, a + 2, a + 17] {
                    if b < n {
                        let mut o = identity.clone();
                        o.swap(a, b);
                        orders.push(o);
                    }
                }
            }
            for o in &orders {
                order_runs(o, &mut runs);
                assert_eq!(runs, one_at_a_time(o), "order {o:?}");
            }
        }
    }
}
