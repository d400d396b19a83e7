//! Initial conditions: lattices with seeded jitter and the standard test
//! problems (Sod tube, Sedov blast, Kelvin-Helmholtz, Gresho vortex, Noh).
//!
//! Every set-up returns particles with h = 0, so the simulation estimates h
//! and iterates it to the neighbour target at the first force computation.

use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::real::Real;

/// A ready-to-run problem: particles, box, and the gamma and end time it is
/// usually run with.
#[derive(Debug, Clone)]
pub struct Setup<T: Real, const D: usize> {
    /// The particles (h = 0: estimated at start).
    pub particles: Particles<T, D>,
    /// The box.
    pub domain: Domain<T, D>,
    /// Adiabatic index the problem is defined with.
    pub gamma: f64,
    /// The customary end time.
    pub t_end: f64,
}

/// A primitive state (density, velocity along x, pressure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Density.
    pub rho: f64,
    /// Velocity along the tube axis.
    pub v: f64,
    /// Pressure.
    pub p: f64,
}

/// Lattice kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lattice {
    /// Square (cubic in 3D, evenly spaced in 1D).
    Square,
    /// Hexagonal in 2D; face-centred cubic (close packed) in 3D; even in 1D.
    Hexagonal,
    /// A glass ([`crate::glass`]): relaxed to uniform SPH density without
    /// lattice order; seeded, cached, tiled and cut to the box.
    Glass,
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny generator whose stream never
/// changes between releases, so jittered fixtures stay the same.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// (The unit tests' fixture.) `n` particles at uniform random places in
/// the unit box from `rng`, all other fields zero, and that box, periodic
/// or open.
#[cfg(test)]
pub(crate) fn random_unit_box<const D: usize>(
    n: usize,
    rng: &mut SplitMix64,
    periodic: bool,
) -> (Particles<f32, D>, Domain<f32, D>) {
    let mut p = Particles::<f32, D>::zeros(n);
    for x in p.pos.iter_mut().flatten() {
        *x = rng.uniform() as f32;
    }
    let domain = if periodic {
        Domain::periodic([0.0; D], [1.0; D]).expect("the unit box")
    } else {
        Domain::open()
    };
    (p, domain)
}

fn config_err(name: &'static str, value: impl ToString, reason: &str) -> Error {
    Error::InvalidConfig {
        name,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Points of a lattice filling the box `[lo, hi)` with about `n` points
/// along axis 0; `jitter` moves each point by up to that fraction of the
/// spacing on each axis (seeded). Returns points as f64 per axis.
///
/// `Lattice::Glass` takes the glass of `n` points per side and `seed`
/// ([`crate::glass::glass`], cached), scaled to the box's length along
/// axis 0 and repeated periodically along the other axes as far as the box
/// reaches (cut at `hi`); `jitter` is then not applied.
pub fn lattice_points<const D: usize>(
    kind: Lattice,
    n: usize,
    lo: [f64; D],
    hi: [f64; D],
    jitter: f64,
    seed: u64,
) -> Result<[Vec<f64>; D]> {
    if n == 0 {
        return Err(config_err("n", n, "need at least one particle per side"));
    }
    for a in 0..D {
        if !(lo[a] < hi[a] && lo[a].is_finite() && hi[a].is_finite()) {
            return Err(config_err(
                "box",
                format!("[{}, {})", lo[a], hi[a]),
                "needs lo < hi",
            ));
        }
    }
    if !(0.0..0.5).contains(&jitter) {
        return Err(config_err("jitter", jitter, "must be in [0, 0.5)"));
    }
    let len: [f64; D] = std::array::from_fn(|a| hi[a] - lo[a]);
    let dx = len[0] / n as f64;
    // The count before anything is allocated (a stretched box asks for
    // absurdly many points): at most what particle indices (u32) hold.
    let estimate: f64 = (1..D)
        .map(|a| (len[a] / dx).round().max(1.0) + 1.0)
        .product::<f64>()
        * n as f64;
    if estimate.is_nan() || estimate > crate::particles::MAX_PARTICLES as f64 {
        return Err(config_err(
            "box",
            format!("{lo:?}..{hi:?} with {n} points along x"),
            &format!(
                "needs about {estimate:.3e} lattice points, more than the {} particles a simulation can index",
                crate::particles::MAX_PARTICLES
            ),
        ));
    }
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
    let mut push = |p: [f64; D]| {
        for a in 0..D {
            pts[a].push(p[a]);
        }
    };
    let counts = |spacing: f64, a: usize| ((len[a] / spacing).round() as usize).max(1);
    if kind == Lattice::Glass {
        let g = crate::glass::glass::<D>(n, seed)?;
        return Ok(tile_glass(&g, lo, hi));
    }
    match (kind, D) {
        (Lattice::Hexagonal, 2) => {
            // Rows sqrt(3)/2 dx apart, every other row shifted by dx/2; an
            // even number of rows so the pattern is periodic.
            let nx = n;
            let mut ny = counts(dx * 3f64.sqrt() / 2.0, 1);
            ny += ny % 2;
            let dy = len[1] / ny as f64;
            for j in 0..ny {
                for i in 0..nx {
                    let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
                    let mut p = [0.0; D];
                    p[0] = lo[0] + (i as f64 + 0.25 + shift) * dx;
                    p[1] = lo[1] + (j as f64 + 0.5) * dy;
                    push(p);
                }
            }
        }
        (Lattice::Hexagonal, 3) => {
            // FCC: cubic cells of edge a with 4 points each; same number
            // density as a cubic lattice of spacing dx when a = 4^(1/3) dx.
            let cell = dx * 4f64.powf(1.0 / 3.0);
            let nc: [usize; D] = std::array::from_fn(|a| counts(cell, a));
            let basis = [
                [0.0, 0.0, 0.0],
                [0.5, 0.5, 0.0],
                [0.5, 0.0, 0.5],
                [0.0, 0.5, 0.5],
            ];
            for k in 0..nc[2] {
                for j in 0..nc[1] {
                    for i in 0..nc[0] {
                        for b in basis {
                            let idx = [i, j, k];
                            let p: [f64; D] = std::array::from_fn(|a| {
                                lo[a] + (idx[a] as f64 + b[a] + 0.25) * len[a] / nc[a] as f64
                            });
                            push(p);
                        }
                    }
                }
            }
        }
        _ => {
            let nd: [usize; D] = std::array::from_fn(|a| if a == 0 { n } else { counts(dx, a) });
            let total: usize = nd.iter().product();
            for l in 0..total {
                let mut r = l;
                let p: [f64; D] = std::array::from_fn(|a| {
                    let i = r % nd[a];
                    r /= nd[a];
                    lo[a] + (i as f64 + 0.5) * len[a] / nd[a] as f64
                });
                push(p);
            }
        }
    }
    if jitter > 0.0 {
        let mut rng = SplitMix64(seed);
        for i in 0..pts[0].len() {
            for a in 0..D {
                let x = pts[a][i] + (2.0 * rng.uniform() - 1.0) * jitter * dx;
                pts[a][i] = lo[a] + (x - lo[a]).rem_euclid(len[a]);
            }
        }
    }
    Ok(pts)
}

/// The periodic unit glass `g` scaled by the box's length along axis 0 and
/// repeated along the other axes, cut to `[lo, hi)`.
fn tile_glass<const D: usize>(g: &[Vec<f64>; D], lo: [f64; D], hi: [f64; D]) -> [Vec<f64>; D] {
    let scale = hi[0] - lo[0];
    let tiles: [usize; D] =
        std::array::from_fn(|a| (((hi[a] - lo[a]) / scale - 1e-12).ceil() as usize).max(1));
    let total: usize = tiles.iter().product();
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
    for t in 0..total {
        let mut r = t;
        let tile: [usize; D] = std::array::from_fn(|a| {
            let i = r % tiles[a];
            r /= tiles[a];
            i
        });
        for j in 0..g[0].len() {
            let p: [f64; D] = std::array::from_fn(|a| lo[a] + (tile[a] as f64 + g[a][j]) * scale);
            if (0..D).all(|a| p[a] < hi[a]) {
                for a in 0..D {
                    pts[a].push(p[a]);
                }
            }
        }
    }
    pts
}

/// Particles at the given points with per-particle mass, velocity and u.
fn particles_at<T: Real, const D: usize>(
    pts: &[Vec<f64>; D],
    mut f: impl FnMut([f64; D]) -> (f64, [f64; D], f64),
) -> Particles<T, D> {
    let n = pts[0].len();
    let mut p = Particles::<T, D>::zeros(n);
    for i in 0..n {
        let x: [f64; D] = std::array::from_fn(|a| pts[a][i]);
        let (m, v, u) = f(x);
        for a in 0..D {
            p.pos[a][i] = T::from_f64(x[a]);
            p.vel[a][i] = T::from_f64(v[a]);
        }
        p.mass[i] = T::from_f64(m);
        p.u[i] = T::from_f64(u);
    }
    p
}

fn domain<T: Real, const D: usize>(
    lo: [f64; D],
    hi: [f64; D],
    periodic: bool,
) -> Result<Domain<T, D>> {
    Domain::new(
        std::array::from_fn(|a| T::from_f64(lo[a])),
        std::array::from_fn(|a| T::from_f64(hi[a])),
        [periodic; D],
    )
}

fn check_gamma(gamma: f64) -> Result<()> {
    if gamma.is_finite() && gamma > 1.0 {
        Ok(())
    } else {
        Err(config_err("gamma", gamma, "must be finite and > 1"))
    }
}

fn check_positive(name: &'static str, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(config_err(name, x, "must be finite and positive"))
    }
}

/// A periodic unit box `[0, 1)^D` at rest at uniform density `rho` and
/// energy `u`: the benchmark problem. `n` particles per side.
pub fn uniform<T: Real, const D: usize>(
    n: usize,
    rho: f64,
    u: f64,
    jitter: f64,
    seed: u64,
) -> Result<Setup<T, D>> {
    check_positive("rho", rho)?;
    check_positive("u", u)?;
    let pts = lattice_points::<D>(Lattice::Square, n, [0.0; D], [1.0; D], jitter, seed)?;
    let m = rho / pts[0].len() as f64;
    Ok(Setup {
        particles: particles_at(&pts, |_| (m, [0.0; D], u)),
        domain: domain([0.0; D], [1.0; D], true)?,
        gamma: 5.0 / 3.0,
        t_end: 0.1,
    })
}

/// Shock tube along x: `left` for x < 0, `right` for x > 0, in the periodic
/// box [-1, 1) (the second interface at x = +-1 sends its waves away from
/// |x| < 0.4 until t = 0.2 for Sod's states). Equal-mass particles,
/// `n_left` of them along x in the left half; in 2D the tube is 0.1 wide
/// (periodic in y). Works in 1, 2 and 3 dimensions.
pub fn shock_tube<T: Real, const D: usize>(
    n_left: usize,
    left: State,
    right: State,
    gamma: f64,
) -> Result<Setup<T, D>> {
    check_gamma(gamma)?;
    for (name, s) in [("left", left), ("right", right)] {
        if !(s.rho.is_finite() && s.rho > 0.0 && s.p.is_finite() && s.p > 0.0 && s.v.is_finite()) {
            return Err(config_err(
                name,
                format!("rho={}, v={}, P={}", s.rho, s.v, s.p),
                "needs rho > 0, P > 0, finite v",
            ));
        }
    }
    if n_left < 4 {
        return Err(config_err(
            "n",
            n_left,
            "need at least 4 particles in the left state",
        ));
    }
    let width = 0.1;
    let dx_l = 1.0 / n_left as f64;
    let mut lo = [0.0; D];
    let mut hi = [0.0; D];
    lo[0] = -1.0;
    hi[0] = 1.0;
    // Transverse rows with the left spacing set the strip's width.
    let rows = if D == 1 {
        1
    } else {
        ((width / dx_l).round() as usize).max(1)
    };
    for a in 1..D {
        hi[a] = rows as f64 * dx_l;
    }
    let m = left.rho * dx_l.powi(D as i32);
    let side = |x_lo: f64, s: State| -> Result<[Vec<f64>; D]> {
        // A near-isotropic lattice on each side: spacing dx_l (rho_L /
        // rho)^(1/D), its own number of transverse rows, and as many
        // columns as equal masses need (rho / rho_L of the left count).
        let (s_rows, s_count) = if D == 1 {
            (1.0, 1.0)
        } else {
            let dx = dx_l * (left.rho / s.rho).powf(1.0 / D as f64);
            let r = ((hi[D - 1] - lo[D - 1]) / dx).round().max(1.0);
            (r, r.powi(D as i32 - 1))
        };
        let total = s.rho / left.rho * n_left as f64 * (rows as f64).powi(D as i32 - 1);
        let nx_f = (total / s_count).round();
        // Indices are u32: refuse a side that would not fit (a density
        // ratio no lattice can hold) instead of failing to allocate it.
        if nx_f * s_count > u32::MAX as f64 || s_rows > u32::MAX as f64 {
            return Err(config_err(
                "n",
                n_left,
                "too many particles for the high-density side (more than 2^32)",
            ));
        }
        let nx = nx_f as usize;
        if nx < 2 {
            return Err(config_err(
                "n",
                n_left,
                "too few particles for the low-density side",
            ));
        }
        let mut l = lo;
        let mut h = hi;
        l[0] = x_lo;
        h[0] = x_lo + 1.0;
        Ok(lattice_rows::<D>(nx, s_rows as usize, l, h))
    };
    let pl = side(-1.0, left)?;
    let pr = side(0.0, right)?;
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
    for a in 0..D {
        pts[a].extend_from_slice(&pl[a]);
        pts[a].extend_from_slice(&pr[a]);
    }
    let ul = left.p / ((gamma - 1.0) * left.rho);
    let ur = right.p / ((gamma - 1.0) * right.rho);
    let particles = particles_at::<T, D>(&pts, |x| {
        let s = if x[0] < 0.0 { left } else { right };
        let mut v = [0.0; D];
        v[0] = s.v;
        (m, v, if x[0] < 0.0 { ul } else { ur })
    });
    Ok(Setup {
        particles,
        domain: domain(lo, hi, true)?,
        gamma,
        t_end: 0.2,
    })
}

/// `nx` columns by `rows` rows per transverse axis filling `[lo, hi)`.
fn lattice_rows<const D: usize>(
    nx: usize,
    rows: usize,
    lo: [f64; D],
    hi: [f64; D],
) -> [Vec<f64>; D] {
    let mut nd = [rows; D];
    nd[0] = nx;
    let total: usize = nd.iter().product();
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::with_capacity(total));
    for l in 0..total {
        let mut r = l;
        for a in 0..D {
            let i = r % nd[a];
            r /= nd[a];
            pts[a].push(lo[a] + (i as f64 + 0.5) * (hi[a] - lo[a]) / nd[a] as f64);
        }
    }
    pts
}

/// Sedov-Taylor blast: energy `energy` deposited at the centre of the
/// periodic box [-0.5, 0.5)^D of uniform density `rho`, with a cold
/// background (P = 1e-6 rho). The energy is spread over the central
/// particles with kernel weights of support 2.4 spacings, so the first time
/// steps are not absurdly small. `n` particles per side, on a square
/// lattice ([`sedov_with`] for another).
pub fn sedov<T: Real, const D: usize>(
    n: usize,
    energy: f64,
    rho: f64,
    gamma: f64,
) -> Result<Setup<T, D>> {
    sedov_with(n, energy, rho, gamma, Lattice::Square, 0)
}

/// [`sedov`] on the given lattice (`seed`: the glass's).
pub fn sedov_with<T: Real, const D: usize>(
    n: usize,
    energy: f64,
    rho: f64,
    gamma: f64,
    lattice: Lattice,
    seed: u64,
) -> Result<Setup<T, D>> {
    check_gamma(gamma)?;
    check_positive("energy", energy)?;
    check_positive("rho", rho)?;
    let pts = lattice_points::<D>(lattice, n, [-0.5; D], [0.5; D], 0.0, seed)?;
    let count = pts[0].len();
    let m = rho / count as f64;
    let u0 = 1e-6 / (gamma - 1.0);
    let h_dep = 2.4 / n as f64;
    let weights: Vec<f64> = (0..count)
        .map(|i| {
            let r = (0..D).map(|a| pts[a][i] * pts[a][i]).sum::<f64>().sqrt();
            crate::kernel::w(D, r, h_dep)
        })
        .collect();
    let wsum: f64 = weights.iter().sum();
    let mut i = 0;
    let particles = particles_at::<T, D>(&pts, |_| {
        let u = u0 + energy * weights[i] / (wsum * m);
        i += 1;
        (m, [0.0; D], u)
    });
    Ok(Setup {
        particles,
        domain: domain([-0.5; D], [0.5; D], true)?,
        gamma,
        t_end: 0.1,
    })
}

/// Kelvin-Helmholtz instability in the periodic unit square: a band
/// 0.25 < y < 0.75 of density 2 moving at +0.5 in x inside density 1 moving
/// at -0.5, P = 2.5, gamma 5/3, seeded by v_y = 0.1 sin(4 pi x) localised at
/// the interfaces (after Price 2008, J. Comput. Phys. 227, 10040). `n`
/// particles per side in the outer gas (the band is sqrt(2) finer), on
/// square lattices ([`kelvin_helmholtz_with`] for another).
pub fn kelvin_helmholtz<T: Real>(n: usize) -> Result<Setup<T, 2>> {
    kelvin_helmholtz_with(n, Lattice::Square, 0)
}

/// [`kelvin_helmholtz`] on the given lattice. Each region is cut from a
/// lattice of its own spacing filling the unit square (periodic in x and y,
/// so the cuts at y = 0.25 and 0.75 are the only edges): `n` per side
/// outside, `round(sqrt(2) n)` in the band. A glass (`seed`) is the
/// periodic glass of that many points per side; a hexagonal lattice has an
/// even number of rows in each half.
pub fn kelvin_helmholtz_with<T: Real>(
    n: usize,
    lattice: Lattice,
    seed: u64,
) -> Result<Setup<T, 2>> {
    if n < 4 {
        return Err(config_err("n", n, "need at least 4 particles per side"));
    }
    let gamma = 5.0 / 3.0;
    let p0 = 2.5;
    let nb = ((n as f64) * 2f64.sqrt()).round() as usize;
    let (outer, band) = match lattice {
        Lattice::Square => (
            lattice_rows::<2>(n, n / 2, [0.0, 0.75], [1.0, 1.25]),
            lattice_rows::<2>(nb, nb / 2, [0.0, 0.25], [1.0, 0.75]),
        ),
        Lattice::Hexagonal => (
            lattice_points::<2>(lattice, n, [0.0, 0.75], [1.0, 1.25], 0.0, 0)?,
            lattice_points::<2>(lattice, nb, [0.0, 0.25], [1.0, 0.75], 0.0, 0)?,
        ),
        Lattice::Glass => {
            let cut = |g: [Vec<f64>; 2], inside: bool| -> [Vec<f64>; 2] {
                let keep: Vec<usize> = (0..g[0].len())
                    .filter(|&i| (0.25..0.75).contains(&g[1][i]) == inside)
                    // The outer gas as y in [0.75, 1.25), like the lattices.
                    .collect();
                let y = |i: usize| {
                    if g[1][i] < 0.25 {
                        g[1][i] + 1.0
                    } else {
                        g[1][i]
                    }
                };
                [
                    keep.iter().map(|&i| g[0][i]).collect(),
                    keep.iter().map(|&i| y(i)).collect(),
                ]
            };
            (
                cut(crate::glass::glass::<2>(n, seed)?, false),
                cut(crate::glass::glass::<2>(nb, seed)?, true),
            )
        }
    };
    let (n_out, n_in) = (outer[0].len(), band[0].len());
    if n_out == 0 || n_in == 0 {
        return Err(config_err("n", n, "too few particles for the two regions"));
    }
    let m_out = 1.0 * 0.5 / n_out as f64;
    let m_in = 2.0 * 0.5 / n_in as f64;
    let mut pts: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for a in 0..2 {
        pts[a].extend(
            outer[a]
                .iter()
                .map(|&y| if a == 1 { y.rem_euclid(1.0) } else { y }),
        );
        pts[a].extend_from_slice(&band[a]);
    }
    let sigma = 0.05 / 2f64.sqrt();
    let mut i = 0;
    let particles = particles_at::<T, 2>(&pts, |x| {
        let inside = i >= n_out;
        i += 1;
        let (rho, vx, m) = if inside {
            (2.0, 0.5, m_in)
        } else {
            (1.0, -0.5, m_out)
        };
        let g = |y0: f64| (-(x[1] - y0).powi(2) / (2.0 * sigma * sigma)).exp();
        let vy = 0.1 * (4.0 * std::f64::consts::PI * x[0]).sin() * (g(0.25) + g(0.75));
        (m, [vx, vy], p0 / ((gamma - 1.0) * rho))
    });
    Ok(Setup {
        particles,
        domain: domain([0.0; 2], [1.0; 2], true)?,
        gamma,
        t_end: 1.5,
    })
}

/// Gresho-Chan vortex (Gresho & Chan 1990; Springel 2010, MNRAS 401, 791):
/// a steady rotating flow whose pressure gradient balances the centrifugal
/// force, in the periodic box [-0.5, 0.5)^2, rho = 1, gamma 5/3. A
/// hexagonal lattice ([`gresho_with`] for another).
pub fn gresho<T: Real>(n: usize) -> Result<Setup<T, 2>> {
    gresho_with(n, Lattice::Hexagonal, 0)
}

/// [`gresho`] on the given lattice (`seed`: the glass's).
pub fn gresho_with<T: Real>(n: usize, lattice: Lattice, seed: u64) -> Result<Setup<T, 2>> {
    let gamma = 5.0 / 3.0;
    let pts = lattice_points::<2>(lattice, n, [-0.5; 2], [0.5; 2], 0.0, seed)?;
    let m = 1.0 / pts[0].len() as f64;
    let particles = particles_at::<T, 2>(&pts, |x| {
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let (vphi, p) = gresho_state(r);
        let (s, c) = if r > 0.0 {
            (x[1] / r, x[0] / r)
        } else {
            (0.0, 0.0)
        };
        (m, [-vphi * s, vphi * c], p / ((gamma - 1.0) * 1.0))
    });
    Ok(Setup {
        particles,
        domain: domain([-0.5; 2], [0.5; 2], true)?,
        gamma,
        t_end: 1.0,
    })
}

/// Azimuthal velocity and pressure of the Gresho vortex at radius r.
pub fn gresho_state(r: f64) -> (f64, f64) {
    if r < 0.2 {
        (5.0 * r, 5.0 + 12.5 * r * r)
    } else if r < 0.4 {
        (
            2.0 - 5.0 * r,
            9.0 + 12.5 * r * r - 20.0 * r + 4.0 * (5.0 * r).ln(),
        )
    } else {
        (0.0, 3.0 + 4.0 * 2f64.ln())
    }
}

/// Noh implosion (Noh 1987): cold gas (P = 1e-6) of density 1 in
/// [-1, 1]^D, open boundaries, streaming at unit speed towards the origin;
/// gamma 5/3. `n` particles per side on a square lattice ([`noh_with`]
/// for another).
pub fn noh<T: Real, const D: usize>(n: usize) -> Result<Setup<T, D>> {
    noh_with(n, Lattice::Square, 0)
}

/// [`noh`] on the given lattice (`seed`: the glass's; a periodic glass
/// cut to the square).
pub fn noh_with<T: Real, const D: usize>(
    n: usize,
    lattice: Lattice,
    seed: u64,
) -> Result<Setup<T, D>> {
    let gamma = 5.0 / 3.0;
    let pts = lattice_points::<D>(lattice, n, [-1.0; D], [1.0; D], 0.0, seed)?;
    let m = 2f64.powi(D as i32) / pts[0].len() as f64;
    let u0 = 1e-6 / (gamma - 1.0);
    let particles = particles_at::<T, D>(&pts, |x| {
        let r = x.iter().map(|a| a * a).sum::<f64>().sqrt();
        let v: [f64; D] = std::array::from_fn(|a| if r > 0.0 { -x[a] / r } else { 0.0 });
        (m, v, u0)
    });
    Ok(Setup {
        particles,
        domain: Domain::open(),
        gamma,
        t_end: 0.6,
    })
}
