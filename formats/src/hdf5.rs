//! HDF5 snapshots in the SWIFT/GADGET layout (feature `hdf5`).
//!
//! Written: group `Header` (BoxSize, Time, NumPart_ThisFile, NumPart_Total,
//! NumPart_Total_HighWord, MassTable, NumFilesPerSnapshot, Dimension,
//! Flag_Entropy_ICs, Flag_DoublePrecision, plus our Step and Periodic),
//! group `PartType0` (Coordinates and Velocities N x 3 with zeros beyond
//! the dimension, Masses, InternalEnergy, SmoothingLength, Density,
//! Pressure, ParticleIDs; all f64 except the u64 ids), group
//! `HydroScheme` naming the kernel and its support convention, and group
//! `Units` (all 1.0: the units are the caller's).
//!
//! Read: the same layout, so initial conditions made for SWIFT or GADGET
//! load too: 1D, 2D or 3D (from `Dimension`, the Coordinates shape N x dim,
//! or BoxSize), f32 or f64, SWIFT's plural names (InternalEnergies,
//! SmoothingLengths, Densities, Pressures), SmoothingLength, Density and
//! Pressure optional, Masses optional when `MassTable[0]` is set. Every
//! error names the file, the dataset or attribute and, for values, the
//! particle.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use h5::types::{FixedAscii, FixedUnicode, TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5_metno as h5;

use crate::atomic;
use crate::snapshot::{Field, Snapshot, SnapshotError, DEFAULT_GAMMA};

pub use crate::snapshot::SWIFT_CUBIC_GAMMA;

/// Text of the `HydroScheme` attribute "Kernel function", as SWIFT spells
/// the M4 cubic spline.
pub const KERNEL_NAME: &str = "Cubic spline (M4)";

/// Value of the `Convention` attribute of our SmoothingLength dataset; a
/// file carrying it is read with the support-radius meaning.
pub const SUPPORT_RADIUS: &str = "support radius";

const SUPPORT_TEXT: &str = "SmoothingLength is the kernel support radius H of the M4 cubic \
spline: W(r, H) = 0 for r >= H. This is GADGET-2's convention (factor 1). SWIFT's \
smoothing length is H / kernel_gamma, kernel_gamma = 1.732051 (1D), 1.778002 (2D), \
1.825742 (3D), see 'Kernel gamma (SWIFT H/h)'. Monaghan's h (support 2h) is H / 2.";

const UNITS_TEXT: &str = "simd-sph has no units of its own: all quantities are in the \
units of the caller's initial conditions, so every unit here is written as 1.0.";

/// What the values in a file's SmoothingLength dataset mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HConvention {
    /// Our marker attribute, else SWIFT's if the file has SWIFT's
    /// `HydroScheme` "Kernel function" (cubic spline only), else the
    /// support radius as in GADGET.
    #[default]
    Auto,
    /// Kernel support radius (GADGET, simd-sph).
    SupportRadius,
    /// SWIFT's h = H / kernel_gamma of the cubic spline.
    SwiftCubic,
}

#[derive(Debug)]
pub struct Hdf5Error {
    pub path: PathBuf,
    pub kind: Hdf5ErrorKind,
}

#[derive(Debug)]
pub enum Hdf5ErrorKind {
    Io(io::Error),
    /// The HDF5 library failed on `object` (open, read or write; a
    /// truncated or non-HDF5 file shows up here).
    Library {
        object: String,
        message: String,
    },
    MissingGroup(String),
    /// A required dataset is absent; `note` says why it is required.
    MissingDataset {
        dataset: String,
        note: &'static str,
    },
    /// A dataset or attribute does not have a usable shape.
    Shape {
        object: String,
        shape: Vec<usize>,
        expected: String,
    },
    /// A dataset does not have as many particles as Coordinates.
    Length {
        dataset: String,
        expected: usize,
        found: usize,
    },
    /// A dataset or attribute has a type that cannot mean what it should.
    Type {
        object: String,
        found: String,
        expected: &'static str,
    },
    /// A header attribute is inconsistent or describes something this
    /// reader does not support (several files, other particle types, ...).
    Header {
        attribute: String,
        message: String,
    },
    /// A particle value breaks its rule.
    Value {
        dataset: String,
        index: usize,
        component: Option<usize>,
        value: f64,
        rule: &'static str,
    },
    /// The snapshot given to the writer does not fit together.
    Invalid(SnapshotError),
}

impl fmt::Display for Hdf5Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            Hdf5ErrorKind::Io(e) => write!(f, "{p}: {e}"),
            Hdf5ErrorKind::Library { object, message } => {
                write!(f, "{p}: HDF5 error at {object}: {message}")
            }
            Hdf5ErrorKind::MissingGroup(g) => write!(f, "{p}: no group {g}"),
            Hdf5ErrorKind::MissingDataset { dataset, note } => {
                write!(f, "{p}: no dataset {dataset}{note}")
            }
            Hdf5ErrorKind::Shape {
                object,
                shape,
                expected,
            } => write!(f, "{p}: {object} has shape {shape:?}, expected {expected}"),
            Hdf5ErrorKind::Length {
                dataset,
                expected,
                found,
            } => write!(
                f,
                "{p}: {dataset} has {found} particles, Coordinates has {expected}"
            ),
            Hdf5ErrorKind::Type {
                object,
                found,
                expected,
            } => write!(f, "{p}: {object} has type {found}, expected {expected}"),
            Hdf5ErrorKind::Header { attribute, message } => {
                write!(f, "{p}: {attribute}: {message}")
            }
            Hdf5ErrorKind::Value {
                dataset,
                index,
                component,
                value,
                rule,
            } => {
                write!(f, "{p}: {dataset}[{index}")?;
                if let Some(c) = component {
                    write!(f, ", {c}")?;
                }
                write!(f, "] (particle {index}) = {value} {rule}")
            }
            Hdf5ErrorKind::Invalid(e) => write!(f, "{p}: cannot write snapshot: {e}"),
        }
    }
}

impl std::error::Error for Hdf5Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            Hdf5ErrorKind::Io(e) => Some(e),
            Hdf5ErrorKind::Invalid(e) => Some(e),
            _ => None,
        }
    }
}

/// Error constructor bound to one file.
struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn err(&self, kind: Hdf5ErrorKind) -> Hdf5Error {
        Hdf5Error {
            path: self.path.to_path_buf(),
            kind,
        }
    }

    fn lib(&self, object: &str) -> impl Fn(h5::Error) -> Hdf5Error + '_ {
        let object = object.to_string();
        move |e| {
            self.err(Hdf5ErrorKind::Library {
                object: object.clone(),
                message: e.to_string(),
            })
        }
    }

    fn header(&self, attribute: &str, message: String) -> Hdf5Error {
        self.err(Hdf5ErrorKind::Header {
            attribute: attribute.to_string(),
            message,
        })
    }
}

const GAS: &str = "PartType0";

fn dataset_name(field: Field) -> &'static str {
    match field {
        Field::Id => "ParticleIDs",
        Field::Pos(_) => "Coordinates",
        Field::Vel(_) => "Velocities",
        Field::Mass => "Masses",
        Field::U => "InternalEnergy",
        Field::H => "SmoothingLength",
        Field::Rho => "Density",
        Field::P => "Pressure",
    }
}

// ---------------------------------------------------------------- writing

fn attr_f64(loc: &h5::Location, name: &str, v: &[f64], cx: &Ctx) -> Result<(), Hdf5Error> {
    let a = loc
        .new_attr::<f64>()
        .shape(v.len())
        .create(name)
        .map_err(cx.lib(name))?;
    a.write_raw(v).map_err(cx.lib(name))
}

fn attr_scalar<T: h5::H5Type>(
    loc: &h5::Location,
    name: &str,
    v: T,
    cx: &Ctx,
) -> Result<(), Hdf5Error> {
    let a = loc
        .new_attr::<T>()
        .shape(())
        .create(name)
        .map_err(cx.lib(name))?;
    a.write_scalar(&v).map_err(cx.lib(name))
}

fn attr_array<T: h5::H5Type>(
    loc: &h5::Location,
    name: &str,
    v: &[T],
    cx: &Ctx,
) -> Result<(), Hdf5Error> {
    let a = loc
        .new_attr::<T>()
        .shape(v.len())
        .create(name)
        .map_err(cx.lib(name))?;
    a.write_raw(v).map_err(cx.lib(name))
}

fn attr_str(loc: &h5::Location, name: &str, v: &str, cx: &Ctx) -> Result<(), Hdf5Error> {
    let s = VarLenUnicode::from_str(v).map_err(|e| cx.header(name, e.to_string()))?;
    attr_scalar(loc, name, s, cx)
}

fn write_f64(
    group: &h5::Group,
    name: &str,
    shape: &[usize],
    data: &[f64],
    description: &str,
    cx: &Ctx,
) -> Result<h5::Dataset, Hdf5Error> {
    let object = format!("{GAS}/{name}");
    let ds = group
        .new_dataset::<f64>()
        .shape(shape)
        .create(name)
        .map_err(cx.lib(&object))?;
    if !data.is_empty() {
        ds.write_raw(data).map_err(cx.lib(&object))?;
    }
    attr_str(&ds, "Description", description, cx)?;
    Ok(ds)
}

/// Interleaves up to three component arrays into N x 3 rows, zeros beyond
/// the dimension (as SWIFT and GADGET store 2D runs).
fn rows3(v: &[Vec<f64>; 3], n: usize, dim: usize) -> Vec<f64> {
    let mut out = vec![0.0; 3 * n];
    for (k, comp) in v.iter().enumerate().take(dim) {
        for (i, &x) in comp.iter().enumerate() {
            out[3 * i + k] = x;
        }
    }
    out
}

/// Writes `snap` in the SWIFT/GADGET layout (f64 throughout, u64 ids).
/// Only the shape is checked, so a NaN state can be dumped; an existing
/// file is replaced only once the new one is complete and closed.
pub fn write_snapshot(path: &Path, snap: &Snapshot) -> Result<(), Hdf5Error> {
    let cx = Ctx { path };
    snap.check_shape()
        .map_err(|e| cx.err(Hdf5ErrorKind::Invalid(e)))?;
    atomic::replace_with(
        path,
        |e| cx.err(Hdf5ErrorKind::Io(e)),
        |tmp| {
            let file = h5::File::create(tmp).map_err(cx.lib("/"))?;
            write_contents(&file, snap, &cx)?;
            file.close().map_err(cx.lib("/"))
        },
    )
}

fn write_contents(file: &h5::File, snap: &Snapshot, cx: &Ctx) -> Result<(), Hdf5Error> {
    let n = snap.len();
    let dim = snap.dim;

    let header = file.create_group("Header").map_err(cx.lib("Header"))?;
    let low = (n as u64 & 0xffff_ffff) as u32;
    let high = (n as u64 >> 32) as u32;
    let count = [low, 0, 0, 0, 0, 0];
    let mut box_size = [0.0; 3];
    box_size[..dim].copy_from_slice(&snap.box_size[..dim]);
    attr_f64(&header, "BoxSize", &box_size, cx)?;
    attr_scalar(&header, "Time", snap.time, cx)?;
    // GADGET's NumPart_ThisFile is 32-bit; more particles in one file
    // would not fit its readers anyway, so it holds the low word too.
    attr_array(&header, "NumPart_ThisFile", &count, cx)?;
    attr_array(&header, "NumPart_Total", &count, cx)?;
    attr_array(
        &header,
        "NumPart_Total_HighWord",
        &[high, 0, 0, 0, 0, 0],
        cx,
    )?;
    attr_f64(&header, "MassTable", &[0.0; 6], cx)?;
    attr_scalar(&header, "NumFilesPerSnapshot", 1i32, cx)?;
    attr_scalar(&header, "Dimension", dim as i32, cx)?;
    attr_array(&header, "Flag_Entropy_ICs", &[0i32; 6], cx)?;
    attr_scalar(&header, "Flag_DoublePrecision", 1i32, cx)?;
    attr_scalar(&header, "Step", snap.step, cx)?;
    let periodic = snap.periodic.map(i32::from);
    attr_array(&header, "Periodic", &periodic, cx)?;
    attr_str(&header, "Code", "simd-sph", cx)?;

    let hydro = file
        .create_group("HydroScheme")
        .map_err(cx.lib("HydroScheme"))?;
    attr_str(&hydro, "Kernel function", KERNEL_NAME, cx)?;
    attr_str(&hydro, "Kernel support", SUPPORT_TEXT, cx)?;
    attr_scalar(
        &hydro,
        "Kernel gamma (SWIFT H/h)",
        SWIFT_CUBIC_GAMMA[dim - 1],
        cx,
    )?;
    attr_scalar(&hydro, "Adiabatic index", snap.gamma, cx)?;
    attr_scalar(&hydro, "Dimension", dim as i32, cx)?;
    attr_str(&hydro, "Scheme", "simd-sph SPH", cx)?;

    let units = file.create_group("Units").map_err(cx.lib("Units"))?;
    for name in [
        "Unit mass in cgs (U_M)",
        "Unit length in cgs (U_L)",
        "Unit time in cgs (U_t)",
        "Unit current in cgs (U_I)",
        "Unit temperature in cgs (U_T)",
    ] {
        attr_scalar(&units, name, 1.0f64, cx)?;
    }
    attr_str(&units, "Note", UNITS_TEXT, cx)?;

    let gas = file.create_group(GAS).map_err(cx.lib(GAS))?;
    let zeros = "components beyond Header/Dimension are 0";
    write_f64(
        &gas,
        "Coordinates",
        &[n, 3],
        &rows3(&snap.pos, n, dim),
        &format!("Positions; {zeros}"),
        cx,
    )?;
    write_f64(
        &gas,
        "Velocities",
        &[n, 3],
        &rows3(&snap.vel, n, dim),
        &format!("Velocities; {zeros}"),
        cx,
    )?;
    write_f64(&gas, "Masses", &[n], &snap.mass, "Particle masses", cx)?;
    write_f64(
        &gas,
        "InternalEnergy",
        &[n],
        &snap.u,
        "Specific internal energy (not entropy: Header/Flag_Entropy_ICs is 0)",
        cx,
    )?;
    if let Some(h) = &snap.h {
        let ds = write_f64(
            &gas,
            "SmoothingLength",
            &[n],
            h,
            "Kernel support radius H (W = 0 for r >= H), see HydroScheme/Kernel support",
            cx,
        )?;
        attr_str(&ds, "Convention", SUPPORT_RADIUS, cx)?;
    }
    if let Some(rho) = &snap.rho {
        write_f64(&gas, "Density", &[n], rho, "SPH density", cx)?;
    }
    if let Some(p) = &snap.p {
        write_f64(&gas, "Pressure", &[n], p, "Pressure", cx)?;
    }
    let ids = gas
        .new_dataset::<u64>()
        .shape(n)
        .create("ParticleIDs")
        .map_err(cx.lib("PartType0/ParticleIDs"))?;
    if n > 0 {
        ids.write_raw(&snap.id)
            .map_err(cx.lib("PartType0/ParticleIDs"))?;
    }
    attr_str(&ids, "Description", "Unique particle identifiers", cx)?;
    Ok(())
}

// ---------------------------------------------------------------- reading

/// Reads a numeric attribute of any integer or float type as f64s.
fn read_attr_f64(loc: &h5::Location, name: &str, cx: &Ctx) -> Result<Option<Vec<f64>>, Hdf5Error> {
    let object = format!("{}/{name}", loc.name().trim_start_matches('/'));
    if !loc
        .attr_names()
        .map_err(cx.lib(&object))?
        .iter()
        .any(|a| a == name)
    {
        return Ok(None);
    }
    let attr = loc.attr(name).map_err(cx.lib(&object))?;
    let ty = attr
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(cx.lib(&object))?;
    match ty {
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {}
        other => {
            return Err(cx.err(Hdf5ErrorKind::Type {
                object,
                found: format!("{other:?}"),
                expected: "a number",
            }))
        }
    }
    let v = attr.read_raw::<f64>().map_err(cx.lib(&object))?;
    Ok(Some(v))
}

/// Reads a string attribute stored as fixed or variable length text.
fn read_attr_str(loc: &h5::Location, name: &str, cx: &Ctx) -> Result<Option<String>, Hdf5Error> {
    let object = format!("{}/{name}", loc.name().trim_start_matches('/'));
    if !loc
        .attr_names()
        .map_err(cx.lib(&object))?
        .iter()
        .any(|a| a == name)
    {
        return Ok(None);
    }
    let attr = loc.attr(name).map_err(cx.lib(&object))?;
    let ty = attr
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(cx.lib(&object))?;
    let lib = cx.lib(&object);
    let first = |v: Vec<String>| v.into_iter().next().unwrap_or_default();
    let s = match ty {
        TypeDescriptor::VarLenUnicode => first(
            attr.read_raw::<VarLenUnicode>()
                .map_err(lib)?
                .iter()
                .map(|s| s.as_str().to_string())
                .collect(),
        ),
        TypeDescriptor::VarLenAscii => first(
            attr.read_raw::<VarLenAscii>()
                .map_err(lib)?
                .iter()
                .map(|s| s.as_str().to_string())
                .collect(),
        ),
        TypeDescriptor::FixedAscii(_) => first(
            attr.read_raw::<FixedAscii<1024>>()
                .map_err(lib)?
                .iter()
                .map(|s| s.as_str().to_string())
                .collect(),
        ),
        TypeDescriptor::FixedUnicode(_) => first(
            attr.read_raw::<FixedUnicode<1024>>()
                .map_err(lib)?
                .iter()
                .map(|s| s.as_str().to_string())
                .collect(),
        ),
        other => {
            return Err(cx.err(Hdf5ErrorKind::Type {
                object,
                found: format!("{other:?}"),
                expected: "a string",
            }))
        }
    };
    Ok(Some(s))
}

/// The gas dataset under the first of `names` that exists.
fn find_dataset(
    gas: &h5::Group,
    names: &[&str],
) -> Option<(String, Result<h5::Dataset, h5::Error>)> {
    names
        .iter()
        .find(|n| gas.link_exists(n))
        .map(|n| (format!("{GAS}/{n}"), gas.dataset(n)))
}

fn check_numeric(ds: &h5::Dataset, object: &str, cx: &Ctx) -> Result<TypeDescriptor, Hdf5Error> {
    let ty = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(cx.lib(object))?;
    match ty {
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            Ok(ty)
        }
        other => Err(cx.err(Hdf5ErrorKind::Type {
            object: object.to_string(),
            found: format!("{other:?}"),
            expected: "a numeric type",
        })),
    }
}

/// A per-particle scalar dataset with `n` entries (shape N or N x 1).
fn read_scalar_dataset(
    gas: &h5::Group,
    names: &[&str],
    n: usize,
    cx: &Ctx,
) -> Result<Option<Vec<f64>>, Hdf5Error> {
    let Some((object, ds)) = find_dataset(gas, names) else {
        return Ok(None);
    };
    let ds = ds.map_err(cx.lib(&object))?;
    check_numeric(&ds, &object, cx)?;
    let shape = ds.shape();
    let ok = matches!(shape[..], [_] | [_, 1]);
    if !ok {
        return Err(cx.err(Hdf5ErrorKind::Shape {
            object,
            shape,
            expected: "N or N x 1".into(),
        }));
    }
    if shape[0] != n {
        return Err(cx.err(Hdf5ErrorKind::Length {
            dataset: object,
            expected: n,
            found: shape[0],
        }));
    }
    let v = ds.read_raw::<f64>().map_err(cx.lib(&object))?;
    check_finite(&object, &v, 1, cx)?;
    Ok(Some(v))
}

fn check_finite(object: &str, v: &[f64], width: usize, cx: &Ctx) -> Result<(), Hdf5Error> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(at) => Err(cx.err(Hdf5ErrorKind::Value {
            dataset: object.to_string(),
            index: at / width,
            component: (width > 1).then_some(at % width),
            value: v[at],
            rule: "is not finite",
        })),
    }
}

/// An N x k vector dataset (k = 1..3, or shape N for 1D), split into
/// `dim` component arrays; components beyond `dim` must be zero.
fn read_vector_dataset(
    gas: &h5::Group,
    name: &str,
    dim: usize,
    n: usize,
    cx: &Ctx,
) -> Result<[Vec<f64>; 3], Hdf5Error> {
    let object = format!("{GAS}/{name}");
    let ds = gas.dataset(name).map_err(cx.lib(&object))?;
    check_numeric(&ds, &object, cx)?;
    let shape = ds.shape();
    let width = match shape[..] {
        [_] => 1,
        [_, k] => k,
        _ => 0,
    };
    if !(1..=3).contains(&width) {
        return Err(cx.err(Hdf5ErrorKind::Shape {
            object,
            shape,
            expected: format!("N x {dim} or N x 3"),
        }));
    }
    if shape[0] != n {
        return Err(cx.err(Hdf5ErrorKind::Length {
            dataset: object,
            expected: n,
            found: shape[0],
        }));
    }
    if width < dim {
        return Err(cx.err(Hdf5ErrorKind::Shape {
            object,
            shape,
            expected: format!("at least {dim} columns for Header/Dimension {dim}"),
        }));
    }
    let flat = ds.read_raw::<f64>().map_err(cx.lib(&object))?;
    check_finite(&object, &flat, width, cx)?;
    let mut out: [Vec<f64>; 3] = Default::default();
    for (k, comp) in out.iter_mut().enumerate().take(dim) {
        *comp = flat.iter().skip(k).step_by(width).copied().collect();
    }
    for (at, &v) in flat.iter().enumerate() {
        if at % width >= dim && v != 0.0 {
            return Err(cx.err(Hdf5ErrorKind::Value {
                dataset: object,
                index: at / width,
                component: Some(at % width),
                value: v,
                rule: "is not 0 beyond the dimension of the file",
            }));
        }
    }
    Ok(out)
}

fn read_ids(gas: &h5::Group, n: usize, cx: &Ctx) -> Result<Vec<u64>, Hdf5Error> {
    let Some((object, ds)) = find_dataset(gas, &["ParticleIDs"]) else {
        return Err(cx.err(Hdf5ErrorKind::MissingDataset {
            dataset: format!("{GAS}/ParticleIDs"),
            note: "",
        }));
    };
    let ds = ds.map_err(cx.lib(&object))?;
    let shape = ds.shape();
    if !matches!(shape[..], [_] | [_, 1]) {
        return Err(cx.err(Hdf5ErrorKind::Shape {
            object,
            shape,
            expected: "N".into(),
        }));
    }
    if shape[0] != n {
        return Err(cx.err(Hdf5ErrorKind::Length {
            dataset: object,
            expected: n,
            found: shape[0],
        }));
    }
    match check_numeric(&ds, &object, cx)? {
        TypeDescriptor::Unsigned(_) => ds.read_raw::<u64>().map_err(cx.lib(&object)),
        TypeDescriptor::Integer(_) => {
            let v = ds.read_raw::<i64>().map_err(cx.lib(&object))?;
            match v.iter().position(|&x| x < 0) {
                Some(at) => Err(cx.err(Hdf5ErrorKind::Value {
                    dataset: object,
                    index: at,
                    component: None,
                    value: v[at] as f64,
                    rule: "is negative",
                })),
                None => Ok(v.into_iter().map(|x| x as u64).collect()),
            }
        }
        other => Err(cx.err(Hdf5ErrorKind::Type {
            object,
            found: format!("{other:?}"),
            expected: "an integer type",
        })),
    }
}

/// Dimension from `Header/Dimension`, else from a Coordinates shape
/// N x 1 or N x 2 (or N), else from BoxSize (2 entries, or a zero third
/// entry, mean 2D), else 3.
fn find_dim(
    header: &h5::Group,
    coords_shape: &[usize],
    box_attr: &Option<Vec<f64>>,
    cx: &Ctx,
) -> Result<usize, Hdf5Error> {
    if let Some(v) = read_attr_f64(header, "Dimension", cx)? {
        return match v[..] {
            [d] if d == 1.0 || d == 2.0 || d == 3.0 => Ok(d as usize),
            _ => Err(cx.header("Header/Dimension", format!("{v:?} is not one of 1, 2, 3"))),
        };
    }
    match coords_shape {
        [_] => return Ok(1),
        [_, k @ (1 | 2)] => return Ok(*k),
        _ => {}
    }
    Ok(match box_attr.as_deref() {
        Some([_]) | None => 3,
        Some([_, _]) => 2,
        Some([_, y, z]) if *z == 0.0 => {
            if *y == 0.0 {
                1
            } else {
                2
            }
        }
        Some(_) => 3,
    })
}

/// Reads a snapshot or initial conditions in the SWIFT/GADGET layout,
/// with SmoothingLength read as [`HConvention::Auto`] says. See the
/// module documentation for what is accepted; the result is validated.
pub fn read_snapshot(path: &Path) -> Result<Snapshot, Hdf5Error> {
    read_snapshot_with(path, HConvention::Auto)
}

/// [`read_snapshot`] with an explicit SmoothingLength convention, for IC
/// files made for SWIFT that do not say so.
pub fn read_snapshot_with(path: &Path, convention: HConvention) -> Result<Snapshot, Hdf5Error> {
    let cx = &Ctx { path };
    if !path.exists() {
        return Err(cx.err(Hdf5ErrorKind::Io(io::Error::new(
            io::ErrorKind::NotFound,
            "no such file",
        ))));
    }
    let file = h5::File::open(path).map_err(cx.lib("/"))?;
    if !file.link_exists("Header") {
        return Err(cx.err(Hdf5ErrorKind::MissingGroup("Header".into())));
    }
    if !file.link_exists(GAS) {
        return Err(cx.err(Hdf5ErrorKind::MissingGroup(GAS.into())));
    }
    let header = file.group("Header").map_err(cx.lib("Header"))?;
    let gas = file.group(GAS).map_err(cx.lib(GAS))?;

    if let Some(v) = read_attr_f64(&header, "NumFilesPerSnapshot", cx)? {
        if v.first() != Some(&1.0) {
            return Err(cx.header(
                "Header/NumFilesPerSnapshot",
                format!("{v:?}: only single-file snapshots are supported"),
            ));
        }
    }
    if let Some(v) = read_attr_f64(&header, "Flag_Entropy_ICs", cx)? {
        if v.first().is_some_and(|&f| f != 0.0) {
            return Err(cx.header(
                "Header/Flag_Entropy_ICs",
                "is set: InternalEnergy holds entropy, which is not supported".into(),
            ));
        }
    }

    if !gas.link_exists("Coordinates") {
        return Err(cx.err(Hdf5ErrorKind::MissingDataset {
            dataset: format!("{GAS}/Coordinates"),
            note: "",
        }));
    }
    let coords = gas
        .dataset("Coordinates")
        .map_err(cx.lib("PartType0/Coordinates"))?;
    let coords_shape = coords.shape();
    let n = coords_shape.first().copied().unwrap_or(0);

    if let Some(v) = read_attr_f64(&header, "NumPart_ThisFile", cx)? {
        let first = v.first().copied().unwrap_or(0.0);
        // SWIFT stores the full count, GADGET its low 32 bits.
        let low = (n as u64 & 0xffff_ffff) as f64;
        if first != n as f64 && first != low {
            return Err(cx.header(
                "Header/NumPart_ThisFile",
                format!("[0] = {first}, but PartType0/Coordinates has {n} particles"),
            ));
        }
        if let Some(t) = v.iter().skip(1).position(|&c| c != 0.0) {
            return Err(cx.header(
                "Header/NumPart_ThisFile",
                format!(
                    "[{}] = {}: only gas (PartType0) is supported",
                    t + 1,
                    v[t + 1]
                ),
            ));
        }
    }
    if let Some(v) = read_attr_f64(&header, "NumPart_Total", cx)? {
        let high = read_attr_f64(&header, "NumPart_Total_HighWord", cx)?
            .and_then(|h| h.first().copied())
            .unwrap_or(0.0);
        let total = v.first().copied().unwrap_or(0.0) + high * 4294967296.0;
        if total != n as f64 {
            return Err(cx.header(
                "Header/NumPart_Total",
                format!("[0] (with HighWord) = {total}, but this single file has {n} particles"),
            ));
        }
    }

    let box_attr = read_attr_f64(&header, "BoxSize", cx)?;
    let dim = find_dim(&header, &coords_shape, &box_attr, cx)?;
    let mut snap = Snapshot::zeroed(dim, 0);
    if let Some(b) = &box_attr {
        let b3 = match b[..] {
            [s] => [s, s, s],
            [x, y] => [x, y, 0.0],
            [x, y, z] => [x, y, z],
            _ => {
                return Err(cx.err(Hdf5ErrorKind::Shape {
                    object: "Header/BoxSize".into(),
                    shape: vec![b.len()],
                    expected: "1, 2 or 3 values".into(),
                }))
            }
        };
        snap.box_size[..dim].copy_from_slice(&b3[..dim]);
    }
    match read_attr_f64(&header, "Periodic", cx)? {
        Some(p) if p.len() == 3 => {
            for (flag, &v) in snap.periodic.iter_mut().zip(&p).take(dim) {
                *flag = v != 0.0;
            }
        }
        Some(p) => {
            return Err(cx.err(Hdf5ErrorKind::Shape {
                object: "Header/Periodic".into(),
                shape: vec![p.len()],
                expected: "3 values".into(),
            }))
        }
        // GADGET and SWIFT files do not say; a box length means periodic.
        None => {
            for k in 0..dim {
                snap.periodic[k] = snap.box_size[k] > 0.0;
            }
        }
    }
    let one = |name: &str| -> Result<Option<f64>, Hdf5Error> {
        Ok(match read_attr_f64(&header, name, cx)? {
            None => None,
            Some(v) if v.len() == 1 => Some(v[0]),
            Some(v) => {
                return Err(cx.err(Hdf5ErrorKind::Shape {
                    object: format!("Header/{name}"),
                    shape: vec![v.len()],
                    expected: "a single value".into(),
                }))
            }
        })
    };
    snap.time = one("Time")?.unwrap_or(0.0);
    if let Some(s) = one("Step")? {
        if !(s >= 0.0 && s.fract() == 0.0) {
            return Err(cx.header("Header/Step", format!("{s} is not a step count")));
        }
        snap.step = s as u64;
    }
    let hydro = file
        .link_exists("HydroScheme")
        .then(|| file.group("HydroScheme"))
        .transpose()
        .map_err(cx.lib("HydroScheme"))?;
    snap.gamma = match &hydro {
        Some(g) => read_attr_f64(g, "Adiabatic index", cx)?.and_then(|v| v.first().copied()),
        None => None,
    }
    .unwrap_or(DEFAULT_GAMMA);

    snap.pos = read_vector_dataset(&gas, "Coordinates", dim, n, cx)?;
    if !gas.link_exists("Velocities") {
        return Err(cx.err(Hdf5ErrorKind::MissingDataset {
            dataset: format!("{GAS}/Velocities"),
            note: "",
        }));
    }
    snap.vel = read_vector_dataset(&gas, "Velocities", dim, n, cx)?;
    snap.id = read_ids(&gas, n, cx)?;

    snap.mass = match read_scalar_dataset(&gas, &["Masses"], n, cx)? {
        Some(m) => m,
        None => {
            let table = read_attr_f64(&header, "MassTable", cx)?.unwrap_or_default();
            match table.first() {
                Some(&m) if m != 0.0 => vec![m; n],
                _ => {
                    return Err(cx.err(Hdf5ErrorKind::MissingDataset {
                        dataset: format!("{GAS}/Masses"),
                        note: " and Header/MassTable[0] is not set",
                    }))
                }
            }
        }
    };
    snap.u = read_scalar_dataset(&gas, &["InternalEnergy", "InternalEnergies"], n, cx)?
        .ok_or_else(|| {
            cx.err(Hdf5ErrorKind::MissingDataset {
                dataset: format!("{GAS}/InternalEnergy"),
                note: " (nor InternalEnergies)",
            })
        })?;
    snap.rho = read_scalar_dataset(&gas, &["Density", "Densities"], n, cx)?;
    snap.p = read_scalar_dataset(&gas, &["Pressure", "Pressures"], n, cx)?;
    snap.h = read_scalar_dataset(&gas, &["SmoothingLength", "SmoothingLengths"], n, cx)?;
    if let Some(h) = &mut snap.h {
        let factor = h_factor(&gas, hydro.as_ref(), dim, convention, cx)?;
        if factor != 1.0 {
            h.iter_mut().for_each(|x| *x *= factor);
        }
    }

    snap.validate().map_err(|e| match e {
        SnapshotError::Value {
            field,
            index,
            value,
            rule,
            ..
        } => {
            let dataset = match field {
                Field::Mass if !gas.link_exists("Masses") => "Header/MassTable[0]".to_string(),
                _ => format!("{GAS}/{}", dataset_name(field)),
            };
            let component = match field {
                Field::Pos(k) | Field::Vel(k) => Some(k),
                _ => None,
            };
            cx.err(Hdf5ErrorKind::Value {
                dataset,
                index,
                component,
                value,
                rule,
            })
        }
        SnapshotError::Header { name, value, rule } => {
            let attribute = match name {
                "time" => "Header/Time",
                "gamma" => "HydroScheme/Adiabatic index",
                _ => "Header/BoxSize",
            };
            cx.header(attribute, format!("{name} = {value} {rule}"))
        }
        other => cx.err(Hdf5ErrorKind::Invalid(other)),
    })?;
    Ok(snap)
}

/// What the file itself says its SmoothingLength means: our `Convention`
/// attribute (support radius) or SWIFT's `HydroScheme` "Kernel function"
/// (SWIFT's h); None when it says nothing, as SWIFT's makeIC files, so
/// that the caller can choose (`--h-convention`).
pub fn stated_h_convention(path: &Path) -> Result<Option<HConvention>, Hdf5Error> {
    let cx = &Ctx { path };
    let file = h5::File::open(path).map_err(cx.lib("/"))?;
    if !file.link_exists(GAS) {
        return Err(cx.err(Hdf5ErrorKind::MissingGroup(GAS.into())));
    }
    let gas = file.group(GAS).map_err(cx.lib(GAS))?;
    if let Some((name, ds)) = find_dataset(&gas, &["SmoothingLength", "SmoothingLengths"]) {
        let ds = ds.map_err(cx.lib(&name))?;
        if read_attr_str(&ds, "Convention", cx)?.as_deref() == Some(SUPPORT_RADIUS) {
            return Ok(Some(HConvention::SupportRadius));
        }
    }
    if file.link_exists("HydroScheme") {
        let hydro = file.group("HydroScheme").map_err(cx.lib("HydroScheme"))?;
        if read_attr_str(&hydro, "Kernel function", cx)?.is_some() {
            return Ok(Some(HConvention::SwiftCubic));
        }
    }
    Ok(None)
}

/// Factor from the file's SmoothingLength to the support radius.
fn h_factor(
    gas: &h5::Group,
    hydro: Option<&h5::Group>,
    dim: usize,
    convention: HConvention,
    cx: &Ctx,
) -> Result<f64, Hdf5Error> {
    let swift = SWIFT_CUBIC_GAMMA[dim - 1];
    match convention {
        HConvention::SupportRadius => return Ok(1.0),
        HConvention::SwiftCubic => return Ok(swift),
        HConvention::Auto => {}
    }
    let Some((name, ds)) = find_dataset(gas, &["SmoothingLength", "SmoothingLengths"]) else {
        return Ok(1.0);
    };
    let ds = ds.map_err(cx.lib(&name))?;
    if read_attr_str(&ds, "Convention", cx)?.as_deref() == Some(SUPPORT_RADIUS) {
        return Ok(1.0);
    }
    let kernel = match hydro {
        Some(g) => read_attr_str(g, "Kernel function", cx)?,
        None => None,
    };
    match kernel {
        None => Ok(1.0),
        Some(k) if k.to_ascii_lowercase().starts_with("cubic spline") => Ok(swift),
        Some(k) => Err(cx.header(
            "HydroScheme/Kernel function",
            format!(
                "'{k}': a SWIFT file with another kernel than the cubic spline; \
                 pass an explicit HConvention"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::tests::{assert_bitwise_eq, sample};
    use std::fs;

    /// The HDF5 C library misbehaves when one process opens files from
    /// several threads at once (spurious "unable to lock file" and wrong
    /// error kinds, seen in about half of parallel runs): the HDF5 tests
    /// take turns. The command line does its HDF5 I/O from one thread.
    fn serial() -> std::sync::MutexGuard<'static, ()> {
        static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
        LOCK.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn tmp() -> tempfile::TempDir {
        tempfile::tempdir().unwrap()
    }

    #[test]
    fn write_then_read_is_bitwise_equal() {
        let _serial = serial();
        let dir = tmp();
        for dim in 1..=3 {
            for n in [0, 1, 33] {
                let s = sample(dim, n);
                let p = dir.path().join(format!("s{dim}_{n}.hdf5"));
                write_snapshot(&p, &s).unwrap();
                assert_bitwise_eq(&read_snapshot(&p).unwrap(), &s);
            }
        }
        let mut s = sample(2, 5);
        s.h = None;
        s.rho = None;
        s.p = None;
        let p = dir.path().join("bare.hdf5");
        write_snapshot(&p, &s).unwrap();
        assert_bitwise_eq(&read_snapshot(&p).unwrap(), &s);
        // Only the target remains, no temporary files.
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 10);
    }

    /// Writes an IC file the way GADGET/SWIFT tools do (f32 data, 32-bit
    /// counts, no SmoothingLength) for 2D or 3D.
    fn hand_made_ic(path: &Path, dim: usize, with_masses: bool) -> (Vec<f32>, Vec<f32>) {
        let n = 6usize;
        let f = h5::File::create(path).unwrap();
        let h = f.create_group("Header").unwrap();
        if dim == 2 {
            // SWIFT 2D style: Dimension attribute, BoxSize with 3 entries.
            h.new_attr::<i32>()
                .shape(())
                .create("Dimension")
                .unwrap()
                .write_scalar(&2)
                .unwrap();
            h.new_attr::<f64>()
                .shape(3)
                .create("BoxSize")
                .unwrap()
                .write_raw(&[2.0, 1.0, 1.0])
                .unwrap();
        } else {
            // GADGET style: scalar BoxSize, no Dimension.
            h.new_attr::<f64>()
                .shape(())
                .create("BoxSize")
                .unwrap()
                .write_scalar(&4.0)
                .unwrap();
        }
        let counts = [n as u32, 0, 0, 0, 0, 0];
        for name in ["NumPart_ThisFile", "NumPart_Total"] {
            h.new_attr::<u32>()
                .shape(6)
                .create(name)
                .unwrap()
                .write_raw(&counts)
                .unwrap();
        }
        h.new_attr::<u32>()
            .shape(6)
            .create("NumPart_Total_HighWord")
            .unwrap()
            .write_raw(&[0u32; 6])
            .unwrap();
        let table = [
            if with_masses { 0.0 } else { 0.25 },
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ];
        h.new_attr::<f64>()
            .shape(6)
            .create("MassTable")
            .unwrap()
            .write_raw(&table)
            .unwrap();
        h.new_attr::<f64>()
            .shape(())
            .create("Time")
            .unwrap()
            .write_scalar(&0.5)
            .unwrap();
        h.new_attr::<i32>()
            .shape(())
            .create("NumFilesPerSnapshot")
            .unwrap()
            .write_scalar(&1)
            .unwrap();
        h.new_attr::<i32>()
            .shape(())
            .create("Flag_Entropy_ICs")
            .unwrap()
            .write_scalar(&0)
            .unwrap();
        let g = f.create_group("PartType0").unwrap();
        let pos: Vec<f32> = (0..3 * n)
            .map(|i| {
                if dim == 2 && i % 3 == 2 {
                    0.0
                } else {
                    0.1 * i as f32
                }
            })
            .collect();
        let vel: Vec<f32> = (0..3 * n)
            .map(|i| {
                if dim == 2 && i % 3 == 2 {
                    0.0
                } else {
                    -0.3 * i as f32
                }
            })
            .collect();
        g.new_dataset::<f32>()
            .shape((n, 3))
            .create("Coordinates")
            .unwrap()
            .write_raw(&pos)
            .unwrap();
        g.new_dataset::<f32>()
            .shape((n, 3))
            .create("Velocities")
            .unwrap()
            .write_raw(&vel)
            .unwrap();
        let ids: Vec<u32> = (1..=n as u32).collect();
        g.new_dataset::<u32>()
            .shape(n)
            .create("ParticleIDs")
            .unwrap()
            .write_raw(&ids)
            .unwrap();
        let u: Vec<f32> = (0..n).map(|i| 1.5 + i as f32).collect();
        // SWIFT's plural spelling.
        g.new_dataset::<f32>()
            .shape(n)
            .create(if dim == 2 {
                "InternalEnergies"
            } else {
                "InternalEnergy"
            })
            .unwrap()
            .write_raw(&u)
            .unwrap();
        if with_masses {
            let m = vec![0.125f32; n];
            g.new_dataset::<f32>()
                .shape(n)
                .create("Masses")
                .unwrap()
                .write_raw(&m)
                .unwrap();
        }
        (pos, vel)
    }

    #[test]
    fn reads_hand_made_swift_2d_and_gadget_3d_ics() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("ic2.hdf5");
        let (pos, vel) = hand_made_ic(&p, 2, true);
        let s = read_snapshot(&p).unwrap();
        assert_eq!(s.dim, 2);
        assert_eq!(s.len(), 6);
        assert_eq!(s.box_size, [2.0, 1.0, 0.0]);
        assert_eq!(s.periodic, [true, true, false]);
        assert_eq!(s.time, 0.5);
        assert_eq!(s.gamma, DEFAULT_GAMMA);
        assert_eq!(s.id, vec![1, 2, 3, 4, 5, 6]);
        assert_eq!(s.pos[1][2], f64::from(pos[3 * 2 + 1]));
        assert_eq!(s.vel[0][5], f64::from(vel[15]));
        assert!(s.pos[2].is_empty());
        assert_eq!(s.mass, vec![0.125; 6]);
        assert_eq!(s.u[3], 4.5);
        assert_eq!(
            (s.h.as_ref(), s.rho.as_ref(), s.p.as_ref()),
            (None, None, None)
        );

        let p = dir.path().join("ic3.hdf5");
        let (pos, _) = hand_made_ic(&p, 3, false);
        let s = read_snapshot(&p).unwrap();
        assert_eq!(s.dim, 3);
        assert_eq!(s.box_size, [4.0; 3]);
        assert_eq!(s.mass, vec![0.25; 6]);
        assert_eq!(s.pos[2][4], f64::from(pos[14]));
        assert_eq!(s.h, None);
    }

    #[test]
    fn coordinates_n_by_dim_and_dimension_from_box() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("nd.hdf5");
        {
            let f = h5::File::create(&p).unwrap();
            let h = f.create_group("Header").unwrap();
            h.new_attr::<f64>()
                .shape(2)
                .create("BoxSize")
                .unwrap()
                .write_raw(&[1.0, 1.0])
                .unwrap();
            let g = f.create_group("PartType0").unwrap();
            for name in ["Coordinates", "Velocities"] {
                g.new_dataset::<f64>()
                    .shape((3, 2))
                    .create(name)
                    .unwrap()
                    .write_raw(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
                    .unwrap();
            }
            for name in ["Masses", "InternalEnergy"] {
                g.new_dataset::<f64>()
                    .shape(3)
                    .create(name)
                    .unwrap()
                    .write_raw(&[1.0, 1.0, 1.0])
                    .unwrap();
            }
            // Signed ids and SWIFT-convention smoothing lengths.
            g.new_dataset::<i64>()
                .shape(3)
                .create("ParticleIDs")
                .unwrap()
                .write_raw(&[7i64, 8, 9])
                .unwrap();
            g.new_dataset::<f64>()
                .shape(3)
                .create("SmoothingLengths")
                .unwrap()
                .write_raw(&[1.0, 2.0, 3.0])
                .unwrap();
        }
        let s = read_snapshot(&p).unwrap();
        assert_eq!(s.dim, 2);
        assert_eq!(s.pos[0], vec![0.1, 0.3, 0.5]);
        assert_eq!(s.pos[1], vec![0.2, 0.4, 0.6]);
        assert_eq!(s.id, vec![7, 8, 9]);
        // No marker, no SWIFT HydroScheme: support radius as written.
        assert_eq!(s.h, Some(vec![1.0, 2.0, 3.0]));
        let s = read_snapshot_with(&p, HConvention::SwiftCubic).unwrap();
        assert_eq!(s.h.unwrap()[1], 2.0 * SWIFT_CUBIC_GAMMA[1]);
    }

    #[test]
    fn swift_output_smoothing_length_is_converted() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("swift.hdf5");
        let mut s = sample(3, 4);
        s.h = Some(vec![1.0; 4]);
        write_snapshot(&p, &s).unwrap();
        {
            // Make it look like SWIFT's output: no marker attribute.
            let f = h5::File::open_rw(&p).unwrap();
            let ds = f.dataset("PartType0/SmoothingLength").unwrap();
            ds.delete_attr("Convention").unwrap();
        }
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.h, Some(vec![SWIFT_CUBIC_GAMMA[2]; 4]));
        let back = read_snapshot_with(&p, HConvention::SupportRadius).unwrap();
        assert_eq!(back.h, Some(vec![1.0; 4]));
    }

    fn kind_of(p: &Path) -> Hdf5ErrorKind {
        let e = read_snapshot(p).unwrap_err();
        assert_eq!(e.path, p);
        let msg = e.to_string();
        assert!(msg.contains(&p.display().to_string()), "{msg}");
        e.kind
    }

    /// Writes a valid 2D snapshot, then lets `edit` break it.
    fn broken(dir: &tempfile::TempDir, name: &str, edit: impl FnOnce(&h5::File)) -> PathBuf {
        let p = dir.path().join(name);
        write_snapshot(&p, &sample(2, 8)).unwrap();
        let f = h5::File::open_rw(&p).unwrap();
        edit(&f);
        f.close().unwrap();
        p
    }

    fn replace_f64(f: &h5::File, name: &str, shape: &[usize], data: &[f64]) {
        let g = f.group("PartType0").unwrap();
        g.unlink(name).unwrap();
        g.new_dataset::<f64>()
            .shape(shape)
            .create(name)
            .unwrap()
            .write_raw(data)
            .unwrap();
    }

    #[test]
    fn truncated_and_foreign_files_are_library_errors() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("t.hdf5");
        write_snapshot(&p, &sample(3, 500)).unwrap();
        let bytes = fs::read(&p).unwrap();
        for cut in [bytes.len() / 2, 100, 0] {
            fs::write(&p, &bytes[..cut]).unwrap();
            assert!(matches!(kind_of(&p), Hdf5ErrorKind::Library { .. }));
        }
        fs::write(&p, "id,x\n1,2\n").unwrap();
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::Library { .. }));
        assert!(matches!(
            kind_of(&dir.path().join("none.hdf5")),
            Hdf5ErrorKind::Io(_)
        ));
    }

    #[test]
    fn missing_groups_and_datasets_are_named() {
        let _serial = serial();
        let dir = tmp();
        for name in ["Velocities", "InternalEnergy", "ParticleIDs", "Coordinates"] {
            let p = broken(&dir, &format!("no{name}.hdf5"), |f| {
                f.group("PartType0").unwrap().unlink(name).unwrap()
            });
            match kind_of(&p) {
                Hdf5ErrorKind::MissingDataset { dataset, .. } => {
                    assert_eq!(dataset, format!("PartType0/{name}"))
                }
                k => panic!("{name}: {k:?}"),
            }
        }
        // Masses missing and MassTable[0] = 0 (as our writer leaves it).
        let p = broken(&dir, "nomass.hdf5", |f| {
            f.group("PartType0").unwrap().unlink("Masses").unwrap()
        });
        match kind_of(&p) {
            Hdf5ErrorKind::MissingDataset { dataset, note } => {
                assert_eq!(dataset, "PartType0/Masses");
                assert!(note.contains("MassTable"));
            }
            k => panic!("{k:?}"),
        }
        let p = broken(&dir, "nogas.hdf5", |f| f.unlink("PartType0").unwrap());
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::MissingGroup(g) if g == "PartType0"));
        let p = broken(&dir, "nohead.hdf5", |f| f.unlink("Header").unwrap());
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::MissingGroup(g) if g == "Header"));
    }

    #[test]
    fn mismatched_lengths_and_shapes_are_named() {
        let _serial = serial();
        let dir = tmp();
        let p = broken(&dir, "len.hdf5", |f| {
            replace_f64(f, "Density", &[7], &[1.0; 7])
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Length {
                dataset,
                expected: 8,
                found: 7,
            } => assert_eq!(dataset, "PartType0/Density"),
            k => panic!("{k:?}"),
        }
        let p = broken(&dir, "vel.hdf5", |f| {
            replace_f64(f, "Velocities", &[9, 3], &[0.0; 27])
        });
        assert!(matches!(
            kind_of(&p),
            Hdf5ErrorKind::Length { found: 9, .. }
        ));
        let p = broken(&dir, "shape.hdf5", |f| {
            replace_f64(f, "Velocities", &[8, 4], &[0.0; 32])
        });
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::Shape { .. }));
        let p = broken(&dir, "count.hdf5", |f| {
            let h = f.group("Header").unwrap();
            h.delete_attr("NumPart_ThisFile").unwrap();
            h.new_attr::<u32>()
                .shape(6)
                .create("NumPart_ThisFile")
                .unwrap()
                .write_raw(&[8u32, 2, 0, 0, 0, 0])
                .unwrap();
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Header { attribute, message } => {
                assert_eq!(attribute, "Header/NumPart_ThisFile");
                assert!(message.contains("[1]"), "{message}");
            }
            k => panic!("{k:?}"),
        }
        // z must be 0 in a 2D file.
        let p = broken(&dir, "z.hdf5", |f| {
            let mut c: Vec<f64> = (0..24)
                .map(|i| if i % 3 == 2 { 0.0 } else { 0.5 })
                .collect();
            c[3 * 5 + 2] = 0.25;
            replace_f64(f, "Coordinates", &[8, 3], &c)
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Value {
                index: 5,
                component: Some(2),
                value,
                ..
            } => assert_eq!(value, 0.25),
            k => panic!("{k:?}"),
        }
    }

    #[test]
    fn bad_values_name_dataset_and_particle() {
        let _serial = serial();
        let dir = tmp();
        let p = broken(&dir, "nan.hdf5", |f| {
            let mut m = vec![0.125; 8];
            m[3] = f64::NAN;
            replace_f64(f, "Masses", &[8], &m)
        });
        let e = read_snapshot(&p).unwrap_err();
        assert!(e.to_string().contains("PartType0/Masses[3]"), "{e}");
        match e.kind {
            Hdf5ErrorKind::Value {
                dataset,
                index: 3,
                component: None,
                value,
                rule,
            } => {
                assert_eq!(dataset, "PartType0/Masses");
                assert!(value.is_nan());
                assert_eq!(rule, "is not finite");
            }
            k => panic!("{k:?}"),
        }
        let p = broken(&dir, "nanpos.hdf5", |f| {
            let mut c: Vec<f64> = (0..24)
                .map(|i| if i % 3 == 2 { 0.0 } else { 0.5 })
                .collect();
            c[3 * 6 + 1] = f64::INFINITY;
            replace_f64(f, "Coordinates", &[8, 3], &c)
        });
        assert!(matches!(
            kind_of(&p),
            Hdf5ErrorKind::Value {
                index: 6,
                component: Some(1),
                ..
            }
        ));
        let p = broken(&dir, "negu.hdf5", |f| {
            let mut u = vec![1.0; 8];
            u[2] = -1.0;
            replace_f64(f, "InternalEnergy", &[8], &u)
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Value {
                dataset, index: 2, ..
            } => {
                assert_eq!(dataset, "PartType0/InternalEnergy")
            }
            k => panic!("{k:?}"),
        }
        let p = broken(&dir, "h0.hdf5", |f| {
            replace_f64(f, "SmoothingLength", &[8], &[0.0; 8])
        });
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::Value { index: 0, .. }));
        let p = broken(&dir, "strid.hdf5", |f| {
            let g = f.group("PartType0").unwrap();
            g.unlink("ParticleIDs").unwrap();
            g.new_dataset::<f64>()
                .shape(8)
                .create("ParticleIDs")
                .unwrap()
                .write_raw(&[1.5; 8])
                .unwrap();
        });
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::Type { .. }));
        let p = broken(&dir, "entropy.hdf5", |f| {
            let h = f.group("Header").unwrap();
            h.delete_attr("Flag_Entropy_ICs").unwrap();
            h.new_attr::<i32>()
                .shape(())
                .create("Flag_Entropy_ICs")
                .unwrap()
                .write_scalar(&1)
                .unwrap();
        });
        assert!(matches!(kind_of(&p), Hdf5ErrorKind::Header { .. }));
    }

    #[test]
    fn failed_write_keeps_the_old_file() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("keep.hdf5");
        let good = sample(2, 4);
        write_snapshot(&p, &good).unwrap();
        let mut bad = sample(2, 4);
        bad.u.pop();
        assert!(matches!(
            write_snapshot(&p, &bad).unwrap_err().kind,
            Hdf5ErrorKind::Invalid(_)
        ));
        assert_bitwise_eq(&read_snapshot(&p).unwrap(), &good);
        let e = write_snapshot(&dir.path().join("no/dir/x.hdf5"), &good).unwrap_err();
        assert!(matches!(e.kind, Hdf5ErrorKind::Io(_)));
    }

    /// Runs formats/tests/check_hdf5.py (h5py) on files. None (skip) when
    /// python3 or h5py is missing, unless SIMD_SPH_REQUIRE_H5PY=1 (CI).
    fn python_check(files: &[PathBuf]) -> Option<std::process::Output> {
        let required = std::env::var("SIMD_SPH_REQUIRE_H5PY").is_ok_and(|v| v == "1");
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_hdf5.py");
        let out = std::process::Command::new("python3")
            .arg(script)
            .args(files)
            .output();
        // The script exits 2 when it cannot import h5py or numpy.
        let missing = match &out {
            Err(_) => true,
            Ok(o) => o.status.code() == Some(2),
        };
        if missing {
            assert!(
                !required,
                "SIMD_SPH_REQUIRE_H5PY=1 but python3 with h5py is missing: {out:?}"
            );
            eprintln!("skipping the h5py check: python3 with h5py and numpy not found");
            return None;
        }
        out.ok()
    }

    #[test]
    fn h5py_accepts_our_files_and_rejects_a_broken_one() {
        let _serial = serial();
        let dir = tmp();
        let mut files = Vec::new();
        for dim in 1..=3 {
            let p = dir.path().join(format!("py{dim}.hdf5"));
            write_snapshot(&p, &sample(dim, 20)).unwrap();
            files.push(p);
        }
        let mut bare = sample(2, 3);
        bare.h = None;
        bare.rho = None;
        bare.p = None;
        files.push(dir.path().join("bare.hdf5"));
        write_snapshot(&files[3], &bare).unwrap();
        let Some(out) = python_check(&files) else {
            return;
        };
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && stdout.matches("OK ").count() == 4,
            "check_hdf5.py failed:\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let p = broken(&dir, "pybad.hdf5", |f| {
            replace_f64(f, "Velocities", &[8, 2], &[0.0; 16])
        });
        let out = python_check(&[p]).unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{stdout}");
        assert!(
            stdout.contains("PartType0/Velocities: shape (8, 2)"),
            "{stdout}"
        );
    }
}
