//! Snapshot files by name: the formats `run` writes, reading a snapshot by
//! its extension, and the periodic box a snapshot describes.
//!
//! The formats themselves are the modules [`crate::csv`], [`crate::vtk`]
//! and `crate::hdf5`; this module only chooses between them and says
//! clearly when HDF5 was not built in. No clap here: the command line
//! mirrors [`SnapFormat`] and [`HConv`] as its option values.

use std::path::Path;

use crate::csv::{self, MetaLine};
use crate::snapshot::{Snapshot, SWIFT_CUBIC_GAMMA};
use crate::vtk::{self, VtkEncoding};
use anyhow::bail;
use simd_sph::{Domain, Real};

/// What to say when an HDF5 file is asked of a build without HDF5.
pub const NO_HDF5: &str = "this simd-sph was built without HDF5 support: rebuild it with \
`cargo build --release -p simd-sph-tools --features hdf5` (cargo feature `hdf5`; needs the \
system libhdf5, see .ci/install-hdf5.sh)";

/// A snapshot format `run` can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SnapFormat {
    /// Plain CSV with a `# simd-sph` comment line (time, gamma, box).
    Csv,
    /// HDF5 in the SWIFT/GADGET layout (needs the cargo feature `hdf5`).
    Hdf5,
    /// VTK XML unstructured grid (.vtu) for ParaView.
    Vtk,
}

impl SnapFormat {
    /// File extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            SnapFormat::Csv => "csv",
            SnapFormat::Hdf5 => "hdf5",
            SnapFormat::Vtk => "vtu",
        }
    }

    /// The name used on the command line and in checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            SnapFormat::Csv => "csv",
            SnapFormat::Hdf5 => "hdf5",
            SnapFormat::Vtk => "vtk",
        }
    }

    /// The format of a name written by [`SnapFormat::name`].
    pub fn from_name(name: &str) -> Option<SnapFormat> {
        [SnapFormat::Csv, SnapFormat::Hdf5, SnapFormat::Vtk]
            .into_iter()
            .find(|f| f.name() == name)
    }

    /// Fails, before a run starts, for a format this build cannot write.
    pub fn check_available(self) -> anyhow::Result<()> {
        if self == SnapFormat::Hdf5 && !cfg!(feature = "hdf5") {
            bail!("--snap-format hdf5: {NO_HDF5}");
        }
        Ok(())
    }

    /// Writes `snap` to `path` in this format.
    pub fn write(self, path: &Path, snap: &Snapshot) -> anyhow::Result<()> {
        match self {
            SnapFormat::Csv => csv::write_snapshot(path, snap, MetaLine::Write)?,
            SnapFormat::Vtk => vtk::write_vtu(path, snap, VtkEncoding::Base64)?,
            SnapFormat::Hdf5 => write_hdf5(path, snap)?,
        }
        Ok(())
    }
}

#[cfg(feature = "hdf5")]
fn write_hdf5(path: &Path, snap: &Snapshot) -> anyhow::Result<()> {
    crate::hdf5::write_snapshot(path, snap)?;
    Ok(())
}

#[cfg(not(feature = "hdf5"))]
fn write_hdf5(path: &Path, _snap: &Snapshot) -> anyhow::Result<()> {
    bail!("{}: {NO_HDF5}", path.display())
}

/// Whether `path` names an HDF5 file (`.hdf5`, `.h5`, `.hdf`).
pub fn is_hdf5(path: &Path) -> bool {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    matches!(ext.as_str(), "hdf5" | "h5" | "hdf")
}

/// What a file's smoothing length means (`--h-convention`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HConv {
    /// SWIFT's h: support radius = kernel_gamma h (cubic spline: 1.732051,
    /// 1.778002, 1.825742 in 1D, 2D, 3D).
    Swift,
    /// The kernel support radius (simd-sph, GADGET).
    Support,
}

impl HConv {
    /// The name used on the command line (`--h-convention`).
    pub fn name(self) -> &'static str {
        match self {
            HConv::Swift => "swift",
            HConv::Support => "support",
        }
    }
}

/// Reads a snapshot: HDF5 by extension (`.hdf5`, `.h5`, `.hdf`), CSV
/// otherwise (`.csv` or any other name, as `run --ic` always did).
/// `h` is what the file's smoothing length means when the file does not
/// say (None: the default, see [`HConv`]).
pub fn read(path: &Path, h: Option<HConv>) -> anyhow::Result<Snapshot> {
    if is_hdf5(path) {
        return read_hdf5(path, h);
    }
    let mut snap = csv::read_snapshot(path)?;
    if has_meta_line(path) {
        warn_ignored(path, h, HConv::Support, "its `# simd-sph` line");
    } else if h == Some(HConv::Swift) {
        to_support(path, &mut snap);
    }
    Ok(snap)
}

/// Whether a CSV file starts with simd-sph's `# simd-sph` line (then it
/// was written by simd-sph, and h is the support radius).
fn has_meta_line(path: &Path) -> bool {
    use std::io::BufRead;
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    let mut line = String::new();
    std::io::BufReader::new(f).read_line(&mut line).is_ok() && line.starts_with("# simd-sph")
}

/// Says on stderr that `--h-convention` was overruled by the file.
fn warn_ignored(path: &Path, h: Option<HConv>, file: HConv, marker: &str) {
    if let Some(h) = h.filter(|&h| h != file) {
        eprintln!(
            "warning: {}: {marker} says its smoothing length is {}; --h-convention {} ignored",
            path.display(),
            match file {
                HConv::Swift => "SWIFT's h",
                HConv::Support => "the support radius",
            },
            h.name()
        );
    }
}

/// SWIFT's h to the support radius (cubic spline), and says so.
fn to_support(path: &Path, snap: &mut Snapshot) {
    let g = SWIFT_CUBIC_GAMMA[snap.dim - 1];
    if let Some(h) = &mut snap.h {
        h.iter_mut().for_each(|x| *x *= g);
        eprintln!(
            "{}: smoothing length read as SWIFT's h: support radius = {g} h",
            path.display()
        );
    }
}

/// HDF5: the file's marker if it has one, else `h`, by default SWIFT's
/// convention (HDF5 files without our marker come from SWIFT's makeIC
/// scripts, which write SWIFT's h without a HydroScheme group).
#[cfg(feature = "hdf5")]
fn read_hdf5(path: &Path, h: Option<HConv>) -> anyhow::Result<Snapshot> {
    use crate::hdf5::{self, HConvention};
    match hdf5::stated_h_convention(path)? {
        Some(stated) => {
            let file = match stated {
                HConvention::Swift => (HConv::Swift, "its HydroScheme group"),
                _ => (HConv::Support, "its SmoothingLength Convention attribute"),
            };
            let snap = hdf5::read_snapshot(path)?;
            if snap.h.is_some() {
                warn_ignored(path, h, file.0, file.1);
            }
            Ok(snap)
        }
        None => {
            let mut snap = hdf5::read_snapshot_with(path, HConvention::SupportRadius)?;
            if h.unwrap_or(HConv::Swift) == HConv::Swift {
                to_support(path, &mut snap);
            }
            Ok(snap)
        }
    }
}

#[cfg(not(feature = "hdf5"))]
fn read_hdf5(path: &Path, _h: Option<HConv>) -> anyhow::Result<Snapshot> {
    bail!("{}: reading HDF5 files: {NO_HDF5}", path.display())
}

/// Where a periodic axis of length `l` starts, judged from the particles:
/// 0 when they all lie in [0, l) (SWIFT, GADGET and most IC tools), -l/2
/// when they all lie in [-l/2, l/2) (simd-sph's own centred problems such
/// as sedov and sod), else None. Snapshot files store only box lengths.
pub fn box_origin(x: &[f64], l: f64) -> Option<f64> {
    let inside = |lo: f64| x.iter().all(|&v| v >= lo && v < lo + l);
    [0.0, -0.5 * l].into_iter().find(|&lo| inside(lo))
}

/// The box of a snapshot per axis: `Some((lo, hi))` on periodic axes (lo
/// from [`box_origin`], else the smallest coordinate, so that every
/// particle lies in the box), None on open ones.
pub fn snapshot_box(snap: &Snapshot) -> [Option<(f64, f64)>; 3] {
    let mut out = [None; 3];
    for k in 0..snap.dim.min(3) {
        if snap.periodic[k] && snap.box_size[k] > 0.0 {
            let l = snap.box_size[k];
            let x = &snap.pos[k];
            let lo =
                box_origin(x, l).unwrap_or_else(|| x.iter().copied().fold(f64::INFINITY, f64::min));
            out[k] = Some((lo, lo + l));
        }
    }
    out
}

/// A library domain from per-axis boxes (None: open axis).
pub fn domain<T: Real, const D: usize>(
    axes: &[Option<(f64, f64)>; 3],
) -> anyhow::Result<Domain<T, D>> {
    let lo = std::array::from_fn(|k| T::from_f64(axes[k].map_or(0.0, |b| b.0)));
    let hi = std::array::from_fn(|k| T::from_f64(axes[k].map_or(0.0, |b| b.1)));
    let periodic = std::array::from_fn(|k| axes[k].is_some());
    Ok(Domain::new(lo, hi, periodic)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origin_prefers_zero_then_centred() {
        assert_eq!(box_origin(&[0.0, 0.5, 0.99], 1.0), Some(0.0));
        assert_eq!(box_origin(&[-0.5, 0.2, 0.49], 1.0), Some(-0.5));
        assert_eq!(box_origin(&[-0.9, 0.9], 1.0), None);
        assert_eq!(box_origin(&[1.0], 1.0), None);
    }

    /// A CSV with an h column, with or without the `# simd-sph` line.
    fn csv_with_h(path: &Path, meta: bool) {
        let mut text = String::new();
        if meta {
            text.push_str("# simd-sph dim=2 box=1,1,0 periodic=1,1,0\n");
        }
        text.push_str("id,x,y,vx,vy,m,h,u\n0,0.25,0.5,0,0,1,0.1,1\n1,0.75,0.5,0,0,1,0.1,1\n");
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn csv_h_convention() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ic.csv");
        csv_with_h(&p, false);
        let h = |c| read(&p, c).unwrap().h.unwrap()[1];
        // Default and `support`: as written; `swift`: times gamma_K (2D).
        assert_eq!(h(None), 0.1);
        assert_eq!(h(Some(HConv::Support)), 0.1);
        assert!((h(Some(HConv::Swift)) - 0.1 * 1.778002).abs() < 1e-12);
        // simd-sph's own CSV (its `# simd-sph` line) says support radius.
        csv_with_h(&p, true);
        assert_eq!(h(Some(HConv::Swift)), 0.1);
    }

    #[cfg(feature = "hdf5")]
    mod hdf5 {
        use super::super::*;
        use crate::hdf5::write_snapshot;
        use hdf5_metno as h5;

        /// SWIFT's makeIC layout: our writer's file without our marker
        /// and without the HydroScheme group; SmoothingLengths = `h`.
        fn swift_ic(path: &Path, h: f64) {
            let mut s = Snapshot::zeroed(2, 4);
            for i in 0..4 {
                s.pos[0][i] = 0.25 * i as f64;
            }
            s.h = Some(vec![h; 4]);
            write_snapshot(path, &s).unwrap();
            let f = h5::File::open_rw(path).unwrap();
            let ds = f.dataset("PartType0/SmoothingLengths").unwrap();
            ds.write_raw(&[h; 4]).unwrap();
            ds.delete_attr("Convention").unwrap();
            f.unlink("HydroScheme").unwrap();
            f.close().unwrap();
        }

        #[test]
        fn hdf5_h_convention() {
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("ic.hdf5");
            let support = 0.3;
            let gamma = 1.778002;
            swift_ic(&p, support / gamma);
            let h = |p: &Path, c| read(p, c).unwrap().h.unwrap()[0];
            // A file without a marker is SWIFT's by default.
            assert!((h(&p, None) - support).abs() < 1e-6);
            assert!((h(&p, Some(HConv::Swift)) - support).abs() < 1e-6);
            assert_eq!(h(&p, Some(HConv::Support)), support / gamma);
            // simd-sph's own file: its marker wins over the flag.
            let own = dir.path().join("own.hdf5");
            let mut s = Snapshot::zeroed(2, 4);
            s.h = Some(vec![support; 4]);
            write_snapshot(&own, &s).unwrap();
            // (It holds SWIFT's h = support / gamma, read back to rounding.)
            for c in [None, Some(HConv::Swift), Some(HConv::Support)] {
                assert!((h(&own, c) - support).abs() < 1e-15, "{c:?}");
            }
        }
    }

    #[test]
    fn format_names_round_trip() {
        for f in [SnapFormat::Csv, SnapFormat::Hdf5, SnapFormat::Vtk] {
            assert_eq!(SnapFormat::from_name(f.name()), Some(f));
        }
        assert_eq!(SnapFormat::Vtk.extension(), "vtu");
    }
}
