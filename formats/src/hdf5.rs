//! HDF5 snapshots as SWIFT writes them (feature `hdf5`), so that SWIFT's
//! own tools (swiftsimio, its plotting scripts) and h5py open them.
//!
//! Written, with SWIFT's names, types and one-element-array shapes (the
//! names and layout follow SWIFT's `src/single_io.c`, `src/common_io.c`
//! and `src/hydro/Minimal/hydro_io.h`; see docs/FORMATS.md):
//! * `Header`: BoxSize (3), Time, Dimension, Redshift 0, Scale-factor 1,
//!   Shift (3), NumPart_ThisFile / NumPart_Total / NumPart_Total_HighWord
//!   / TotalNumberOfParticles / MassTable / Flag_Entropy_ICs /
//!   CanHaveTypes (7 particle types, gas only), NumFilesPerSnapshot 1,
//!   ThisFile 0, OutputType "FullVolume", Code "simd-sph"; and ours:
//!   Step, Periodic (3), Flag_DoublePrecision.
//! * `Units` and `InternalCodeUnits`: the cgs value of the unit of mass,
//!   length, time (current, temperature: 1), from [`Units`] (default cgs:
//!   simd-sph itself has no units, the numbers are the caller's).
//! * `Cosmology` ("Cosmological run" 0), `Code`, `Policy`, `Parameters`
//!   (InitialConditions:periodic), `HydroScheme` (Kernel function and
//!   Kernel gamma as SWIFT names them, Dimension, Adiabatic index).
//! * `PartType0`: Coordinates and Velocities N x 3 (zeros beyond the
//!   dimension), Masses, SmoothingLengths, InternalEnergies, Densities,
//!   Pressures (f64), ParticleIDs (u64); each with SWIFT's unit
//!   attributes (U_M/U_L/U_t/U_I/U_T exponents, the conversion factors to
//!   cgs, a-scale and h-scale exponents, the cgs expression, Description).
//!
//! Two conventions differ from simd-sph's own and are undone on reading:
//! * SmoothingLengths holds SWIFT's h = support radius / kernel_gamma,
//!   kernel_gamma of the run's kernel in `HydroScheme/Kernel gamma`
//!   (SWIFT's tools read h this way and know no marker); its
//!   `Convention` attribute says so.
//! * Coordinates lie in [0, BoxSize) as in SWIFT: our centred problems
//!   ([-L/2, L/2)) are written shifted by `Header/Shift` (SWIFT's name for
//!   the shift it applies to initial conditions: file = ours + Shift);
//!   open axes get a box around the particles.
//! So Coordinates and SmoothingLengths read back to rounding (not
//! bitwise); everything else reads back bitwise.
//!
//! Read: the same layout, our files of older versions (SmoothingLength as
//! the support radius, `Convention` "support radius", no Shift), and
//! SWIFT's and GADGET's snapshots and initial conditions: 1D, 2D or 3D
//! (from `Dimension`, the Coordinates shape N x dim, or BoxSize), f32 or
//! f64, singular or plural dataset names, SmoothingLength, Density and
//! Pressure optional, Masses optional when `MassTable[0]` is set. Every
//! error names the file, the dataset or attribute and, for values, the
//! particle.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use h5::types::{FixedAscii, FixedUnicode, TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5_metno as h5;

use crate::atomic;
use crate::snapshot::{
    kernel_from_swift_name, swift_kernel_gamma, swift_kernel_name, Field, Snapshot, SnapshotError,
    Units, DEFAULT_GAMMA,
};

pub use crate::snapshot::SWIFT_CUBIC_GAMMA;

/// Value of the `Convention` attribute of the SmoothingLength dataset in
/// files of older simd-sph versions; a file carrying it is read with the
/// support-radius meaning.
pub const SUPPORT_RADIUS: &str = "support radius";

/// Value of the `Convention` attribute of SmoothingLengths in the files
/// this module writes.
pub const SWIFT_H: &str = "SWIFT h = support radius / HydroScheme/Kernel gamma";

const SUPPORT_TEXT: &str = "SmoothingLengths holds SWIFT's h: the kernel support radius \
H (W(r, H) = 0 for r >= H) divided by 'Kernel gamma', as in SWIFT's own snapshots. \
simd-sph works with H itself (GADGET-2's convention); Monaghan's h (support 2h) is H / 2.";

/// What the values in a file's SmoothingLength dataset mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HConvention {
    /// What the file says: our `Convention` attribute, else SWIFT's
    /// `HydroScheme` (its "Kernel gamma", or the gamma of its "Kernel
    /// function"), else the support radius as in GADGET.
    #[default]
    Auto,
    /// Kernel support radius (GADGET, simd-sph's own files before 0.2).
    SupportRadius,
    /// SWIFT's h = H / kernel_gamma: the file's `HydroScheme/Kernel
    /// gamma` (or its "Kernel function"'s), else the cubic spline's.
    Swift,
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

/// The dataset names a field is read from, SWIFT's (and ours) first,
/// then the singular of GADGET, SWIFT's initial conditions and our
/// files before 0.2.
fn dataset_names(field: Field) -> &'static [&'static str] {
    match field {
        Field::Id => &["ParticleIDs"],
        Field::Pos(_) => &["Coordinates"],
        Field::Vel(_) => &["Velocities"],
        Field::Mass => &["Masses"],
        Field::U => &["InternalEnergies", "InternalEnergy"],
        Field::H => &["SmoothingLengths", "SmoothingLength"],
        Field::Rho => &["Densities", "Density"],
        Field::P => &["Pressures", "Pressure"],
    }
}

// ---------------------------------------------------------------- writing

/// Number of particle types SWIFT writes in its per-type header arrays
/// (`swift_type_count`: gas, dark matter, background dark matter, sinks,
/// stars, black holes, neutrinos).
const SWIFT_TYPE_COUNT: usize = 7;

/// A numeric attribute as SWIFT writes every number: a one-dimensional
/// array (one element for single values), never an HDF5 scalar.
fn attr_num<T: h5::H5Type>(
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

/// A text attribute as SWIFT writes it: a scalar fixed-length ASCII
/// string of exactly the text's length (h5py gives `bytes`, which
/// swiftsimio decodes).
fn attr_text(loc: &h5::Location, name: &str, v: &str, cx: &Ctx) -> Result<(), Hdf5Error> {
    let text = FixedAscii::<1024>::from_ascii(v).map_err(|e| cx.header(name, e.to_string()))?;
    let a = loc
        .new_attr_builder()
        .empty_as(TypeDescriptor::FixedAscii(v.len().max(1)))
        .shape(())
        .create(name)
        .map_err(cx.lib(name))?;
    a.as_writer()
        .conversion(h5::Conversion::Soft)
        .write_scalar(&text)
        .map_err(cx.lib(name))
}

/// What a per-particle dataset measures, for SWIFT's unit attributes:
/// the exponents of mass, length and time, and of the scale factor a
/// (comoving to physical; 1 here, as the run is not cosmological).
struct Quantity {
    mass: f64,
    length: f64,
    time: f64,
    a: f64,
    description: &'static str,
}

/// The quantities of the gas datasets of a `dim`-dimensional run with
/// adiabatic index `gamma`. Density is mass per dim-volume (SWIFT writes
/// L^-3 whatever its dimension; the true exponent lets swiftsimio's units
/// be right); the a-exponents are SWIFT's for its Minimal SPH, with the
/// dimension in place of its 3.
fn quantity(name: &str, dim: usize, gamma: f64) -> Quantity {
    let d = dim as f64;
    let q = |mass, length, time, a, description| Quantity {
        mass,
        length,
        time,
        a,
        description,
    };
    match name {
        "Coordinates" => q(0.0, 1.0, 0.0, 1.0, "Co-moving positions of the particles"),
        "Velocities" => q(0.0, 1.0, -1.0, 0.0, "Peculiar velocities of the particles"),
        "Masses" => q(1.0, 0.0, 0.0, 0.0, "Masses of the particles"),
        "SmoothingLengths" => q(
            0.0,
            1.0,
            0.0,
            1.0,
            "Co-moving smoothing lengths (SWIFT's h: kernel support radius / \
             HydroScheme/Kernel gamma) of the particles",
        ),
        "InternalEnergies" => q(
            0.0,
            2.0,
            -2.0,
            -d * (gamma - 1.0),
            "Co-moving thermal energies per unit mass of the particles",
        ),
        "Densities" => q(
            1.0,
            -d,
            0.0,
            -d,
            "Co-moving mass densities of the particles",
        ),
        "Pressures" => q(
            1.0,
            2.0 - d,
            -2.0,
            -d * gamma,
            "Co-moving pressures of the particles",
        ),
        _ => q(0.0, 0.0, 0.0, 0.0, "Unique IDs of the particles"),
    }
}

/// SWIFT's unit attributes of one dataset (`src/single_io.c`,
/// `write_array_single`).
fn write_unit_attrs(
    ds: &h5::Dataset,
    q: &Quantity,
    units: &Units,
    cx: &Ctx,
) -> Result<(), Hdf5Error> {
    for (name, e) in [
        ("U_M exponent", q.mass),
        ("U_L exponent", q.length),
        ("U_t exponent", q.time),
        ("U_I exponent", 0.0),
        ("U_T exponent", 0.0),
        ("h-scale exponent", 0.0),
        ("a-scale exponent", q.a),
    ] {
        attr_num(ds, name, &[e as f32], cx)?;
    }
    let factor =
        units.mass_cgs.powf(q.mass) * units.length_cgs.powf(q.length) * units.time_cgs.powf(q.time);
    attr_num(
        ds,
        "Conversion factor to CGS (not including cosmological corrections)",
        &[factor],
        cx,
    )?;
    // a = 1: physical and comoving agree.
    attr_num(
        ds,
        "Conversion factor to physical CGS (including cosmological corrections)",
        &[factor],
        cx,
    )?;
    attr_text(
        ds,
        "Expression for physical CGS units",
        &cgs_expression(factor, q),
        cx,
    )?;
    attr_text(ds, "Lossy compression filter", "None", cx)?;
    attr_num(ds, "Value stored as physical", &[0u8], cx)?;
    attr_num(ds, "Property can be converted to comoving", &[1u8], cx)?;
    attr_text(ds, "Description", q.description, cx)
}

/// "factor [ g^m cm^l s^t ]", the cgs value of one unit of a quantity.
fn cgs_expression(factor: f64, q: &Quantity) -> String {
    let mut s = format!("{factor:e} [");
    for (unit, e) in [("g", q.mass), ("cm", q.length), ("s", q.time)] {
        if e == 1.0 {
            s.push_str(&format!(" {unit}"));
        } else if e != 0.0 {
            s.push_str(&format!(" {unit}^{e}"));
        }
    }
    s.push_str(" ]");
    s
}

fn write_f64(
    group: &h5::Group,
    name: &str,
    shape: &[usize],
    data: &[f64],
    snap: &Snapshot,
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
    write_unit_attrs(&ds, &quantity(name, snap.dim, snap.gamma), &snap.units, cx)?;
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

/// The box that SWIFT's tools see, per axis: its length and the shift
/// that puts the particles in [0, length).
///
/// * An axis with a box length L: shift L/2 when every particle lies in
///   [-L/2, L/2) (our centred problems), 0 when they lie in [0, L);
///   otherwise, on a periodic axis, 0 with the positions wrapped into
///   [0, L) (the same points of the periodic box).
/// * An open axis (no box, or particles outside it): a box around the
///   particles with a margin of the largest support radius, so that every
///   kernel lies in it.
/// * Axes beyond the dimension: the largest length of the others (SWIFT's
///   2D examples use a cube; swiftsimio wraps by every BoxSize entry).
struct FileBox {
    length: [f64; 3],
    shift: [f64; 3],
    wrap: [bool; 3],
}

fn file_box(snap: &Snapshot) -> FileBox {
    let dim = snap.dim;
    let mut b = FileBox {
        length: [0.0; 3],
        shift: [0.0; 3],
        wrap: [false; 3],
    };
    let margin = snap
        .h
        .as_ref()
        .map_or(0.0, |h| h.iter().copied().fold(0.0, f64::max));
    for k in 0..dim {
        let x = &snap.pos[k];
        let l = snap.box_size[k];
        let inside = |lo: f64| x.iter().all(|&v| v >= lo && v < lo + l);
        if l > 0.0 && inside(-0.5 * l) && !inside(0.0) {
            b.length[k] = l;
            b.shift[k] = 0.5 * l;
        } else if l > 0.0 && (inside(0.0) || snap.periodic[k]) {
            b.length[k] = l;
            b.wrap[k] = !inside(0.0);
        } else {
            let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let extent = hi - lo + 2.0 * margin;
            if lo.is_finite() && hi.is_finite() && extent > 0.0 {
                b.length[k] = extent;
                b.shift[k] = margin - lo;
            } else {
                b.length[k] = 1.0;
            }
        }
    }
    let widest = b.length[..dim].iter().copied().fold(0.0, f64::max);
    for k in dim..3 {
        b.length[k] = if widest > 0.0 { widest } else { 1.0 };
    }
    b
}

/// Coordinates in the file's frame: shifted, wrapped on periodic axes
/// whose particles were not in the box, and kept below the box length
/// where the shift rounds up to it.
fn file_coordinates(snap: &Snapshot, b: &FileBox) -> Vec<f64> {
    let n = snap.len();
    let mut out = rows3(&snap.pos, n, snap.dim);
    for k in 0..snap.dim {
        let (l, s) = (b.length[k], b.shift[k]);
        for i in 0..n {
            let v = &mut out[3 * i + k];
            *v += s;
            if b.wrap[k] {
                *v = v.rem_euclid(l);
            }
            if *v >= l && *v - l < l * f64::EPSILON * 4.0 {
                *v = l * (1.0 - f64::EPSILON);
            }
        }
    }
    out
}

/// Writes `snap` as SWIFT writes a snapshot (f64 throughout, u64 ids; see
/// the module documentation). Only the shape is checked, so a NaN state
/// can be dumped; an existing file is replaced only once the new one is
/// complete and closed.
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
    let fbox = file_box(snap);
    let per_type = |gas: u64| {
        let mut v = [0u64; SWIFT_TYPE_COUNT];
        v[0] = gas;
        v
    };

    let group = |name: &str| file.create_group(name).map_err(cx.lib(name));
    let header = group("Header")?;
    attr_num(&header, "BoxSize", &fbox.length, cx)?;
    attr_num(&header, "Time", &[snap.time], cx)?;
    attr_num(&header, "Dimension", &[dim as i32], cx)?;
    attr_num(&header, "Redshift", &[0.0f64], cx)?;
    attr_num(&header, "Scale-factor", &[1.0f64], cx)?;
    attr_num(&header, "Shift", &fbox.shift, cx)?;
    attr_text(&header, "Code", "simd-sph", cx)?;
    attr_text(&header, "RunName", "simd-sph", cx)?;
    let this_file = per_type(n as u64).map(|c| c as i64);
    attr_num(&header, "NumPart_ThisFile", &this_file, cx)?;
    attr_num(
        &header,
        "NumPart_Total",
        &per_type(n as u64 & 0xffff_ffff).map(|c| c as u32),
        cx,
    )?;
    attr_num(
        &header,
        "NumPart_Total_HighWord",
        &per_type(n as u64 >> 32).map(|c| c as u32),
        cx,
    )?;
    attr_num(&header, "TotalNumberOfParticles", &this_file, cx)?;
    attr_num(&header, "MassTable", &[0.0f64; SWIFT_TYPE_COUNT], cx)?;
    attr_num(&header, "Flag_Entropy_ICs", &[0u32; SWIFT_TYPE_COUNT], cx)?;
    attr_num(&header, "NumFilesPerSnapshot", &[1i32], cx)?;
    attr_num(&header, "ThisFile", &[0i32], cx)?;
    attr_num(&header, "CanHaveTypes", &per_type(1).map(|c| c as i32), cx)?;
    attr_text(&header, "OutputType", "FullVolume", cx)?;
    attr_text(&header, "SelectOutput", "Default", cx)?;
    attr_num(&header, "Flag_DoublePrecision", &[1i32], cx)?;
    attr_num(&header, "Step", &[snap.step], cx)?;
    attr_num(&header, "Periodic", &snap.periodic.map(i32::from), cx)?;

    for name in ["Units", "InternalCodeUnits"] {
        // Snapshot and internal units are the same: the numbers are
        // written as the run holds them.
        let g = group(name)?;
        let u = &snap.units;
        for (name, v) in [
            ("Unit mass in cgs (U_M)", u.mass_cgs),
            ("Unit length in cgs (U_L)", u.length_cgs),
            ("Unit time in cgs (U_t)", u.time_cgs),
            ("Unit current in cgs (U_I)", 1.0),
            ("Unit temperature in cgs (U_T)", 1.0),
        ] {
            attr_num(&g, name, &[v], cx)?;
        }
    }

    let cosmology = group("Cosmology")?;
    attr_num(&cosmology, "Cosmological run", &[0i32], cx)?;
    attr_num(&cosmology, "Redshift", &[0.0f64], cx)?;
    attr_num(&cosmology, "Scale-factor", &[1.0f64], cx)?;

    let code = group("Code")?;
    attr_text(&code, "Code", "simd-sph", cx)?;
    attr_text(&code, "Code Version", env!("CARGO_PKG_VERSION"), cx)?;
    // swiftsimio's `metadata.code_info` prints these three.
    for name in ["Git Branch", "Git Revision", "Git Date"] {
        attr_text(&code, name, "not recorded", cx)?;
    }

    let policy = group("Policy")?;
    for (name, on) in [
        ("hydro", 1i32),
        ("self gravity", 0),
        ("cosmological integration", 0),
    ] {
        attr_num(&policy, name, &[on], cx)?;
    }

    // SWIFT writes its parameter file here, every value as text; the one
    // that says what the box is.
    let params = group("Parameters")?;
    let all_periodic = snap.periodic[..dim].iter().all(|&p| p);
    attr_text(
        &params,
        "InitialConditions:periodic",
        if all_periodic { "1" } else { "0" },
        cx,
    )?;

    let hydro = group("HydroScheme")?;
    attr_text(
        &hydro,
        "Kernel function",
        swift_kernel_name(snap.kernel),
        cx,
    )?;
    attr_num(
        &hydro,
        "Kernel gamma",
        &[swift_kernel_gamma(snap.kernel, dim)],
        cx,
    )?;
    attr_text(&hydro, "Kernel support", SUPPORT_TEXT, cx)?;
    attr_num(&hydro, "Adiabatic index", &[snap.gamma], cx)?;
    attr_num(&hydro, "Dimension", &[dim as i32], cx)?;
    attr_text(&hydro, "Scheme", "simd-sph SPH", cx)?;

    let gas = group(GAS)?;
    attr_num(&gas, "NumberOfParticles", &[n as i64], cx)?;
    attr_num(&gas, "TotalNumberOfParticles", &[n as i64], cx)?;
    write_f64(
        &gas,
        "Coordinates",
        &[n, 3],
        &file_coordinates(snap, &fbox),
        snap,
        cx,
    )?;
    write_f64(
        &gas,
        "Velocities",
        &[n, 3],
        &rows3(&snap.vel, n, dim),
        snap,
        cx,
    )?;
    write_f64(&gas, "Masses", &[n], &snap.mass, snap, cx)?;
    write_f64(&gas, "InternalEnergies", &[n], &snap.u, snap, cx)?;
    if let Some(h) = &snap.h {
        let g = swift_kernel_gamma(snap.kernel, dim);
        let swift_h: Vec<f64> = h.iter().map(|&x| x / g).collect();
        let ds = write_f64(&gas, "SmoothingLengths", &[n], &swift_h, snap, cx)?;
        attr_text(&ds, "Convention", SWIFT_H, cx)?;
    }
    if let Some(rho) = &snap.rho {
        write_f64(&gas, "Densities", &[n], rho, snap, cx)?;
    }
    if let Some(p) = &snap.p {
        write_f64(&gas, "Pressures", &[n], p, snap, cx)?;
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
    write_unit_attrs(
        &ids,
        &quantity("ParticleIDs", dim, snap.gamma),
        &snap.units,
        cx,
    )?;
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
            // Ours: BoxSize of an open axis is only the box SWIFT's tools
            // are shown around the particles.
            for k in 0..dim {
                if !snap.periodic[k] {
                    snap.box_size[k] = 0.0;
                }
            }
        }
        Some(p) => {
            return Err(cx.err(Hdf5ErrorKind::Shape {
                object: "Header/Periodic".into(),
                shape: vec![p.len()],
                expected: "3 values".into(),
            }))
        }
        // GADGET and SWIFT files do not say per axis; SWIFT's snapshots
        // carry the run's parameter, else a box length means periodic.
        None => {
            let stated = match file.link_exists("Parameters") {
                true => {
                    let params = file.group("Parameters").map_err(cx.lib("Parameters"))?;
                    read_attr_str(&params, "InitialConditions:periodic", cx)?
                }
                false => None,
            };
            let open = stated.is_some_and(|v| v.trim() == "0");
            for k in 0..dim {
                snap.periodic[k] = snap.box_size[k] > 0.0 && !open;
                if open {
                    snap.box_size[k] = 0.0;
                }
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
    // Our files hold Coordinates + Header/Shift; SWIFT's own are read in
    // their box frame as they are.
    if read_attr_str(&header, "Code", cx)?.as_deref() == Some("simd-sph") {
        if let Some(shift) = read_attr_f64(&header, "Shift", cx)? {
            for (k, &s) in shift.iter().enumerate().take(dim) {
                if s != 0.0 {
                    snap.pos[k].iter_mut().for_each(|x| *x -= s);
                }
            }
        }
    }
    snap.units = read_units(&file, cx)?;
    if let Some(g) = &hydro {
        if let Some(name) = read_attr_str(g, "Kernel function", cx)? {
            snap.kernel = kernel_from_swift_name(&name).unwrap_or_default();
        }
    }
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
    snap.u = read_scalar_dataset(&gas, dataset_names(Field::U), n, cx)?.ok_or_else(|| {
        cx.err(Hdf5ErrorKind::MissingDataset {
            dataset: format!("{GAS}/InternalEnergies"),
            note: " (nor InternalEnergy)",
        })
    })?;
    snap.rho = read_scalar_dataset(&gas, dataset_names(Field::Rho), n, cx)?;
    snap.p = read_scalar_dataset(&gas, dataset_names(Field::P), n, cx)?;
    snap.h = read_scalar_dataset(&gas, dataset_names(Field::H), n, cx)?;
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
                _ => {
                    let names = dataset_names(field);
                    let name = names
                        .iter()
                        .find(|n| gas.link_exists(n))
                        .unwrap_or(&names[0]);
                    format!("{GAS}/{name}")
                }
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

/// The unit system of the file's `Units` group (SWIFT's snapshot units);
/// cgs when there is none, as in SWIFT's reader.
fn read_units(file: &h5::File, cx: &Ctx) -> Result<Units, Hdf5Error> {
    let mut units = Units::default();
    if !file.link_exists("Units") {
        return Ok(units);
    }
    let g = file.group("Units").map_err(cx.lib("Units"))?;
    for (name, slot) in [
        ("Unit length in cgs (U_L)", &mut units.length_cgs),
        ("Unit mass in cgs (U_M)", &mut units.mass_cgs),
        ("Unit time in cgs (U_t)", &mut units.time_cgs),
    ] {
        if let Some(v) = read_attr_f64(&g, name, cx)? {
            match v[..] {
                [x] if x.is_finite() && x > 0.0 => *slot = x,
                _ => {
                    return Err(cx.header(
                        &format!("Units/{name}"),
                        format!("{v:?} is not one positive number"),
                    ))
                }
            }
        }
    }
    Ok(units)
}

/// What the file itself says its SmoothingLength means: our `Convention`
/// attribute, else SWIFT's `HydroScheme` group (its "Kernel gamma" or
/// "Kernel function": SWIFT's h); None when it says nothing, as SWIFT's
/// makeIC files, so that the caller can choose (`--h-convention`).
pub fn stated_h_convention(path: &Path) -> Result<Option<HConvention>, Hdf5Error> {
    let cx = &Ctx { path };
    let file = h5::File::open(path).map_err(cx.lib("/"))?;
    if !file.link_exists(GAS) {
        return Err(cx.err(Hdf5ErrorKind::MissingGroup(GAS.into())));
    }
    let gas = file.group(GAS).map_err(cx.lib(GAS))?;
    if let Some((name, ds)) = find_dataset(&gas, dataset_names(Field::H)) {
        let ds = ds.map_err(cx.lib(&name))?;
        match read_attr_str(&ds, "Convention", cx)?.as_deref() {
            Some(SUPPORT_RADIUS) => return Ok(Some(HConvention::SupportRadius)),
            Some(SWIFT_H) => return Ok(Some(HConvention::Swift)),
            _ => {}
        }
    }
    if file.link_exists("HydroScheme") {
        let hydro = file.group("HydroScheme").map_err(cx.lib("HydroScheme"))?;
        if read_attr_f64(&hydro, "Kernel gamma", cx)?.is_some()
            || read_attr_str(&hydro, "Kernel function", cx)?.is_some()
        {
            return Ok(Some(HConvention::Swift));
        }
    }
    Ok(None)
}

/// SWIFT's kernel_gamma = H / h stated by a file's `HydroScheme`: its
/// "Kernel gamma", else the gamma of its "Kernel function"; None when it
/// states neither.
fn stated_kernel_gamma(
    hydro: Option<&h5::Group>,
    dim: usize,
    cx: &Ctx,
) -> Result<Option<f64>, Hdf5Error> {
    let Some(g) = hydro else {
        return Ok(None);
    };
    if let Some(v) = read_attr_f64(g, "Kernel gamma", cx)? {
        return match v[..] {
            [x] if x.is_finite() && x >= 1.0 => Ok(Some(x)),
            _ => Err(cx.header(
                "HydroScheme/Kernel gamma",
                format!("{v:?} is not one number >= 1"),
            )),
        };
    }
    match read_attr_str(g, "Kernel function", cx)? {
        None => Ok(None),
        Some(k) => match kernel_from_swift_name(&k) {
            Some(kernel) => Ok(Some(swift_kernel_gamma(kernel, dim))),
            None => Err(cx.header(
                "HydroScheme/Kernel function",
                format!(
                    "'{k}': a SWIFT file with a kernel simd-sph does not know and no \
                     'Kernel gamma'; pass an explicit HConvention"
                ),
            )),
        },
    }
}

/// Factor from the file's SmoothingLength to the support radius.
fn h_factor(
    gas: &h5::Group,
    hydro: Option<&h5::Group>,
    dim: usize,
    convention: HConvention,
    cx: &Ctx,
) -> Result<f64, Hdf5Error> {
    let cubic = SWIFT_CUBIC_GAMMA[dim - 1];
    match convention {
        HConvention::SupportRadius => return Ok(1.0),
        HConvention::Swift => {
            return Ok(stated_kernel_gamma(hydro, dim, cx)
                .ok()
                .flatten()
                .unwrap_or(cubic))
        }
        HConvention::Auto => {}
    }
    let Some((name, ds)) = find_dataset(gas, dataset_names(Field::H)) else {
        return Ok(1.0);
    };
    let ds = ds.map_err(cx.lib(&name))?;
    if read_attr_str(&ds, "Convention", cx)?.as_deref() == Some(SUPPORT_RADIUS) {
        return Ok(1.0);
    }
    Ok(stated_kernel_gamma(hydro, dim, cx)?.unwrap_or(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::tests::{assert_bitwise_eq, sample};
    use simd_sph::KernelKind;
    use std::fs;
    use std::str::FromStr;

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

    /// `back` is `s` read back: bitwise, except Coordinates (stored
    /// shifted into [0, L)) and SmoothingLengths (stored as H / gamma),
    /// which hold to rounding, and the box of open axes, which stays 0.
    fn assert_reads_back(back: &Snapshot, s: &Snapshot) {
        let mut want = s.clone();
        for k in 0..s.dim {
            if !s.periodic[k] {
                want.box_size[k] = 0.0;
            }
        }
        let fbox = file_box(s);
        for k in 0..s.dim {
            let scale = fbox.length[k] + fbox.shift[k].abs();
            for (i, (&a, &b)) in back.pos[k].iter().zip(&s.pos[k]).enumerate() {
                let tol = 4.0 * f64::EPSILON * scale;
                assert!((a - b).abs() <= tol, "pos[{k}][{i}]: {a} != {b}");
            }
        }
        if let (Some(a), Some(b)) = (&back.h, &s.h) {
            for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
                let tol = 4.0 * f64::EPSILON * y.abs();
                assert!((x - y).abs() <= tol, "h[{i}]: {x} != {y}");
            }
        }
        let mut got = back.clone();
        got.pos.clone_from(&s.pos);
        got.h.clone_from(&s.h);
        assert_bitwise_eq(&got, &want);
    }

    #[test]
    fn write_then_read_back() {
        let _serial = serial();
        let dir = tmp();
        for dim in 1..=3 {
            for n in [0, 1, 33] {
                let s = sample(dim, n);
                let p = dir.path().join(format!("s{dim}_{n}.hdf5"));
                write_snapshot(&p, &s).unwrap();
                assert_reads_back(&read_snapshot(&p).unwrap(), &s);
            }
        }
        let mut s = sample(2, 5);
        s.h = None;
        s.rho = None;
        s.p = None;
        let p = dir.path().join("bare.hdf5");
        write_snapshot(&p, &s).unwrap();
        assert_reads_back(&read_snapshot(&p).unwrap(), &s);
        // Only the target remains, no temporary files.
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 10);
    }

    fn header_f64(p: &Path, group: &str, name: &str) -> Vec<f64> {
        let f = h5::File::open(p).unwrap();
        f.group(group)
            .unwrap()
            .attr(name)
            .unwrap()
            .read_raw()
            .unwrap()
    }

    fn gas_f64(p: &Path, name: &str) -> Vec<f64> {
        let f = h5::File::open(p).unwrap();
        f.dataset(&format!("PartType0/{name}"))
            .unwrap()
            .read_raw()
            .unwrap()
    }

    #[test]
    fn centred_and_open_axes_are_shifted_into_the_box() {
        let _serial = serial();
        let dir = tmp();
        // Axis 0 periodic in [-L/2, L/2), axis 1 open (no box), axis 2
        // periodic but particles a box away (wrapped).
        let mut s = sample(3, 40);
        s.box_size = [2.0, 0.0, 1.0];
        s.periodic = [true, false, true];
        for i in 0..40 {
            s.pos[0][i] = -1.0 + 2.0 * i as f64 / 40.0;
            s.pos[1][i] = 5.0 + 0.01 * i as f64;
            s.pos[2][i] = 3.0 + 0.5 * (i % 2) as f64;
        }
        let p = dir.path().join("shift.hdf5");
        write_snapshot(&p, &s).unwrap();
        let hmax = s.h.as_ref().unwrap().iter().copied().fold(0.0, f64::max);
        let shift = header_f64(&p, "Header", "Shift");
        let boxsize = header_f64(&p, "Header", "BoxSize");
        assert_eq!(shift[0], 1.0);
        assert_eq!(shift[2], 0.0);
        assert!((shift[1] - (hmax - 5.0)).abs() < 1e-12, "{shift:?}");
        assert_eq!(boxsize[0], 2.0);
        assert!(
            (boxsize[1] - (0.39 + 2.0 * hmax)).abs() < 1e-12,
            "{boxsize:?}"
        );
        assert_eq!(boxsize[2], 1.0);
        let c = gas_f64(&p, "Coordinates");
        for i in 0..40 {
            for k in 0..3 {
                let x = c[3 * i + k];
                assert!(x >= 0.0 && x < boxsize[k], "particle {i} axis {k}: {x}");
            }
        }
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.box_size, [2.0, 0.0, 1.0]);
        for i in 0..40 {
            assert!((back.pos[0][i] - s.pos[0][i]).abs() < 1e-15);
            assert!((back.pos[1][i] - s.pos[1][i]).abs() < 1e-14);
            // Wrapped: the same point of the periodic axis.
            assert!((back.pos[2][i] - (s.pos[2][i] - 3.0)).abs() < 1e-15);
        }
        // 2D: the third BoxSize entry is the largest length, not 0
        // (swiftsimio wraps positions by every entry).
        let s2 = sample(2, 4);
        write_snapshot(&p, &s2).unwrap();
        assert_eq!(header_f64(&p, "Header", "BoxSize")[2], s2.box_size[1]);
    }

    #[test]
    fn smoothing_lengths_in_swift_convention_by_kernel() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("h.hdf5");
        for (kernel, gamma3) in [
            (KernelKind::CubicSpline, 1.825742),
            (KernelKind::WendlandC2, 1.936492),
            (KernelKind::WendlandC4, 2.207940),
        ] {
            let mut s = sample(3, 6);
            s.kernel = kernel;
            s.h = Some(vec![0.5; 6]);
            write_snapshot(&p, &s).unwrap();
            let h = gas_f64(&p, "SmoothingLengths");
            assert_eq!(h, vec![0.5 / gamma3; 6], "{kernel:?}");
            assert_eq!(header_f64(&p, "HydroScheme", "Kernel gamma"), [gamma3]);
            assert_eq!(stated_h_convention(&p).unwrap(), Some(HConvention::Swift));
            let back = read_snapshot(&p).unwrap();
            assert_eq!(back.kernel, kernel);
            assert_reads_back(&back, &s);
        }
    }

    #[test]
    fn swift_output_smoothing_length_is_converted() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("swift.hdf5");
        let s = sample(3, 4);
        // SWIFT's own output: Code "SWIFT", no marker, its kernel named;
        // first with its Kernel gamma, then with the name alone.
        write_snapshot(&p, &s).unwrap();
        {
            let f = h5::File::open_rw(&p).unwrap();
            let ds = f.dataset("PartType0/SmoothingLengths").unwrap();
            ds.write_raw(&[1.0; 4]).unwrap();
            ds.delete_attr("Convention").unwrap();
            let h = f.group("Header").unwrap();
            h.delete_attr("Code").unwrap();
            attr_text(&h, "Code", "SWIFT", &Ctx { path: &p }).unwrap();
            let hydro = f.group("HydroScheme").unwrap();
            hydro.delete_attr("Kernel gamma").unwrap();
            hydro
                .new_attr::<f32>()
                .shape(1)
                .create("Kernel gamma")
                .unwrap()
                .write_raw(&[2.0f32])
                .unwrap();
        }
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.h, Some(vec![2.0; 4]));
        // SWIFT's frame is kept: no shift undone.
        assert_eq!(back.pos, s.pos);
        {
            let f = h5::File::open_rw(&p).unwrap();
            f.group("HydroScheme")
                .unwrap()
                .delete_attr("Kernel gamma")
                .unwrap();
        }
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.h, Some(vec![SWIFT_CUBIC_GAMMA[2]; 4]));
        let back = read_snapshot_with(&p, HConvention::SupportRadius).unwrap();
        assert_eq!(back.h, Some(vec![1.0; 4]));
    }

    #[test]
    fn older_files_still_read() {
        let _serial = serial();
        let dir = tmp();
        // Our layout before SWIFT's conventions: singular names, h as the
        // support radius with its marker, no Shift, scalar attributes.
        let s = sample(2, 5);
        let p = dir.path().join("old.hdf5");
        write_snapshot(&p, &s).unwrap();
        {
            let f = h5::File::open_rw(&p).unwrap();
            let g = f.group("PartType0").unwrap();
            for (new, old) in [
                ("InternalEnergies", "InternalEnergy"),
                ("Densities", "Density"),
            ] {
                g.link_soft(&format!("/PartType0/{new}"), old).unwrap();
            }
            g.unlink("SmoothingLengths").unwrap();
            let ds = g
                .new_dataset::<f64>()
                .shape(5)
                .create("SmoothingLength")
                .unwrap();
            ds.write_raw(s.h.as_ref().unwrap()).unwrap();
            attr_str(&ds, "Convention", SUPPORT_RADIUS);
            let h = f.group("Header").unwrap();
            h.delete_attr("Time").unwrap();
            h.new_attr::<f64>()
                .shape(())
                .create("Time")
                .unwrap()
                .write_scalar(&s.time)
                .unwrap();
        }
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.h, s.h);
        assert_reads_back(&back, &s);
        assert_eq!(
            stated_h_convention(&p).unwrap(),
            Some(HConvention::SupportRadius)
        );
    }

    fn attr_str(loc: &h5::Location, name: &str, v: &str) {
        let s = VarLenUnicode::from_str(v).unwrap();
        loc.new_attr::<VarLenUnicode>()
            .shape(())
            .create(name)
            .unwrap()
            .write_scalar(&s)
            .unwrap();
    }

    #[test]
    fn units_are_written_and_read() {
        let _serial = serial();
        let dir = tmp();
        let p = dir.path().join("units.hdf5");
        let mut s = sample(2, 3);
        s.units = "3.0857e24,1.989e43,3.0857e19".parse().unwrap();
        write_snapshot(&p, &s).unwrap();
        assert_eq!(
            header_f64(&p, "Units", "Unit length in cgs (U_L)"),
            [3.0857e24]
        );
        assert_eq!(
            header_f64(&p, "InternalCodeUnits", "Unit mass in cgs (U_M)"),
            [1.989e43]
        );
        let f = h5::File::open(&p).unwrap();
        let rho = f.dataset("PartType0/Densities").unwrap();
        let e: Vec<f32> = rho.attr("U_L exponent").unwrap().read_raw().unwrap();
        assert_eq!(e, [-2.0]);
        let c: Vec<f64> = rho
            .attr("Conversion factor to CGS (not including cosmological corrections)")
            .unwrap()
            .read_raw()
            .unwrap();
        assert!((c[0] - 1.989e43 / 3.0857e24f64.powi(2)).abs() < 1e-12 * c[0]);
        drop(f);
        assert_eq!(read_snapshot(&p).unwrap().units, s.units);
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
        let s = read_snapshot_with(&p, HConvention::Swift).unwrap();
        assert_eq!(s.h.unwrap()[1], 2.0 * SWIFT_CUBIC_GAMMA[1]);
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
        for name in [
            "Velocities",
            "InternalEnergies",
            "ParticleIDs",
            "Coordinates",
        ] {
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
            replace_f64(f, "Densities", &[7], &[1.0; 7])
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Length {
                dataset,
                expected: 8,
                found: 7,
            } => assert_eq!(dataset, "PartType0/Densities"),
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
            replace_f64(f, "InternalEnergies", &[8], &u)
        });
        match kind_of(&p) {
            Hdf5ErrorKind::Value {
                dataset, index: 2, ..
            } => {
                assert_eq!(dataset, "PartType0/InternalEnergies")
            }
            k => panic!("{k:?}"),
        }
        let p = broken(&dir, "h0.hdf5", |f| {
            replace_f64(f, "SmoothingLengths", &[8], &[0.0; 8])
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
        assert_reads_back(&read_snapshot(&p).unwrap(), &good);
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
