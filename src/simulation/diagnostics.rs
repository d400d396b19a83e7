//! Diagnostics and the NaN canary: the conserved quantities of the state
//! (exact integer sums, the same bits for any order or number of ranks),
//! and the cheap per-step watch for NaN and infinity that names the first
//! bad value. Together because one pass over the particles serves both.

use rayon::prelude::*;

use super::pool::in_pool;
use super::{Diagnostics, Simulation, MIN_LEN};
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::real::Real;
use crate::sums::{FixedSum, LaneParts, SumLanes, FLUSH, SUM_LANES};
use std::sync::atomic::Ordering;

/// Particles per chunk of [`sum_chunks`].
const CHUNK: usize = FLUSH as usize;

/// The fields the diagnostics and the canary read, for the `CHUNK`
/// particles of one chunk: sliced once per chunk, so the loop over its
/// lanes indexes arrays of known length (no bounds check, no reload of a
/// field's place per lane).
struct ChunkFields<'a, T, const D: usize> {
    mass: &'a [T; CHUNK],
    vel: [&'a [T; CHUNK]; D],
    u: &'a [T; CHUNK],
    h: &'a [T; CHUNK],
    rho: &'a [T; CHUNK],
    pos: [&'a [T; CHUNK]; D],
}

impl<'a, T: Real, const D: usize> ChunkFields<'a, T, D> {
    /// The chunk of particles `i..i + CHUNK`.
    #[inline(always)]
    fn at(i: usize, p: &'a Particles<T, D>, vel: &'a [Vec<T>; D], u: &'a [T]) -> Self {
        let at =
            |f: &'a [T]| -> &'a [T; CHUNK] { f[i..i + CHUNK].try_into().expect("a chunk's worth") };
        ChunkFields {
            mass: at(&p.mass),
            vel: std::array::from_fn(|k| at(&vel[k])),
            u: at(u),
            h: at(&p.h),
            rho: at(&p.rho),
            pos: std::array::from_fn(|k| at(&p.pos[k])),
        }
    }
}

/// `SUM_LANES` values of a field from `i`, as f64 (one bounds check, so
/// the conversions are one vector instruction).
#[inline(always)]
fn lanes_at<T: Real>(f: &[T], i: usize) -> SumLanes {
    let some: &[T; SUM_LANES] = f[i..i + SUM_LANES].try_into().expect("a lane's worth");
    SumLanes::new(some.map(T::to_f64))
}

/// Lanes `j SUM_LANES..(j + 1) SUM_LANES` of a chunk's field, as f64 (in
/// an array of known length: no bounds check).
#[inline(always)]
fn chunk_lanes<T: Real>(f: &[T; CHUNK], j: usize) -> SumLanes {
    lanes_at(f, j * SUM_LANES)
}

/// Sums the terms of the particles `from..end` into `sums`, `FLUSH`
/// particles at a time with their parts in registers ([`LaneParts`]),
/// when every slot's unit has the float path: `chunk(i)` gives what the
/// terms of the chunk from particle i read, `terms(&c, j)` the terms of
/// its lanes j (SUM_LANES particles), per slot; slots from `used` on are
/// zero and skipped. Returns where it stopped (the rest, fewer than
/// `FLUSH` or all without the float path, is the caller's) and whether
/// some chunk's parts were not finite: a term that is not, or one too
/// large for the unit (whose sums are then not used).
#[inline(always)]
fn sum_chunks<const S: usize, C>(
    sums: &mut [FixedSum; S],
    used: usize,
    from: usize,
    end: usize,
    mut chunk: impl FnMut(usize) -> C,
    mut terms: impl FnMut(&C, usize) -> [SumLanes; S],
) -> (usize, bool) {
    let mut scale = [0.0; S];
    for (c, s) in scale.iter_mut().zip(sums.iter()).take(used) {
        match s.scale() {
            Some(x) => *c = x,
            None => return (from, false),
        }
    }
    let mut i = from;
    let mut finite = SumLanes::splat(0.0);
    while i + CHUNK <= end {
        let mut parts = [LaneParts::ZERO; S];
        let c = chunk(i);
        for j in 0..CHUNK / SUM_LANES {
            let t = terms(&c, j);
            for k in 0..used {
                parts[k].add(t[k], scale[k]);
            }
        }
        for (s, l) in sums.iter_mut().zip(parts).take(used) {
            // NaN in the parts stays NaN (a non-finite term makes one).
            finite += l.zeroed();
            s.absorb(l);
        }
        i += CHUNK;
    }
    (i, !finite.is_finite().all())
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// Conserved quantities now.
    pub fn diagnostics(&self) -> Diagnostics<D> {
        self.diagnostics_and_canary().0
    }

    /// The diagnostics, and the sum of every position, h and rho: with the
    /// velocity and energy sums it is finite unless some value is not, so
    /// one pass that reads the particles anyway watches for NaN and
    /// infinity every step.
    pub(super) fn diagnostics_and_canary(&self) -> (Diagnostics<D>, f64) {
        let p = &self.particles;
        // With bins, v and u hold the half-kicked values of each particle's
        // step; the predicted ones are everybody's at the current time.
        let (vel, u) = if self.block.is_some() {
            (&p.vel_pred, &p.u_pred)
        } else {
            (&p.vel, &p.u)
        };
        // Terms per particle: m, m v, m |v|, m v^2 / 2, m u (slots).
        const SLOTS: usize = 7;
        // The slots D dimensions fill (the others stay zero).
        let used: usize = 4 + D;
        let terms = |i: usize| -> [f64; SLOTS] {
            let mut t = [0.0; SLOTS];
            let m = p.mass[i].to_f64();
            t[0] = m;
            let mut v2 = 0.0;
            for k in 0..D {
                let v = vel[k][i].to_f64();
                t[1 + k] = m * v;
                v2 += v * v;
            }
            t[1 + D] = m * v2.sqrt();
            t[2 + D] = 0.5 * m * v2;
            t[3 + D] = m * u[i].to_f64();
            t
        };
        let get = lanes_at::<T>;
        // The same terms for lanes of particles (each lane as `terms`),
        // from their m, v and u.
        let lane_terms = |m: SumLanes, v: [SumLanes; D], u: SumLanes| -> [SumLanes; SLOTS] {
            let mut t = [SumLanes::splat(0.0); SLOTS];
            t[0] = m;
            let mut v2 = SumLanes::splat(0.0);
            for k in 0..D {
                t[1 + k] = m * v[k];
                v2 += v[k] * v[k];
            }
            t[1 + D] = m * v2.sqrt();
            t[2 + D] = SumLanes::splat(0.5) * m * v2;
            t[3 + D] = m * u;
            t
        };
        // Those of particles i..i + SUM_LANES.
        let terms_lanes = |i: usize| -> [SumLanes; SLOTS] {
            let get = |f: &[T]| get(f, i);
            lane_terms(get(&p.mass), std::array::from_fn(|k| get(&vel[k])), get(u))
        };
        // Those of lanes j of a chunk.
        let chunk_terms = |c: &ChunkFields<'_, T, D>, j: usize| -> [SumLanes; SLOTS] {
            let get = |f| chunk_lanes(f, j);
            lane_terms(
                get(c.mass),
                std::array::from_fn(|k| get(c.vel[k])),
                get(c.u),
            )
        };
        let chunk = |i: usize| ChunkFields::at(i, p, vel, u);
        let n = p.len();
        // Pieces of MIN_LEN particles, each a sequential loop (SUM_LANES at a
        // time) whose accumulators stay in registers.
        let pieces = n.div_ceil(MIN_LEN);
        let piece = |j: usize| j * MIN_LEN..((j + 1) * MIN_LEN).min(n);
        // The sums are in a unit below the largest term of their slot
        // (crate::sums): exact integer sums, so their bits do not depend on
        // the order of the particles or on how many ranks hold them.
        // One pass gives the canary, the largest term of every slot and
        // the sums in the units of the last diagnostics (the largest terms
        // change little from step to step). Where the units the maxima
        // call for are those, the sums stand: the same integers as a pass
        // in those units; else a second pass sums in the right ones.
        let hint: [i32; SLOTS] =
            std::array::from_fn(|k| self.diag_units[k].load(Ordering::Relaxed));
        // (Before the first diagnostics there are no units to try: any
        // unit will do for a pass whose sums are then not used.)
        let empty_in = |units: [i32; SLOTS]| -> [FixedSum; SLOTS] {
            units.map(|e| FixedSum::new(if e == i32::MIN { 0 } else { e }))
        };
        // In parallel: maxima and integer sums combine exactly in any
        // order (the canary only has to stay finite). A slot with a term
        // that is not finite has the maximum NaN.
        type Piece = (f64, [f64; SLOTS], [FixedSum; SLOTS]);
        let first = |j: usize| -> Piece {
            let r = piece(j);
            let mut canary = SumLanes::splat(0.0);
            let mut most = [SumLanes::splat(0.0); SLOTS];
            // Per slot the sum of every term times zero: zero while the
            // terms are finite, NaN from the first that is not. (Plain
            // arithmetic: a mask kept with `&=`, or a NaN-aware max, is
            // compiled into masked stores, which cost AMD cores many
            // cycles each.) Where the chunks' parts were all finite, so
            // were their terms, and only the rest is summed here.
            let mut zero = [SumLanes::splat(0.0); SLOTS];
            let mut sums = empty_in(hint);
            // The canary and maxima of lanes of particles (their h, rho,
            // positions and terms), and their terms.
            let mut observe =
                |h: SumLanes, rho: SumLanes, pos: [SumLanes; D], t: [SumLanes; SLOTS]| {
                    canary += h + rho;
                    for x in pos {
                        canary += x;
                    }
                    for k in 0..used {
                        // Where a term is NaN the maximum may miss it: `zero`
                        // does not.
                        most[k] = most[k].fast_max(t[k].abs());
                    }
                    t
                };
            let (mut i, suspect) = sum_chunks(
                &mut sums,
                used,
                r.start,
                r.end,
                chunk,
                |c: &ChunkFields<'_, T, D>, j| {
                    let get = |f| chunk_lanes(f, j);
                    let pos = std::array::from_fn(|k| get(c.pos[k]));
                    observe(get(c.h), get(c.rho), pos, chunk_terms(c, j))
                },
            );
            let count_zero = |zero: &mut [SumLanes; SLOTS], t: &[SumLanes; SLOTS]| {
                for k in 0..used {
                    zero[k] += t[k] * SumLanes::splat(0.0);
                }
            };
            if suspect {
                // A term that is not finite, or one too large for the
                // units tried (whose sums are then not used): which slots.
                for j in (r.start..i).step_by(SUM_LANES) {
                    count_zero(&mut zero, &terms_lanes(j));
                }
            }
            while i + SUM_LANES <= r.end {
                let pos = std::array::from_fn(|k| get(&p.pos[k], i));
                let t = observe(get(&p.h, i), get(&p.rho, i), pos, terms_lanes(i));
                count_zero(&mut zero, &t);
                for (s, t) in sums.iter_mut().zip(t).take(used) {
                    s.add_lanes(t);
                }
                i += SUM_LANES;
            }
            let mut c = canary.reduce_add();
            let mut m: [f64; SLOTS] = std::array::from_fn(|k| {
                if zero[k].is_finite().all() {
                    most[k].to_array().into_iter().fold(0.0, f64::max)
                } else {
                    f64::NAN
                }
            });
            for i in i..r.end {
                c += p.h[i].to_f64() + p.rho[i].to_f64();
                for k in 0..D {
                    c += p.pos[k][i].to_f64();
                }
                for ((m, s), t) in m.iter_mut().zip(&mut sums).zip(terms(i)) {
                    *m = if m.is_nan() || !t.is_finite() {
                        f64::NAN
                    } else {
                        m.max(t.abs())
                    };
                    s.add(t);
                }
            }
            (c, m, sums)
        };
        let merge = |a: [FixedSum; SLOTS], b: [FixedSum; SLOTS]| {
            let mut m = a;
            for (m, (a, b)) in m.iter_mut().zip(a.into_iter().zip(b)) {
                *m = a.merge(b);
            }
            m
        };
        let larger = |a: Piece, b: Piece| {
            let mut m = a.1;
            for (x, y) in m.iter_mut().zip(b.1) {
                // NaN (a non-finite term) wins.
                *x = if x.is_nan() || y.is_nan() {
                    f64::NAN
                } else {
                    x.max(y)
                };
            }
            (a.0 + b.0, m, merge(a.2, b.2))
        };
        let (mut canary, mut max, hinted) = in_pool(&self.pool, || {
            (0..pieces)
                .into_par_iter()
                .map(first)
                .reduce(|| (0.0, [0.0; SLOTS], empty_in(hint)), larger)
        });
        let comm = self.comm();
        if let Some(c) = comm {
            max = crate::comm::max_f64(c, max);
            canary = if crate::comm::any(c, !canary.is_finite()) {
                f64::NAN
            } else {
                0.0
            };
        }
        let unit = max.map(crate::sums::unit_exponent);
        // The maxima are the same on every rank: so is this choice.
        let sums = if unit == hint {
            hinted
        } else {
            for (u, &e) in self.diag_units.iter().zip(&unit) {
                u.store(e, Ordering::Relaxed);
            }
            let empty = empty_in(unit);
            in_pool(&self.pool, || {
                (0..pieces)
                    .into_par_iter()
                    .map(|j| {
                        let r = piece(j);
                        let mut s = empty;
                        let (mut i, _) =
                            sum_chunks(&mut s, used, r.start, r.end, chunk, chunk_terms);
                        while i + SUM_LANES <= r.end {
                            for (s, t) in s.iter_mut().zip(terms_lanes(i)) {
                                s.add_lanes(t);
                            }
                            i += SUM_LANES;
                        }
                        for i in i..r.end {
                            for (s, t) in s.iter_mut().zip(terms(i)) {
                                s.add(t);
                            }
                        }
                        s
                    })
                    .reduce(|| empty, merge)
            })
        };
        let mut fixed: [i128; SLOTS] = sums.map(FixedSum::fixed);
        if let Some(c) = comm {
            let all = crate::comm::gather_values(c, &fixed);
            fixed = std::array::from_fn(|k| all.iter().map(|r| r[k]).sum());
        }
        let sum: [f64; SLOTS] = std::array::from_fn(|k| {
            if max[k].is_finite() {
                crate::sums::from_fixed(fixed[k], unit[k])
            } else {
                f64::NAN
            }
        });
        let mut d = Diagnostics {
            time: self.time,
            dt: 0.0,
            mass: sum[0],
            momentum: std::array::from_fn(|k| sum[1 + k]),
            momentum_scale: sum[1 + D],
            kinetic: sum[2 + D],
            thermal: sum[3 + D],
            total: 0.0,
        };
        d.total = d.kinetic + d.thermal;
        (d, canary)
    }

    /// Whether every position, velocity, h, rho and u is finite (in
    /// parallel over pieces of MIN_LEN particles, each piece every field:
    /// one fork, not one per field; per field a loop of bit tests without
    /// branches).
    fn all_finite(&self) -> bool {
        let p = &self.particles;
        // No Vec: a step allocates nothing.
        let mut fields: [&[T]; 9] = [&[]; 9];
        fields[..3].copy_from_slice(&[&p.h[..], &p.rho[..], &p.u[..]]);
        for k in 0..D {
            fields[3 + 2 * k] = &p.pos[k];
            fields[4 + 2 * k] = &p.vel[k];
        }
        let fields = &fields[..3 + 2 * D];
        let n = p.len();
        in_pool(&self.pool, || {
            (0..n.div_ceil(MIN_LEN)).into_par_iter().all(|j| {
                let r = j * MIN_LEN..((j + 1) * MIN_LEN).min(n);
                fields.iter().fold(true, |ok, f| {
                    ok & f[r.clone()].iter().fold(true, |ok, x| ok & x.is_finite())
                })
            })
        })
    }

    /// Names the first non-finite value (`check_finite`) where the canary
    /// says there is one, on any rank.
    pub(super) fn check_canary(&self, step: u64) -> Result<()> {
        let bad = !self.all_finite();
        match self.comm() {
            None if bad => self.check_finite(step),
            None => Ok(()),
            Some(c) if crate::comm::any(c, bad) => self.agreed(self.check_finite(step)),
            Some(_) => Ok(()),
        }
    }

    /// The first position, velocity, h, rho or u that is NaN or infinite,
    /// as an error naming `step`, the time, the particle and the field.
    pub(super) fn check_finite(&self, step: u64) -> Result<()> {
        const POS: [&str; 3] = ["x", "y", "z"];
        const VEL: [&str; 3] = ["vx", "vy", "vz"];
        let p = &self.particles;
        for i in 0..p.len() {
            let mut fields: Vec<(&'static str, T)> = Vec::with_capacity(2 * D + 3);
            for k in 0..D {
                fields.push((POS[k], p.pos[k][i]));
                fields.push((VEL[k], p.vel[k][i]));
            }
            fields.extend([("h", p.h[i]), ("rho", p.rho[i]), ("u", p.u[i])]);
            if let Some(&(field, v)) = fields.iter().find(|(_, v)| !v.is_finite()) {
                return Err(Error::NonFinite {
                    step,
                    time: self.time,
                    id: p.id[i],
                    index: i,
                    field,
                    value: v.to_f64(),
                });
            }
        }
        Ok(())
    }
}
