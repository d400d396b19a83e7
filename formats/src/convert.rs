//! Between the library's particle buffers and the formats' plain
//! [`Snapshot`]: what a run writes, and the particles a snapshot starts.

use crate::snapshot::Snapshot;
use simd_sph::{Domain, Particles, Real};

/// The particles `range` of a run as a snapshot (all fields, f64).
pub fn to_snapshot_range<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    gamma: f64,
    time: f64,
    step: u64,
    range: std::ops::Range<usize>,
) -> Snapshot {
    let f = |v: &[T]| {
        v[range.clone()]
            .iter()
            .map(|x| x.to_f64())
            .collect::<Vec<f64>>()
    };
    let axis = |k: usize, v: &[Vec<T>; D]| if k < D { f(&v[k]) } else { Vec::new() };
    let mut box_size = [0.0; 3];
    let mut periodic = [false; 3];
    for k in 0..D {
        periodic[k] = domain.periodic[k];
        if periodic[k] {
            box_size[k] = domain.length(k).to_f64();
        }
    }
    Snapshot {
        dim: D,
        time,
        step,
        box_size,
        periodic,
        gamma,
        id: p.id[range.clone()].to_vec(),
        pos: [axis(0, &p.pos), axis(1, &p.pos), axis(2, &p.pos)],
        vel: [axis(0, &p.vel), axis(1, &p.vel), axis(2, &p.vel)],
        mass: f(&p.mass),
        u: f(&p.u),
        h: Some(f(&p.h)),
        rho: Some(f(&p.rho)),
        p: Some(f(&p.pressure)),
        kernel: Default::default(),
        units: Default::default(),
    }
}

/// Particles from a snapshot (h taken if present, else left 0 so the
/// simulation estimates it). The snapshot must have dimension D.
pub fn from_snapshot<T: Real, const D: usize>(s: &Snapshot) -> anyhow::Result<Particles<T, D>> {
    anyhow::ensure!(
        s.dim == D,
        "the snapshot is {}-dimensional but the run was asked for {D} dimensions (--dim)",
        s.dim
    );
    let t = |v: &[f64]| v.iter().map(|&x| T::from_f64(x)).collect::<Vec<T>>();
    let h = s.h.as_deref().map(t).unwrap_or_default();
    let mut p = Particles::from_arrays(
        std::array::from_fn(|k| t(&s.pos[k])),
        std::array::from_fn(|k| t(&s.vel[k])),
        t(&s.mass),
        t(&s.u),
        h,
    )?;
    p.id.clone_from(&s.id);
    Ok(p)
}

/// Wraps every position on a periodic axis into [lo, hi), as SWIFT does
/// with its initial conditions (its makeIC scripts put lattice rows on the
/// upper edge, other tools leave particles boxes away), so that the
/// library, which refuses positions outside the box, gets them in it.
/// Returns how many particles moved. Positions must be finite (the
/// snapshot readers refuse others, naming the particle).
pub fn wrap_positions<T: Real, const D: usize>(
    p: &mut Particles<T, D>,
    domain: &Domain<T, D>,
) -> usize {
    let mut moved = vec![false; p.len()];
    for k in 0..D {
        if !domain.periodic[k] {
            continue;
        }
        let (lo, hi) = (domain.lo[k].to_f64(), domain.hi[k].to_f64());
        let l = hi - lo;
        for (x, m) in p.pos[k].iter_mut().zip(moved.iter_mut()) {
            let v = x.to_f64();
            if (lo..hi).contains(&v) || !v.is_finite() {
                continue;
            }
            let mut w = T::from_f64(lo + (v - lo).rem_euclid(l));
            // Rounding (to f32, or rem_euclid's own) may land on hi: that
            // is lo in a periodic box.
            if !(lo..hi).contains(&w.to_f64()) {
                w = domain.lo[k];
            }
            *x = w;
            *m = true;
        }
    }
    moved.iter().filter(|&&m| m).count()
}
