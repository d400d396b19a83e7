//! The seed's SPH interpolation of any field A (SEED-NOTES.md, "Interpolation"):
//!
//!   A_a      = sum_b m_b / rho_b A_b W(r_ab, h_a)
//!   grad A_a = sum_b m_b / rho_b A_b grad_a W(r_ab, h_a)
//!
//! at the particles (gather, with each particle's own h), and on a regular
//! grid of points, where a point has no h of its own and each particle
//! spreads its value over its own support: A(x) = sum_b m_b/rho_b A_b W(|x - r_b|, h_b).

use crate::domain::Domain;
use crate::engine::{self, Accum, Geometry, Interaction};
use crate::error::{Error, Result};
use crate::grid::CellGrid;
use crate::kernel::{self, pow_dim, shape, sigma, KernelKind};
use crate::particles::Particles;
use crate::real::{c, Num, Real};

/// The interpolation interaction: one-sided, only a's side is used.
pub struct Interpolate<'a, T> {
    /// The field A at every particle.
    pub field: &'a [T],
    /// Mass.
    pub mass: &'a [T],
    /// Density.
    pub rho: &'a [T],
    /// Support radius.
    pub h: &'a [T],
}

/// What the interpolation pair needs of a particle.
#[derive(Clone, Copy)]
pub struct InterpParticle<V> {
    volume_value: V,
    h_inv: V,
}

/// Interpolated value and gradient of one particle.
#[derive(Clone, Copy)]
pub struct InterpSums<V, const D: usize> {
    /// A_a.
    pub value: V,
    /// grad A_a.
    pub grad: [V; D],
}

impl<V: Num, const D: usize> Accum<V> for InterpSums<V, D> {
    const LEN: usize = D + 1;
    fn zero() -> Self {
        let z = V::splat(Default::default());
        InterpSums {
            value: z,
            grad: [z; D],
        }
    }
    fn get(&self, k: usize) -> V {
        if k == 0 {
            self.value
        } else {
            self.grad[k - 1]
        }
    }
    fn set(&mut self, k: usize, v: V) {
        if k == 0 {
            self.value = v
        } else {
            self.grad[k - 1] = v
        }
    }
}

impl<T: Real, const D: usize> Interaction<T, D> for Interpolate<'_, T> {
    type P<V: Num<Scalar = T>> = InterpParticle<V>;
    type Acc<V: Num<Scalar = T>> = InterpSums<V, D>;

    fn load<V: Num<Scalar = T>>(&self, get: impl Fn(&[T]) -> V) -> InterpParticle<V> {
        InterpParticle {
            volume_value: get(self.mass) / get(self.rho) * get(self.field),
            h_inv: c::<V>(1.0) / get(self.h),
        }
    }

    fn pair<V: Num<Scalar = T>>(
        &self,
        a: &InterpParticle<V>,
        b: &InterpParticle<V>,
        dx: [V; D],
        r2: V,
    ) -> (InterpSums<V, D>, InterpSums<V, D>) {
        let zero = c::<V>(0.0);
        let r = r2.sqrt();
        let r_inv = V::select(r2.gt(zero), c::<V>(1.0) / r, zero);
        let (f, fd) = shape(r * a.h_inv);
        let norm = c::<V>(sigma(D)) * pow_dim::<V, D>(a.h_inv);
        let g = b.volume_value * norm * a.h_inv * fd * r_inv;
        let out = InterpSums {
            value: b.volume_value * norm * f,
            grad: std::array::from_fn(|k| g * dx[k]),
        };
        (out, InterpSums::zero())
    }
}

/// A_a and grad A_a of `field` at every particle (in the caller's order),
/// with each particle's own h. Builds its own cell grid on a sorted copy, so
/// it is valid whatever happened to the particles since the last step.
pub fn at_particles<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    field: &[T],
) -> Result<(Vec<T>, [Vec<T>; D])> {
    let n = p.len();
    if field.len() != n {
        return Err(Error::LengthMismatch {
            field: "interpolated field",
            expected: n,
            found: field.len(),
        });
    }
    p.validate(domain, true)?;
    for i in 0..n {
        let rho = p.rho[i];
        if !(rho.is_finite() && rho > T::splat(Default::default())) {
            return Err(Error::InvalidValue {
                id: p.id[i],
                index: i,
                field: "rho",
                value: rho.to_f64(),
                expected: "finite and positive (run a density pass before interpolating)",
            });
        }
    }
    // Sort a copy whose ids are the caller's indices, to map results back.
    let mut q = p.clone();
    q.id = (0..n as u64).collect();
    let h_max =
        q.h.iter()
            .fold(T::splat(Default::default()), |m, &h| m.max(h));
    let mut grid = CellGrid::new(1);
    grid.plan(domain, &q.pos, h_max * T::from_f64(1.0001))?;
    grid.sort_and_fill(&mut q, &mut Vec::new());
    grid.link(&q.h, 1.0);
    grid.build_full_links();
    let sorted: Vec<T> = q.id.iter().map(|&i| field[i as usize]).collect();
    let inter = Interpolate {
        field: &sorted,
        mass: &q.mass,
        rho: &q.rho,
        h: &q.h,
    };
    let all: Vec<u32> = (0..n as u32).collect();
    let mut out = vec![Vec::new(); D + 1];
    engine::gather_scalar(
        &grid,
        Geometry {
            pos: &q.pos,
            h: &q.h,
        },
        &inter,
        &all,
        &mut out,
    );
    let zero = T::splat(Default::default());
    let mut value = vec![zero; n];
    let mut grad: [Vec<T>; D] = std::array::from_fn(|_| vec![zero; n]);
    for (i, &orig) in q.id.iter().enumerate() {
        value[orig as usize] = out[0][i];
        for k in 0..D {
            grad[k][orig as usize] = out[k + 1][i];
        }
    }
    Ok((value, grad))
}

/// A regular grid of sample points: `dims[k]` cells per axis spanning
/// `[lo[k], hi[k]]`, a point at every cell centre; values row-major with
/// axis 0 fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec<const D: usize> {
    /// Lower corner.
    pub lo: [f64; D],
    /// Upper corner.
    pub hi: [f64; D],
    /// Cells per axis.
    pub dims: [usize; D],
}

impl<const D: usize> GridSpec<D> {
    /// Centre of cell index `i` on axis `k`.
    pub fn centre(&self, k: usize, i: usize) -> f64 {
        self.lo[k] + (i as f64 + 0.5) * (self.hi[k] - self.lo[k]) / self.dims[k] as f64
    }
}

/// Interpolates `field` (one value per particle, current order) onto the
/// points of `grid` by scattering each particle's m/rho A over its own
/// support (periodic images included on periodic axes). Needs rho and h.
pub fn to_grid<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    field: &[T],
    grid: &GridSpec<D>,
) -> Result<Vec<f64>> {
    let weights = spread_weights(p, field)?;
    for k in 0..D {
        if grid.dims[k] == 0
            || grid.lo[k]
                .partial_cmp(&grid.hi[k])
                .is_none_or(|o| o.is_gt())
        {
            return Err(Error::InvalidConfig {
                name: "grid",
                value: format!(
                    "{} cells over [{}, {}] on axis {k}",
                    grid.dims[k], grid.lo[k], grid.hi[k]
                ),
                reason: "needs at least one cell and lo <= hi".into(),
            });
        }
    }
    let Some(total) = grid.dims.iter().try_fold(1usize, |t, &d| t.checked_mul(d)) else {
        return Err(Error::InvalidConfig {
            name: "grid",
            value: format!("{:?} cells", grid.dims),
            reason: "the number of grid points overflows".into(),
        });
    };
    let mut out = vec![0.0; total];
    let step: [f64; D] = std::array::from_fn(|k| (grid.hi[k] - grid.lo[k]) / grid.dims[k] as f64);
    for b in 0..p.len() {
        let (weight, h) = weights[b];
        let x: [f64; D] = std::array::from_fn(|k| p.pos[k][b].to_f64());
        for_each_image(domain, x, |x| scatter(&mut out, grid, &step, x, h, weight));
    }
    Ok(out)
}

/// Per particle, m/rho A and h of the scatter form; refuses a field of
/// the wrong length and a particle without a density.
fn spread_weights<T: Real, const D: usize>(
    p: &Particles<T, D>,
    field: &[T],
) -> Result<Vec<(f64, f64)>> {
    if field.len() != p.len() {
        return Err(Error::LengthMismatch {
            field: "interpolated field",
            expected: p.len(),
            found: field.len(),
        });
    }
    (0..p.len())
        .map(|b| {
            let h = p.h[b].to_f64();
            let rho = p.rho[b].to_f64();
            if !(h > 0.0 && rho > 0.0) {
                return Err(Error::InvalidValue {
                    id: p.id[b],
                    index: b,
                    field: if h > 0.0 { "rho" } else { "h" },
                    value: if h > 0.0 { rho } else { h },
                    expected: "positive (run a density pass before interpolating)",
                });
            }
            Ok((p.mass[b].to_f64() / rho * field[b].to_f64(), h))
        })
        .collect()
}

/// Calls `f` with x and every periodic image of x one box length away on
/// the periodic axes (3^(periodic axes) points), so that a support near a
/// face reaches points across it.
fn for_each_image<T: Real, const D: usize>(
    domain: &Domain<T, D>,
    x: [f64; D],
    mut f: impl FnMut([f64; D]),
) {
    let shifts = |k: usize| -> &'static [f64] {
        if domain.periodic[k] {
            &[-1.0, 0.0, 1.0]
        } else {
            &[0.0]
        }
    };
    let len: [f64; D] = std::array::from_fn(|k| domain.length(k).to_f64());
    let mut combo = [0usize; D];
    loop {
        f(std::array::from_fn(|k| x[k] + shifts(k)[combo[k]] * len[k]));
        // Next combination of images.
        let mut k = 0;
        while k < D {
            combo[k] += 1;
            if combo[k] < shifts(k).len() {
                break;
            }
            combo[k] = 0;
            k += 1;
        }
        if k == D {
            break;
        }
    }
}

/// Interpolates `field` (one value per particle, current order) at
/// arbitrary `points` in the scatter form of [`to_grid`], A(x) = sum_b
/// m_b/rho_b A_b W(|x - r_b|, h_b), with `kernel`; points outside a
/// periodic box are wrapped into it. Needs rho and h. The points are put
/// in buckets of the largest h, so each particle visits only the points
/// within reach: O(N + M) for points spread like the particles.
pub fn at_points<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    kernel: KernelKind,
    field: &[T],
    points: &[[f64; D]],
) -> Result<Vec<f64>> {
    let weights = spread_weights(p, field)?;
    if let Some((i, k)) = (0..points.len())
        .flat_map(|i| (0..D).map(move |k| (i, k)))
        .find(|&(i, k)| !points[i][k].is_finite())
    {
        return Err(Error::InvalidConfig {
            name: "points",
            value: format!("{:?}", points[i]),
            reason: format!("point {i} has a non-finite coordinate on axis {k}"),
        });
    }
    let mut out = vec![0.0; points.len()];
    if points.is_empty() {
        return Ok(out);
    }
    let wrapped: Vec<[f64; D]> = points
        .iter()
        .map(|x| std::array::from_fn(|k| domain.wrap(k, T::from_f64(x[k])).to_f64()))
        .collect();
    let size = weights.iter().fold(0.0f64, |m, w| m.max(w.1));
    let lo: [f64; D] =
        std::array::from_fn(|k| wrapped.iter().fold(f64::INFINITY, |m, x| m.min(x[k])));
    let key = |x: f64, k: usize| ((x - lo[k]) / size).floor() as i64;
    let mut buckets: std::collections::HashMap<[i64; D], Vec<u32>> = Default::default();
    for (i, x) in wrapped.iter().enumerate() {
        buckets
            .entry(std::array::from_fn(|k| key(x[k], k)))
            .or_default()
            .push(i as u32);
    }
    for b in 0..p.len() {
        let (weight, h) = weights[b];
        let x: [f64; D] = std::array::from_fn(|k| p.pos[k][b].to_f64());
        for_each_image(domain, x, |x| {
            let first: [i64; D] = std::array::from_fn(|k| key(x[k] - h, k));
            let last: [i64; D] = std::array::from_fn(|k| key(x[k] + h, k));
            let mut cell = first;
            loop {
                for &i in buckets.get(&cell).map_or(&[][..], |v| &v[..]) {
                    let y = &wrapped[i as usize];
                    let r2: f64 = (0..D).map(|k| (y[k] - x[k]) * (y[k] - x[k])).sum();
                    if r2 < h * h {
                        out[i as usize] += weight * kernel.w(D, r2.sqrt(), h);
                    }
                }
                let mut k = 0;
                while k < D {
                    cell[k] += 1;
                    if cell[k] <= last[k] {
                        break;
                    }
                    cell[k] = first[k];
                    k += 1;
                }
                if k == D {
                    break;
                }
            }
        });
    }
    Ok(out)
}

/// Adds weight * W(|x_grid - x|, h) to the grid points inside the support.
fn scatter<const D: usize>(
    out: &mut [f64],
    grid: &GridSpec<D>,
    step: &[f64; D],
    x: [f64; D],
    h: f64,
    weight: f64,
) {
    let mut lo_i = [0usize; D];
    let mut hi_i = [0usize; D];
    for k in 0..D {
        if step[k] == 0.0 {
            // A degenerate axis (a slice): its single point is at lo.
            if (grid.lo[k] - x[k]).abs() >= h {
                return;
            }
            hi_i[k] = 1;
            continue;
        }
        let a = ((x[k] - h - grid.lo[k]) / step[k] - 0.5).ceil().max(0.0);
        let b = ((x[k] + h - grid.lo[k]) / step[k] - 0.5)
            .floor()
            .min(grid.dims[k] as f64 - 1.0);
        if a > b {
            return;
        }
        lo_i[k] = a as usize;
        hi_i[k] = b as usize + 1;
    }
    let mut idx = lo_i;
    loop {
        let mut r2 = 0.0;
        let mut lin = 0;
        for k in (0..D).rev() {
            let gx = if step[k] == 0.0 {
                grid.lo[k]
            } else {
                grid.centre(k, idx[k])
            };
            r2 += (gx - x[k]) * (gx - x[k]);
            lin = lin * grid.dims[k] + idx[k];
        }
        if r2 < h * h {
            out[lin] += weight * kernel::w(D, r2.sqrt(), h);
        }
        let mut k = 0;
        while k < D {
            idx[k] += 1;
            if idx[k] < hi_i[k] {
                break;
            }
            idx[k] = lo_i[k];
            k += 1;
        }
        if k == D {
            break;
        }
    }
}
