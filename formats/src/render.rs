//! Colour maps of one field of a snapshot: the maps of `simd-sph render`
//! and the frames `run --render-every` writes (the command's options stay
//! in the command line; this is the drawing, free of clap).
//!
//! The field is interpolated onto a regular grid with the seed's SPH
//! interpolation `simd_sph::interpolate::to_grid`, which scatters each
//! particle b with its own support h_b:
//! `A(x) = sum_b m_b / rho_b A_b W(|x - x_b|, h_b)`.
//!
//! * Density: `A_b = rho_b`, so the map is the SPH density estimate
//!   `rho(x) = sum_b m_b W(|x - x_b|, h_b)` itself. It needs no
//!   normalisation, falls to zero where the gas ends (a free surface is
//!   where it should be), and integrates to the total mass, because each
//!   particle's kernel does.
//! * u, P and |v| are intensive: the plain sum would dim them wherever the
//!   kernel sum `sum_b m_b / rho_b W` is below one (free surfaces, the
//!   edges of an open box). They are shown Shepard-normalised,
//!   `sum_b m_b/rho_b A_b W / sum_b m_b/rho_b W`, a weighted mean of the
//!   particles' values (never outside their range); points no particle
//!   reaches have no value and are grey.
//! * 3D snapshots show a slice (one grid layer at z; default the box
//!   centre) or, with `--project`, a column along z: the grid is stacked in
//!   thin layers (spacing a third of the smallest h, so the layer sum of
//!   each M4 kernel equals its integral to well under a per cent) and summed
//!   times the spacing. For rho this is the column density `int rho dz`
//!   (mass per area); for the other fields the density-weighted mean along
//!   the line of sight, `int rho A dz / int rho dz`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{bail, Context};
use simd_sph::interpolate::{to_grid, GridSpec};
use simd_sph::{Domain, Particles, Real};

use crate::convert;
use crate::picture;
use crate::snapshot::{format_f64, Snapshot};

/// The field of a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapField {
    /// Density.
    Rho,
    /// Specific internal energy.
    U,
    /// Pressure.
    P,
    /// Speed |v|.
    V,
}

impl MapField {
    /// The name on the command line and in checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            MapField::Rho => "rho",
            MapField::U => "u",
            MapField::P => "p",
            MapField::V => "v",
        }
    }

    /// The field of a name written by [`MapField::name`].
    pub fn from_name(name: &str) -> Option<MapField> {
        [MapField::Rho, MapField::U, MapField::P, MapField::V]
            .into_iter()
            .find(|f| f.name() == name)
    }

    fn symbol(self) -> &'static str {
        match self {
            MapField::Rho => "rho",
            MapField::U => "u",
            MapField::P => "P",
            MapField::V => "|v|",
        }
    }
}

/// How a 3D snapshot becomes a plane (2D snapshots are the plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum View {
    /// The layer at this z (None: the centre of the box or of the gas).
    Slice(Option<f64>),
    /// Integrated along z.
    Project,
}

/// What to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct MapSpec {
    pub field: MapField,
    pub view: View,
    /// Grid cells along the longer side of the map.
    pub res: usize,
    /// The map's window `[x0, x1, y0, y1]`; None: the box, or the gas and
    /// its kernels on open axes.
    pub extent: Option<[f64; 4]>,
}

/// A field on a grid, ready for `picture::render_map`.
#[derive(Clone, Debug)]
pub struct Map {
    /// Row-major, row 0 at the bottom (y up).
    pub values: Vec<f64>,
    pub nx: usize,
    pub ny: usize,
    pub extent: [f64; 4],
    /// Title of the picture.
    pub label: String,
    /// What the view was, for the grid file (`slice z=..`, `projection`).
    pub view: String,
    /// The map's integral over its area where that is a mass (rho in 2D,
    /// the column density in 3D).
    pub mass: Option<f64>,
}

/// Largest grid side, so that a typo cannot ask for terabytes.
const MAX_RES: usize = 8192;
/// Grid points per `to_grid` call when a projection is stacked in layers.
const CHUNK_POINTS: usize = 1 << 21;
/// Most layers in a projection.
const MAX_LAYERS: usize = 4096;

/// Range of `x` widened by `pad`.
pub fn span(x: &[f64], pad: f64) -> (f64, f64) {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    (lo - pad, hi + pad)
}

/// The extent of axis `k`: the periodic box, else the particles padded by
/// the largest support radius (where the interpolated field ends).
fn axis_range<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    k: usize,
) -> (f64, f64) {
    if domain.periodic[k] {
        (domain.lo[k].to_f64(), domain.hi[k].to_f64())
    } else {
        let x: Vec<f64> = p.pos[k].iter().map(|v| v.to_f64()).collect();
        let h_max = p.h.iter().fold(0.0f64, |m, h| m.max(h.to_f64()));
        span(&x, h_max)
    }
}

/// `p`-quantile of `v` (0..1), by sorting a copy.
fn quantile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * p).round() as usize]
}

/// Interpolates the field of `spec` onto a grid. The particles need rho,
/// h and (for P) the pressure.
pub fn make_map<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    time: f64,
    spec: &MapSpec,
) -> anyhow::Result<Map> {
    if D == 1 {
        bail!("a map needs a 2D or 3D snapshot; for 1D use `simd-sph plot --profile x`");
    }
    if p.is_empty() {
        bail!("a map needs particles; the snapshot has none");
    }
    if !(1..=MAX_RES).contains(&spec.res) {
        bail!("--res {}: must be 1 to {MAX_RES}", spec.res);
    }
    let extent = match spec.extent {
        Some(e) => {
            if !(e.iter().all(|v| v.is_finite()) && e[0] < e[1] && e[2] < e[3]) {
                bail!("--extent {e:?}: needs finite x0 < x1 and y0 < y1");
            }
            e
        }
        None => {
            let (x0, x1) = axis_range(p, domain, 0);
            let (y0, y1) = axis_range(p, domain, 1);
            [x0, x1, y0, y1]
        }
    };
    let (w, h) = (extent[1] - extent[0], extent[3] - extent[2]);
    let short = |s: f64, l: f64| ((spec.res as f64 * s / l).round() as usize).max(1);
    let (nx, ny) = if w >= h {
        (spec.res, short(h, w))
    } else {
        (short(w, h), spec.res)
    };
    let cell_area = w / nx as f64 * (h / ny as f64);

    let n = p.len();
    let one = T::from_f64(1.0);
    let values: Vec<T> = match spec.field {
        MapField::Rho => p.rho.clone(),
        MapField::U => p.u.clone(),
        MapField::P => p.pressure.clone(),
        MapField::V => (0..n)
            .map(|i| {
                let v2: f64 = (0..D).map(|k| p.vel[k][i].to_f64().powi(2)).sum();
                T::from_f64(v2.sqrt())
            })
            .collect(),
    };
    let rho_field = spec.field == MapField::Rho;
    let t = format_value(time);
    let sym = spec.field.symbol();

    let (grid, label, view, mass) = if D == 2 || matches!(spec.view, View::Slice(_)) {
        let (z, view) = match spec.view {
            _ if D == 2 => (0.0, "plane".to_string()),
            View::Slice(Some(z)) => (z, format!("slice z={}", format_f64(z))),
            View::Slice(None) | View::Project => {
                let (z0, z1) = axis_range(p, domain, 2);
                let z = 0.5 * (z0 + z1);
                (z, format!("slice z={}", format_f64(z)))
            }
        };
        if !z.is_finite() {
            bail!("--slice {z}: must be finite");
        }
        let mut lo = [0.0; D];
        let mut hi = [0.0; D];
        let mut dims = [1; D];
        (lo[0], hi[0], dims[0]) = (extent[0], extent[1], nx);
        (lo[1], hi[1], dims[1]) = (extent[2], extent[3], ny);
        if D == 3 {
            // One layer with lo == hi: to_grid's slice.
            (lo[2], hi[2]) = (z, z);
        }
        let g = GridSpec { lo, hi, dims };
        let grid = if rho_field {
            to_grid(p, domain, &values, &g)?
        } else {
            let num = to_grid(p, domain, &values, &g)?;
            let den = to_grid(p, domain, &vec![one; n], &g)?;
            num.iter()
                .zip(&den)
                .map(|(&a, &b)| if b > 0.0 { a / b } else { f64::NAN })
                .collect()
        };
        let label = if D == 2 {
            format!("{sym}, t = {t}")
        } else {
            format!("{sym} at z = {}, t = {t}", format_value(z))
        };
        let mass = (D == 2 && rho_field).then(|| grid.iter().sum::<f64>() * cell_area);
        (grid, label, view, mass)
    } else {
        let (z0, z1) = axis_range(p, domain, 2);
        let h: Vec<f64> = p.h.iter().map(|v| v.to_f64()).collect();
        let dz_target = quantile(&h, 0.01) / 3.0;
        let layers = ((z1 - z0) / dz_target).ceil();
        let layers = if layers.is_finite() {
            (layers as usize).clamp(1, MAX_LAYERS)
        } else {
            MAX_LAYERS
        };
        let dz = (z1 - z0) / layers as f64;
        // Weights m_b A_b for the numerator: A_b rho_b through to_grid's m/rho.
        let weighted: Vec<T> = (0..n).map(|i| values[i] * p.rho[i]).collect();
        let fields: Vec<&[T]> = if rho_field {
            vec![&p.rho]
        } else {
            vec![&p.rho, &weighted]
        };
        let layout = Layers {
            extent,
            nx,
            ny,
            z0,
            dz,
            layers,
        };
        let mut sums = column_sums(p, domain, &fields, &layout)?.into_iter();
        let column = sums.next().unwrap_or_default();
        let numerator = sums.next().unwrap_or_default();
        let view = format!(
            "projection along z over [{}, {}]",
            format_f64(z0),
            format_f64(z1)
        );
        if rho_field {
            let mass = column.iter().sum::<f64>() * cell_area;
            (column, format!("column density, t = {t}"), view, Some(mass))
        } else {
            let grid = numerator
                .iter()
                .zip(&column)
                .map(|(&a, &b)| if b > 0.0 { a / b } else { f64::NAN })
                .collect();
            (
                grid,
                format!("{sym}, rho-weighted along z, t = {t}"),
                view,
                None,
            )
        }
    };
    Ok(Map {
        values: grid,
        nx,
        ny,
        extent,
        label,
        view,
        mass,
    })
}

/// A stack of grid layers along z: `layers` layers of thickness `dz`
/// from `z0`, each `nx` x `ny` cells over `extent`.
struct Layers {
    extent: [f64; 4],
    nx: usize,
    ny: usize,
    z0: f64,
    dz: f64,
    layers: usize,
}

/// Most threads of a projection (each holds a chunk of layers).
const MAX_THREADS: usize = 16;
/// Bytes the chunks of a projection may hold at once (more threads wait).
const MEMORY_BUDGET: usize = 1 << 29;

/// `sum_layers field(x, y, z) dz` of each field, on the plane of `layout`.
/// Chunks of layers are independent `to_grid` calls, run on all cores and
/// added in chunk order, so the result does not depend on the number of
/// threads.
fn column_sums<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    fields: &[&[T]],
    layout: &Layers,
) -> anyhow::Result<Vec<Vec<f64>>> {
    let &Layers {
        extent,
        nx,
        ny,
        z0,
        dz,
        layers,
    } = layout;
    let plane = nx * ny;
    let per_chunk = (CHUNK_POINTS / plane).clamp(1, layers.div_ceil(8).max(1));
    let chunks: Vec<(usize, usize)> = (0..layers)
        .step_by(per_chunk)
        .map(|first| (first, per_chunk.min(layers - first)))
        .collect();
    // Each running chunk holds its to_grid output and its sums.
    let chunk_bytes = plane * (per_chunk + 1) * fields.len() * std::mem::size_of::<f64>();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, MAX_THREADS)
        .min((MEMORY_BUDGET / chunk_bytes).max(1));
    let one_chunk = |&(first, k): &(usize, usize)| -> anyhow::Result<Vec<Vec<f64>>> {
        let mut lo = [0.0; D];
        let mut hi = [0.0; D];
        let mut dims = [1; D];
        (lo[0], hi[0], dims[0]) = (extent[0], extent[1], nx);
        (lo[1], hi[1], dims[1]) = (extent[2], extent[3], ny);
        // k layers whose centres are z0 + (first + 1/2) dz, ...
        (lo[2], hi[2], dims[2]) = (z0 + first as f64 * dz, z0 + (first + k) as f64 * dz, k);
        let g = GridSpec { lo, hi, dims };
        fields
            .iter()
            .map(|field| {
                let v = to_grid(p, domain, field, &g)?;
                let mut sum = vec![0.0; plane];
                for layer in v.chunks(plane) {
                    for (a, &b) in sum.iter_mut().zip(layer) {
                        *a += b * dz;
                    }
                }
                Ok(sum)
            })
            .collect()
    };
    let mut totals = vec![vec![0.0; plane]; fields.len()];
    for wave in chunks.chunks(threads) {
        let results: Vec<anyhow::Result<Vec<Vec<f64>>>> = std::thread::scope(|s| {
            let handles: Vec<_> = wave.iter().map(|c| s.spawn(|| one_chunk(c))).collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(anyhow::anyhow!("a projection thread panicked")))
                })
                .collect()
        });
        for sums in results {
            for (total, sum) in totals.iter_mut().zip(sums?) {
                for (a, b) in total.iter_mut().zip(sum) {
                    *a += b;
                }
            }
        }
    }
    Ok(totals)
}

/// A short number for titles and messages: 4 significant digits, in
/// exponent form below 1e-3 and from 1e5 on.
pub fn format_value(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i64).clamp(0, 6) as usize;
        trim(&format!("{v:.decimals$}"))
    } else {
        let s = format!("{v:.3e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m)),
            None => s,
        }
    }
}

/// Writes the grid as CSV: a `# simd-sph map` comment line (field, view,
/// grid and extent), the header `x,y,FIELD`, one row per cell centre.
pub fn write_grid(path: &Path, map: &Map, field: MapField, time: f64) -> anyhow::Result<()> {
    let mut text = String::with_capacity(map.values.len() * 40);
    let e = map.extent;
    let _ = writeln!(
        text,
        "# simd-sph map field={} view={} nx={} ny={} extent={},{},{},{} time={}",
        field.name(),
        map.view.replace(' ', "_"),
        map.nx,
        map.ny,
        format_f64(e[0]),
        format_f64(e[1]),
        format_f64(e[2]),
        format_f64(e[3]),
        format_f64(time)
    );
    let _ = writeln!(text, "x,y,{}", field.name());
    let dx = (e[1] - e[0]) / map.nx as f64;
    let dy = (e[3] - e[2]) / map.ny as f64;
    for j in 0..map.ny {
        for i in 0..map.nx {
            let _ = writeln!(
                text,
                "{},{},{}",
                format_f64(e[0] + (i as f64 + 0.5) * dx),
                format_f64(e[2] + (j as f64 + 0.5) * dy),
                format_f64(map.values[j * map.nx + i])
            );
        }
    }
    std::fs::write(path, text).with_context(|| format!("writing the grid {}", path.display()))
}

/// The particles of a snapshot with the fields a map or a profile needs:
/// h and rho must be in the file; P is taken from it or computed as
/// (gamma - 1) rho u.
pub fn particles_of<const D: usize>(
    snap: &Snapshot,
    path: &Path,
    what: &str,
) -> anyhow::Result<Particles<f64, D>> {
    let missing = |name: &str, column: &str, dataset: &str| {
        anyhow::anyhow!(
            "{}: {what} needs {name} of every particle, and this snapshot has none \
             (CSV column `{column}`, HDF5 dataset PartType0/{dataset})",
            path.display(),
        )
    };
    if snap.h.is_none() {
        return Err(missing("the smoothing length", "h", "SmoothingLengths"));
    }
    let rho = snap
        .rho
        .as_ref()
        .ok_or_else(|| missing("the density", "rho", "Densities"))?;
    if snap.is_empty() {
        bail!("{}: the snapshot has no particles", path.display());
    }
    let mut p = convert::from_snapshot::<f64, D>(snap)
        .with_context(|| format!("the particles of {}", path.display()))?;
    p.rho.clone_from(rho);
    p.pressure = match &snap.p {
        Some(pr) => pr.clone(),
        None => rho
            .iter()
            .zip(&snap.u)
            .map(|(r, u)| (snap.gamma - 1.0) * r * u)
            .collect(),
    };
    Ok(p)
}

/// One frame of a running simulation (`run --render-every`): the map of
/// `field` (3D: the slice through the box centre) as a PNG.
pub fn write_frame<T: Real, const D: usize>(
    p: &Particles<T, D>,
    domain: &Domain<T, D>,
    time: f64,
    field: MapField,
    log: bool,
    path: &Path,
) -> anyhow::Result<()> {
    let spec = MapSpec {
        field,
        view: View::Slice(None),
        res: 480,
        extent: None,
    };
    let map = make_map(p, domain, time, &spec)?;
    picture::render_map(
        &map.values,
        map.nx,
        map.ny,
        map.extent,
        log,
        &map.label,
        path,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A periodic lattice of n^D particles in the unit box at density 1,
    /// with h = 2.4 spacings and the given u.
    fn lattice<const D: usize>(
        n: usize,
        u: impl Fn(usize) -> f64,
    ) -> (Particles<f64, D>, Domain<f64, D>) {
        let total = n.pow(D as u32);
        let mut pos: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
        for i in 0..total {
            let mut r = i;
            for axis in pos.iter_mut() {
                axis.push(((r % n) as f64 + 0.5) / n as f64);
                r /= n;
            }
        }
        let m = 1.0 / total as f64;
        let mut p = Particles::from_arrays(
            pos,
            std::array::from_fn(|_| vec![0.0; total]),
            vec![m; total],
            (0..total).map(u).collect(),
            vec![2.4 / n as f64; total],
        )
        .unwrap();
        p.rho = vec![1.0; total];
        p.pressure = vec![1.0; total];
        (p, Domain::periodic([0.0; D], [1.0; D]).unwrap())
    }

    fn spec(field: MapField, view: View, res: usize) -> MapSpec {
        MapSpec {
            field,
            view,
            res,
            extent: None,
        }
    }

    #[test]
    fn intensive_fields_are_weighted_means() {
        // Shepard normalisation reproduces a constant exactly, and a
        // field never leaves the particles' range.
        let (p, d) = lattice::<2>(24, |_| 2.5);
        let map = make_map(&p, &d, 0.0, &spec(MapField::U, View::Slice(None), 50)).unwrap();
        assert!(
            map.values.iter().all(|&v| (v - 2.5).abs() < 1e-12),
            "{:?}",
            &map.values[..4]
        );
        let (p, d) = lattice::<2>(24, |i| (i % 7) as f64);
        let map = make_map(&p, &d, 0.0, &spec(MapField::U, View::Slice(None), 50)).unwrap();
        assert!(map
            .values
            .iter()
            .all(|&v| (-1e-12..=6.0 + 1e-12).contains(&v)));
    }

    #[test]
    fn density_map_is_the_sph_sum_and_holds_the_mass() {
        let (p, d) = lattice::<2>(32, |_| 1.0);
        let map = make_map(&p, &d, 0.0, &spec(MapField::Rho, View::Slice(None), 96)).unwrap();
        assert_eq!((map.nx, map.ny), (96, 96));
        assert_eq!(map.extent, [0.0, 1.0, 0.0, 1.0]);
        let mass = map.mass.unwrap();
        assert!((mass - 1.0).abs() < 1e-3, "{mass}");
        assert!(map.values.iter().all(|&v| (v - 1.0).abs() < 0.02));
    }

    #[test]
    fn column_density_of_a_uniform_box_is_rho_times_depth() {
        let (p, d) = lattice::<3>(12, |_| 1.0);
        let map = make_map(&p, &d, 0.0, &spec(MapField::Rho, View::Project, 40)).unwrap();
        let mass = map.mass.unwrap();
        assert!((mass - 1.0).abs() < 1e-3, "{mass}");
        assert!(map.values.iter().all(|&v| (v - 1.0).abs() < 0.02));
        let slice = make_map(&p, &d, 0.0, &spec(MapField::P, View::Slice(Some(0.3)), 40)).unwrap();
        assert!(slice.values.iter().all(|&v| (v - 1.0).abs() < 1e-12));
        assert!(slice.label.contains("z = 0.3"), "{}", slice.label);
    }

    #[test]
    fn short_numbers() {
        assert_eq!(format_value(0.1), "0.1");
        assert_eq!(format_value(1.5e-6), "1.5e-6");
        assert_eq!(format_value(126.0607), "126.1");
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(2e7), "2e7");
    }
}
