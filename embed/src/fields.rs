//! Reading and writing the particles' fields in the caller's order: the
//! library keeps particles in Morton order, and particle i of the caller
//! is the one whose id is i.

use simd_sph::{Particles, Real, Simulation};

use crate::{Error, Result};

/// Every readable field: vectors (width dim) pos, vel, acc, ext_acc; the
/// rest scalars.
pub const FIELDS: [&str; 14] = [
    "pos", "vel", "acc", "ext_acc", "mass", "u", "h", "rho", "p", "cs", "du_dt", "v_sig", "alpha",
    "omega",
];

/// The fields [`crate::Sim::write_field`] takes.
pub const WRITABLE: [&str; 6] = ["pos", "vel", "mass", "u", "h", "ext_acc"];

fn unknown(name: &str, list: &[&str], what: &str) -> Error {
    Error::argument(format!(
        "unknown {what} {name:?}; the {what}s are {}",
        list.join(", ")
    ))
}

/// Values per particle of field `name`.
pub fn width(name: &str, dim: usize) -> Result<usize> {
    match name {
        "pos" | "vel" | "acc" | "ext_acc" => Ok(dim),
        _ if FIELDS.contains(&name) => Ok(1),
        _ => Err(unknown(name, &FIELDS, "field")),
    }
}

/// The columns of field `name` in the library's order (one per axis for
/// vectors); ext_acc is kept by id instead.
fn columns<'a, T: Real, const D: usize>(
    s: &'a Simulation<T, D>,
    name: &str,
) -> Result<Vec<&'a [T]>> {
    let p = &s.particles;
    // Mid-block (bins) the kicked velocities belong to other times; the
    // predicted ones are every particle's at the current time.
    let mid_block = s.block.is_some();
    let vec = |v: &'a [Vec<T>; D]| v.iter().map(|c| &c[..]).collect::<Vec<_>>();
    Ok(match name {
        "pos" => vec(&p.pos),
        "vel" if mid_block => vec(&p.vel_pred),
        "vel" => vec(&p.vel),
        "acc" => vec(&p.acc),
        "mass" => vec![&p.mass],
        "u" if mid_block => vec![&p.u_pred],
        "u" => vec![&p.u],
        "h" => vec![&p.h],
        "rho" => vec![&p.rho],
        "p" => vec![&p.pressure],
        "cs" => vec![&p.sound_speed],
        "du_dt" => vec![&p.du_dt],
        "v_sig" => vec![&p.v_sig],
        "alpha" => vec![&p.alpha],
        "omega" => vec![&p.omega],
        _ => return Err(unknown(name, &FIELDS, "field")),
    })
}

fn check_len(name: &str, len: usize, want: usize, n: usize) -> Result<()> {
    if len == want {
        Ok(())
    } else {
        Err(Error::argument(format!(
            "{name}: {len} values for {n} particles (expected {want})"
        )))
    }
}

pub fn read<T: Real, const D: usize>(
    s: &Simulation<T, D>,
    name: &str,
    out: &mut [f64],
) -> Result<()> {
    let p = &s.particles;
    let n = p.len();
    let w = width(name, D)?;
    check_len(name, out.len(), n * w, n)?;
    if name == "ext_acc" {
        // Kept by id already.
        match s.external_acceleration() {
            Some(e) => {
                for j in 0..n {
                    for k in 0..D {
                        out[j * D + k] = e[k][j].to_f64();
                    }
                }
            }
            None => out.fill(0.0),
        }
        return Ok(());
    }
    let cols = columns(s, name)?;
    for i in 0..n {
        let j = p.id[i] as usize;
        for (k, c) in cols.iter().enumerate() {
            out[j * w + k] = c[i].to_f64();
        }
    }
    Ok(())
}

pub fn write<T: Real, const D: usize>(
    s: &mut Simulation<T, D>,
    name: &str,
    data: &[f64],
) -> Result<()> {
    if !WRITABLE.contains(&name) {
        return Err(unknown(name, &WRITABLE, "writable field"));
    }
    if let Some(b) = s.block {
        return Err(Error::argument(format!(
            "{name}: the particles are inside a block of time bins (t = {}, block from {} to {}); \
             write fields where every particle is synchronised, e.g. after run_until",
            s.time,
            b.start,
            b.start + b.len
        )));
    }
    let n = s.particles.len();
    let w = width(name, D)?;
    check_len(name, data.len(), n * w, n)?;
    if name == "ext_acc" {
        let acc: [Vec<T>; D] =
            std::array::from_fn(|k| (0..n).map(|j| T::from_f64(data[j * D + k])).collect());
        return s.set_external_acceleration(Some(acc)).map_err(Error::input);
    }
    let before = s.particles.clone();
    let p = &mut s.particles;
    let value = |i: usize, k: usize| T::from_f64(data[p_id(&before, i) * w + k]);
    match name {
        "pos" => (0..D).for_each(|k| (0..n).for_each(|i| p.pos[k][i] = value(i, k))),
        "vel" => {
            for k in 0..D {
                for i in 0..n {
                    p.vel[k][i] = value(i, k);
                }
                p.vel_pred[k].clone_from(&p.vel[k]);
            }
        }
        "mass" => (0..n).for_each(|i| p.mass[i] = value(i, 0)),
        "u" => {
            (0..n).for_each(|i| p.u[i] = value(i, 0));
            p.u_pred.clone_from(&p.u);
        }
        "h" => (0..n).for_each(|i| p.h[i] = value(i, 0)),
        _ => unreachable!("checked against WRITABLE"),
    }
    if let Err(e) = s.particles.validate(&s.domain, true) {
        s.particles = before;
        return Err(Error::input(e));
    }
    Ok(())
}

fn p_id<T: Real, const D: usize>(p: &Particles<T, D>, i: usize) -> usize {
    p.id[i] as usize
}

/// Takes the external acceleration `e` (by id) out of the accelerations.
pub fn subtract_external<T: Real, const D: usize>(p: &mut Particles<T, D>, e: &[Vec<T>; D]) {
    for i in 0..p.len() {
        let id = p.id[i] as usize;
        for k in 0..D {
            p.acc[k][i] -= e[k][id];
        }
    }
}

pub fn interpolate<T: Real, const D: usize>(
    s: &Simulation<T, D>,
    field: &str,
    points: &[f64],
) -> Result<Vec<f64>> {
    if width(field, D)? != 1 || field == "ext_acc" {
        return Err(Error::argument(format!(
            "interpolate: {field:?} is not a scalar field; the scalar fields are {}",
            FIELDS
                .iter()
                .filter(|f| width(f, 2).ok() == Some(1))
                .copied()
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if !points.len().is_multiple_of(D) {
        return Err(Error::argument(format!(
            "points: {} values is not a whole number of {D}D points",
            points.len()
        )));
    }
    let pts: Vec<[f64; D]> = points
        .chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect();
    let col = columns(s, field)?[0];
    simd_sph::interpolate::at_points(&s.particles, &s.domain, s.config.kernel, col, &pts).map_err(
        |e| match e {
            simd_sph::Error::InvalidConfig { name: "points", .. } => Error::argument(e.to_string()),
            e => Error::input(e),
        },
    )
}
