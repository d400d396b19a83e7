//! The accuracy figures of issue 13 for the two problems without a
//! similarity solution: the Gresho vortex's azimuthal-velocity error and
//! the Kelvin-Helmholtz test's mixing shares and mode growth.
//!
//! The measurements are small pure functions of particle slices, so they
//! can be checked on hand-made particle sets; [`Accuracy`] only picks the
//! slices out of a simulation and words the summary lines.

use std::f64::consts::PI;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use simd_sph::{Particles, Real, Simulation};

/// Radius inside which the Gresho error is measured: the whole vortex
/// (r < 0.4) and the still gas around it, but not the box corners.
pub const GRESHO_RADIUS: f64 = 0.5;

/// Mean |v_phi - v_phi_exact(r)| and the particle count over the particles
/// with r < [`GRESHO_RADIUS`]; `dx`, `dy` are the offsets from the vortex
/// centre (the periodic separation), v_phi = (-y vx + x vy) / r (0 at r = 0,
/// where the exact one is 0 too). None without particles there.
pub fn gresho_vphi_l1(dx: &[f64], dy: &[f64], vx: &[f64], vy: &[f64]) -> Option<(f64, usize)> {
    let mut sum = 0.0;
    let mut count = 0usize;
    for i in 0..dx.len() {
        let r = dx[i].hypot(dy[i]);
        if r < GRESHO_RADIUS {
            let vphi = if r > 0.0 {
                (-dy[i] * vx[i] + dx[i] * vy[i]) / r
            } else {
                0.0
            };
            sum += (vphi - simd_sph::ic::gresho_state(r).0).abs();
            count += 1;
        }
    }
    (count > 0).then(|| (sum / count as f64, count))
}

/// The KH band's edges (ic::kelvin_helmholtz: density 2 for 0.25 < y < 0.75).
pub const KH_BAND: (f64, f64) = (0.25, 0.75);
/// How far past its interface a particle must be to count as mixed.
pub const KH_MIX_DEPTH: f64 = 0.05;

/// Id ranges `[lo, hi)` of the band's particles, from each particle's id
/// and initial y: ids, not indices, because the particles are re-sorted
/// during the run. Contiguous ids merge into one range (ic::kelvin_helmholtz
/// creates the outer gas first, so its band is the one range of the last
/// ids), which keeps the run settings short.
pub fn kh_band_ids(ids: &[u64], y0: &[f64]) -> Vec<(u64, u64)> {
    let mut band: Vec<u64> = ids
        .iter()
        .zip(y0)
        .filter(|(_, &y)| y > KH_BAND.0 && y < KH_BAND.1)
        .map(|(&id, _)| id)
        .collect();
    band.sort_unstable();
    let mut ranges: Vec<(u64, u64)> = Vec::new();
    for id in band {
        match ranges.last_mut() {
            Some(r) if r.1 == id => r.1 = id + 1,
            Some(r) if r.1 > id => {} // a repeated id
            _ => ranges.push((id, id + 1)),
        }
    }
    ranges
}

/// Whether `id` lies in one of the sorted, disjoint `ranges`.
pub fn in_ranges(ranges: &[(u64, u64)], id: u64) -> bool {
    let i = ranges.partition_point(|r| r.1 <= id);
    ranges.get(i).is_some_and(|r| r.0 <= id)
}

/// The mixing measure of the KH test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixing {
    /// Share of the band's particles more than 0.05 beyond their interface
    /// (y < 0.20 or y > 0.80).
    pub band: f64,
    /// Share of the outer particles more than 0.05 inside (0.30 < y < 0.70).
    pub outer: f64,
    /// Particles of the band.
    pub n_band: usize,
    /// Particles of the outer gas.
    pub n_outer: usize,
}

/// The mixing shares from the final y (in the periodic unit square) and
/// each particle's band membership.
pub fn kh_mixing(y: &[f64], in_band: &[bool]) -> Mixing {
    let (lo, hi) = KH_BAND;
    let mut count = [0usize; 2];
    let mut mixed = [0usize; 2];
    for (&y, &b) in y.iter().zip(in_band) {
        let out = if b {
            y < lo - KH_MIX_DEPTH || y > hi + KH_MIX_DEPTH
        } else {
            y > lo + KH_MIX_DEPTH && y < hi - KH_MIX_DEPTH
        };
        let k = usize::from(b);
        count[k] += 1;
        mixed[k] += usize::from(out);
    }
    let share = |k: usize| {
        if count[k] > 0 {
            mixed[k] as f64 / count[k] as f64
        } else {
            0.0
        }
    };
    Mixing {
        band: share(1),
        outer: share(0),
        n_band: count[1],
        n_outer: count[0],
    }
}

/// Wavenumber of the KH seed mode v_y ~ sin(4 pi x): wavelength 0.5, the
/// same as McNally, Lyra & Passy (2012, ApJS 201, 18), whose 4 pi in the
/// mode amplitude is therefore ours as well.
pub const KH_K: f64 = 4.0 * PI;

/// The KH mode amplitude of McNally et al. (2012, their M) with volume
/// weights V = m / rho: s = v_y sin(kx) d, c = v_y cos(kx) d,
/// d = exp(-k |y - 0.25|) for y < 0.5, exp(-k |(1 - y) - 0.25|) above;
/// M = 2 sqrt((S/D)^2 + (C/D)^2) with S, C, D the V-weighted sums. For
/// v_y = A sin(kx) throughout the box M = A; a profile localised at the
/// interfaces gives A times its d-weighted mean. 0 without weight.
pub fn kh_mode_amplitude(x: &[f64], y: &[f64], vy: &[f64], mass: &[f64], rho: &[f64]) -> f64 {
    let (mut s, mut c, mut d) = (0.0, 0.0, 0.0);
    for i in 0..x.len() {
        let yi = y[i].rem_euclid(1.0);
        let dist = if yi < 0.5 { yi } else { 1.0 - yi };
        let di = (-KH_K * (dist - 0.25).abs()).exp();
        let v = mass[i] / rho[i];
        let (sn, cs) = (KH_K * x[i]).sin_cos();
        s += vy[i] * sn * di * v;
        c += vy[i] * cs * di * v;
        d += di * v;
    }
    if d > 0.0 && d.is_finite() {
        2.0 * ((s / d).powi(2) + (c / d).powi(2)).sqrt()
    } else {
        0.0
    }
}

/// Linear growth rate of the KH instability of a sharp interface between
/// incompressible densities `rho1`, `rho2` shearing at `dv`, wavenumber `k`
/// (Chandrasekhar 1961, ch. XI): k dv sqrt(rho1 rho2) / (rho1 + rho2).
pub fn kh_linear_rate(rho1: f64, rho2: f64, dv: f64, k: f64) -> f64 {
    k * dv * (rho1 * rho2).sqrt() / (rho1 + rho2)
}

/// Start of the growth fit: after the seed (not an eigenmode) has settled
/// into the growing mode.
pub const GROWTH_FROM: f64 = 0.1;
/// The fit ends where M first reaches this many times M(0) (the mode is
/// then too large to be linear) or at [`GROWTH_UNTIL`], whichever is first.
pub const GROWTH_FACTOR: f64 = 4.0;
/// Latest end of the growth fit.
pub const GROWTH_UNTIL: f64 = 1.0;

/// The exponential growth rate of M(t): least-squares slope of ln M over
/// the linear phase, [`GROWTH_FROM`] <= t <= the first t with
/// M >= [`GROWTH_FACTOR`] M(0), or [`GROWTH_UNTIL`]. `rows` are (t, M) in
/// time order from t = 0. Returns (rate, first t, last t of the fit); None
/// with fewer than three positive samples in the window.
pub fn growth_rate(rows: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let &(_, m0) = rows.first()?;
    let stop = rows
        .iter()
        .find(|&&(t, m)| t >= GROWTH_FROM && m >= GROWTH_FACTOR * m0)
        .map_or(GROWTH_UNTIL, |&(t, _)| t.min(GROWTH_UNTIL));
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|&&(t, m)| t >= GROWTH_FROM && t <= stop && m > 0.0)
        .map(|&(t, m)| (t, m.ln()))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let ml = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - ml)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    (sxx > 0.0).then(|| (sxy / sxx, pts[0].0, pts[pts.len() - 1].0))
}

/// The file of M(t) in the output directory.
pub const KH_MODE_FILE: &str = "kh_mode.csv";

/// DIR/kh_mode.csv, one row (t, M) per step, written as it goes (as
/// diagnostics.csv is) so that a resumed run can keep the rows up to its
/// checkpoint; the rows stay in memory for the growth fit.
pub struct ModeLog {
    path: PathBuf,
    file: File,
    rows: Vec<(f64, f64)>,
}

impl ModeLog {
    /// A new file, with the rows of an existing one before `keep_before`
    /// (a resumed run's start; None: none kept).
    pub fn create(path: &Path, keep_before: Option<f64>) -> anyhow::Result<ModeLog> {
        let mut rows = Vec::new();
        if let Some(t0) = keep_before {
            // A run resumed from a checkpoint written before this file
            // existed starts its M(t) at the checkpoint.
            if let Ok(text) = std::fs::read_to_string(path) {
                for (k, line) in text.lines().enumerate().skip(1) {
                    let mut it = line.split(',').map(str::parse::<f64>);
                    let (Some(Ok(t)), Some(Ok(m)), None) = (it.next(), it.next(), it.next()) else {
                        bail!("{} line {}: expected t,amplitude", path.display(), k + 1);
                    };
                    if t < t0 {
                        rows.push((t, m));
                    }
                }
            }
        }
        let mut file =
            File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut text = String::from("t,amplitude\n");
        for (t, m) in &rows {
            text.push_str(&format!("{t:?},{m:?}\n"));
        }
        file.write_all(text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(ModeLog {
            path: path.to_path_buf(),
            file,
            rows,
        })
    }

    /// Appends M at time t.
    pub fn record(&mut self, t: f64, m: f64) -> anyhow::Result<()> {
        self.rows.push((t, m));
        writeln!(self.file, "{t:?},{m:?}")
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// The rows so far, (t, M).
    pub fn rows(&self) -> &[(f64, f64)] {
        &self.rows
    }
}

/// The accuracy figures a run reports beyond `ExactSpec`'s; saved in the
/// run settings (`accuracy=`) so that a resumed run reports them too.
#[derive(Debug, Clone, PartialEq)]
pub enum Accuracy {
    /// Gresho-Chan vortex: the v_phi L1 error.
    Gresho,
    /// Kelvin-Helmholtz: the id ranges of the band's particles.
    Kh(Vec<(u64, u64)>),
}

impl Accuracy {
    /// The KH figures of a fresh set-up (2D): band membership from the
    /// initial y of each id.
    pub fn kh<T: Real, const D: usize>(p: &Particles<T, D>) -> Option<Accuracy> {
        (D == 2).then(|| {
            let y0: Vec<f64> = p.pos[1].iter().map(|y| y.to_f64()).collect();
            Accuracy::Kh(kh_band_ids(&p.id, &y0))
        })
    }

    /// `gresho`, or `kh,LO-HI,...` (the band's id ranges).
    pub fn to_text(&self) -> String {
        match self {
            Accuracy::Gresho => "gresho".to_string(),
            Accuracy::Kh(ranges) => {
                let mut t = "kh".to_string();
                for (lo, hi) in ranges {
                    t.push_str(&format!(",{lo}-{hi}"));
                }
                t
            }
        }
    }

    pub fn from_text(t: &str) -> anyhow::Result<Accuracy> {
        let mut it = t.split(',');
        match it.next() {
            Some("gresho") if it.next().is_none() => Ok(Accuracy::Gresho),
            Some("kh") => {
                let ranges = it
                    .map(|r| {
                        let (lo, hi) = r.split_once('-')?;
                        let (lo, hi) = (lo.parse::<u64>().ok()?, hi.parse::<u64>().ok()?);
                        (lo < hi).then_some((lo, hi))
                    })
                    .collect::<Option<Vec<_>>>();
                match ranges {
                    Some(r) if r.windows(2).all(|w| w[0].1 < w[1].0) => Ok(Accuracy::Kh(r)),
                    _ => bail!("run setting `accuracy` = {t}: bad id ranges"),
                }
            }
            _ => bail!("run setting `accuracy` = {t} is not understood"),
        }
    }

    /// The M(t) log of a KH run in `dir`, with M of the current state
    /// recorded; a resumed run (`sim.steps > 0`) keeps the earlier rows.
    pub fn mode_log<T: Real, const D: usize>(
        &self,
        dir: &Path,
        sim: &Simulation<T, D>,
    ) -> anyhow::Result<Option<ModeLog>> {
        if !self.logs_mode(D) {
            return Ok(None);
        }
        let keep = (sim.steps > 0).then_some(sim.time);
        let mut log = ModeLog::create(&dir.join(KH_MODE_FILE), keep)?;
        log.record(sim.time, mode_amplitude(sim))?;
        Ok(Some(log))
    }

    /// Whether a run in `dim` dimensions logs the KH mode amplitude every
    /// step ([`Accuracy::mode_log`]).
    pub fn logs_mode(&self, dim: usize) -> bool {
        matches!(self, Accuracy::Kh(_)) && dim == 2
    }

    /// The summary lines (without indent): the Gresho v_phi error, or the
    /// KH mixing shares and mode growth (`mode`: the run's M(t)).
    pub fn lines<T: Real, const D: usize>(
        &self,
        sim: &Simulation<T, D>,
        mode: Option<&ModeLog>,
    ) -> Vec<String> {
        let p = &sim.particles;
        if D != 2 || p.is_empty() {
            return Vec::new();
        }
        let f = |v: &[T]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
        let mut out = Vec::new();
        match self {
            Accuracy::Gresho => {
                let d = &sim.domain;
                let offset = |k: usize| -> Vec<f64> {
                    p.pos[k]
                        .iter()
                        .map(|&x| d.separation(k, x, T::from_f64(0.0)).to_f64())
                        .collect()
                };
                let (dx, dy) = (offset(0), offset(1));
                if let Some((l1, count)) = gresho_vphi_l1(&dx, &dy, &f(&p.vel[0]), &f(&p.vel[1])) {
                    out.push(format!(
                        "v_phi L1 error     {l1:.4e}   (mean |v_phi - v_phi_exact| over {count} \
                         particles with r < {GRESHO_RADIUS}, Gresho-Chan vortex)"
                    ));
                }
            }
            Accuracy::Kh(band) => {
                let in_band: Vec<bool> = p.id.iter().map(|&id| in_ranges(band, id)).collect();
                let m = kh_mixing(&f(&p.pos[1]), &in_band);
                out.push(format!(
                    "KH mixed shares    band {:.4e}, outer {:.4e}   (of the {} band particles \
                     found beyond y < {:.2} or y > {:.2}, of the {} outer ones in {:.2} < y < {:.2})",
                    m.band,
                    m.outer,
                    m.n_band,
                    KH_BAND.0 - KH_MIX_DEPTH,
                    KH_BAND.1 + KH_MIX_DEPTH,
                    m.n_outer,
                    KH_BAND.0 + KH_MIX_DEPTH,
                    KH_BAND.1 - KH_MIX_DEPTH,
                ));
                let theory = kh_linear_rate(2.0, 1.0, 1.0, KH_K);
                let rows = mode.map_or(&[][..], |m| m.rows());
                let m_end = rows.last().map_or(mode_amplitude(sim), |r| r.1);
                let m0 = rows.first().map_or(f64::NAN, |r| r.1);
                let fit = match growth_rate(rows) {
                    Some((rate, t0, t1)) => {
                        format!("rate {rate:.4} (fit of ln M over {t0:.3} <= t <= {t1:.3})")
                    }
                    None => "rate - (too few samples after t = 0.1)".to_string(),
                };
                out.push(format!(
                    "KH mode growth     {fit}, linear theory {theory:.4}   (M = {m_end:.4e} \
                     at the end, {m0:.4e} at t = 0; McNally et al. 2012 mode amplitude)"
                ));
            }
        }
        out
    }
}

/// M of the simulation's current state (2D).
pub fn mode_amplitude<T: Real, const D: usize>(sim: &Simulation<T, D>) -> f64 {
    let p = &sim.particles;
    let f = |v: &[T]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
    kh_mode_amplitude(
        &f(&p.pos[0]),
        &f(&p.pos[1]),
        &f(&p.vel[1]),
        &f(&p.mass),
        &f(&p.rho),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cell centres of an n x n lattice over [lo, lo + 1)^2.
    fn lattice(n: usize, lo: f64) -> (Vec<f64>, Vec<f64>) {
        let c = |i: usize| lo + (i as f64 + 0.5) / n as f64;
        let x = (0..n * n).map(|l| c(l % n)).collect();
        let y = (0..n * n).map(|l| c(l / n)).collect();
        (x, y)
    }

    /// The exact vortex has no error; a uniform extra v_phi of 0.01 (plus
    /// a radial velocity, which v_phi ignores) has exactly 0.01.
    #[test]
    fn gresho_l1_of_exact_and_perturbed_vortex() {
        let (x, y) = lattice(64, -0.5);
        let vel = |extra: f64, radial: f64| -> (Vec<f64>, Vec<f64>) {
            (0..x.len())
                .map(|i| {
                    let r = x[i].hypot(y[i]);
                    let vphi = simd_sph::ic::gresho_state(r).0 + extra;
                    let (s, c) = (y[i] / r, x[i] / r);
                    (-vphi * s + radial * c, vphi * c + radial * s)
                })
                .unzip()
        };
        let inside = (0..x.len()).filter(|&i| x[i].hypot(y[i]) < 0.5).count();
        let (vx, vy) = vel(0.0, 0.0);
        let (l1, count) = gresho_vphi_l1(&x, &y, &vx, &vy).unwrap();
        assert!(l1 < 1e-14, "{l1}");
        assert_eq!(count, inside);
        // The corners (r > 0.5) do not count: a wrong v_phi there is not seen.
        let (mut vx, vy) = vel(0.01, 0.3);
        for i in 0..x.len() {
            if x[i].hypot(y[i]) >= 0.5 {
                vx[i] = 100.0;
            }
        }
        let (l1, _) = gresho_vphi_l1(&x, &y, &vx, &vy).unwrap();
        assert!((l1 - 0.01).abs() < 1e-12, "{l1}");
        assert_eq!(gresho_vphi_l1(&[0.6], &[0.0], &[0.0], &[0.0]), None);
    }

    #[test]
    fn band_ids_merge_into_ranges() {
        // Shuffled ids; the band is ids 3..6 and 8, whatever the order.
        let ids = [8, 0, 5, 1, 3, 2, 4, 7];
        let y0 = [0.5, 0.1, 0.74, 0.9, 0.26, 0.76, 0.3, 0.25];
        let r = kh_band_ids(&ids, &y0);
        assert_eq!(r, vec![(3, 6), (8, 9)]);
        let members: Vec<u64> = (0..10).filter(|&id| in_ranges(&r, id)).collect();
        assert_eq!(members, vec![3, 4, 5, 8]);
        assert!(kh_band_ids(&[], &[]).is_empty());
        assert!(!in_ranges(&[], 0));
    }

    /// The KH set-up's band is the one range of the ids after the outer gas.
    #[test]
    fn kh_setup_band_is_the_last_ids() {
        let s = simd_sph::ic::kelvin_helmholtz::<f64>(16).unwrap();
        let Some(Accuracy::Kh(r)) = Accuracy::kh(&s.particles) else {
            panic!("no KH accuracy");
        };
        let n = s.particles.len() as u64;
        let outer = 16 * 8;
        assert_eq!(r, vec![(outer, n)]);
        let a = Accuracy::Kh(r);
        assert_eq!(Accuracy::from_text(&a.to_text()).unwrap(), a);
        assert_eq!(Accuracy::from_text("gresho").unwrap(), Accuracy::Gresho);
        for bad in ["kh,5-3", "kh,1-4,3-6", "kh,x", "vortex"] {
            assert!(Accuracy::from_text(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn mixing_shares_of_hand_placed_particles() {
        // Band: 0.19 and 0.81 are past 0.05 from their interfaces, 0.21
        // and 0.5 are not. Outer: 0.31 and 0.69 are inside, 0.29, 0.71
        // and 0.9 are not.
        let y = [0.19, 0.21, 0.5, 0.81, 0.29, 0.31, 0.69, 0.71, 0.9];
        let b = [true, true, true, true, false, false, false, false, false];
        let m = kh_mixing(&y, &b);
        assert_eq!(
            m,
            Mixing {
                band: 0.5,
                outer: 0.4,
                n_band: 4,
                n_outer: 5
            }
        );
        assert_eq!(kh_mixing(&[], &[]).band, 0.0);
    }

    /// The weighted mean of `f(y)` with the mode weight d(y).
    fn d_weighted_mean(f: impl Fn(f64) -> f64) -> f64 {
        let n = 200_000;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..n {
            let y = (i as f64 + 0.5) / n as f64;
            let dist = if y < 0.5 { y } else { 1.0 - y };
            let d = (-KH_K * (dist - 0.25).abs()).exp();
            num += f(y) * d;
            den += d;
        }
        num / den
    }

    /// M of v_y = A sin(4 pi x + phase) throughout the box is A, at any
    /// phase; localised at the interfaces, A times the profile's weighted
    /// mean, as for the KH set-up's seed.
    #[test]
    fn mode_amplitude_normalisation() {
        let n = 200;
        let (x, y) = lattice(n, 0.0);
        let mass = vec![2.0 / (n * n) as f64; n * n];
        let rho = vec![2.0; n * n];
        for phase in [0.0, 0.7, 2.0] {
            let vy: Vec<f64> = x.iter().map(|&x| 0.3 * (KH_K * x + phase).sin()).collect();
            let m = kh_mode_amplitude(&x, &y, &vy, &mass, &rho);
            assert!((m - 0.3).abs() < 0.003, "phase {phase}: {m}");
        }
        // The set-up's Gaussians of sigma 0.05 / sqrt(2) at y = 0.25, 0.75.
        let sigma = 0.05 / 2f64.sqrt();
        let g = |y: f64| {
            let e = |y0: f64| (-(y - y0).powi(2) / (2.0 * sigma * sigma)).exp();
            e(0.25) + e(0.75)
        };
        let vy: Vec<f64> = (0..x.len())
            .map(|i| 0.1 * (KH_K * x[i]).sin() * g(y[i]))
            .collect();
        let m = kh_mode_amplitude(&x, &y, &vy, &mass, &rho);
        let expected = 0.1 * d_weighted_mean(g);
        assert!((m / expected - 1.0).abs() < 0.02, "{m} vs {expected}");
        // The same figure from the set-up itself (rho of its two states).
        let s = simd_sph::ic::kelvin_helmholtz::<f64>(128).unwrap();
        let p = &s.particles;
        let rho: Vec<f64> = p.pos[1]
            .iter()
            .map(|&y| if y > 0.25 && y < 0.75 { 2.0 } else { 1.0 })
            .collect();
        let m0 = kh_mode_amplitude(&p.pos[0], &p.pos[1], &p.vel[1], &p.mass, &rho);
        assert!((m0 / expected - 1.0).abs() < 0.03, "{m0} vs {expected}");
        assert_eq!(kh_mode_amplitude(&[], &[], &[], &[], &[]), 0.0);
    }

    #[test]
    fn linear_rate_and_growth_fit() {
        let sigma = kh_linear_rate(2.0, 1.0, 1.0, KH_K);
        assert!((sigma - 4.0 * PI * 2f64.sqrt() / 3.0).abs() < 1e-12);
        // Exponential growth at sigma: the fit finds it, from t = 0.1 to
        // where M reaches 4 M(0), t = ln 4 / sigma.
        let rows: Vec<(f64, f64)> = (0..=1000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (t, 0.04 * (sigma * t).exp())
            })
            .collect();
        let (rate, t0, t1) = growth_rate(&rows).unwrap();
        assert!((rate - sigma).abs() < 1e-9, "{rate}");
        assert!((t0 - 0.1).abs() < 1e-9, "{t0}");
        assert!((t1 - 4f64.ln() / sigma).abs() < 1.5e-3, "{t1}");
        // Without reaching 4 M(0) the fit runs to t = 1.
        let slow: Vec<(f64, f64)> = rows
            .iter()
            .map(|&(t, _)| (t, 0.04 * (0.5 * t).exp()))
            .collect();
        let (rate, _, t1) = growth_rate(&slow).unwrap();
        assert!((rate - 0.5).abs() < 1e-9 && t1 == 1.0, "{rate} {t1}");
        assert_eq!(growth_rate(&rows[..101]), None);
    }

    /// A resumed run keeps the rows before its start and replaces the rest.
    #[test]
    fn mode_log_keeps_rows_before_the_resume() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join(KH_MODE_FILE);
        let mut log = ModeLog::create(&path, None).unwrap();
        for (t, m) in [(0.0, 0.04), (0.1, 0.05), (0.2, 0.06)] {
            log.record(t, m).unwrap();
        }
        drop(log);
        let mut log = ModeLog::create(&path, Some(0.1)).unwrap();
        log.record(0.1, 0.07).unwrap();
        assert_eq!(log.rows(), &[(0.0, 0.04), (0.1, 0.07)]);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "t,amplitude\n0.0,0.04\n0.1,0.07\n");
    }
}
