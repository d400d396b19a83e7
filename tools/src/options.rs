//! Snapshot files on the command line: the values of `--snap-format`,
//! `--h-convention` and `--field`, and `--box`.
//!
//! The formats and the reading by extension live in the
//! `simd_sph_formats` crate, which stays free of clap because the C ABI
//! and the Python package use it too; so the enums the options parse are
//! mirrored here, with the help text of each value, and converted.

use anyhow::bail;
use clap::ValueEnum;
use simd_sph_formats::render::MapField;
use simd_sph_formats::snapfile::{HConv, SnapFormat};

/// A snapshot format `run` can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SnapFormatArg {
    /// Plain CSV with a `# simd-sph` comment line (time, gamma, box).
    Csv,
    /// HDF5 in the SWIFT/GADGET layout (needs the cargo feature `hdf5`).
    Hdf5,
    /// VTK XML unstructured grid (.vtu) for ParaView.
    Vtk,
}

impl From<SnapFormatArg> for SnapFormat {
    fn from(f: SnapFormatArg) -> SnapFormat {
        match f {
            SnapFormatArg::Csv => SnapFormat::Csv,
            SnapFormatArg::Hdf5 => SnapFormat::Hdf5,
            SnapFormatArg::Vtk => SnapFormat::Vtk,
        }
    }
}

/// What a file's smoothing length means (`--h-convention`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum HConvArg {
    /// SWIFT's h: support radius = kernel_gamma h (cubic spline: 1.732051,
    /// 1.778002, 1.825742 in 1D, 2D, 3D).
    Swift,
    /// The kernel support radius (simd-sph, GADGET).
    Support,
}

impl From<HConvArg> for HConv {
    fn from(h: HConvArg) -> HConv {
        match h {
            HConvArg::Swift => HConv::Swift,
            HConvArg::Support => HConv::Support,
        }
    }
}

/// The field of a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MapFieldArg {
    /// Density.
    Rho,
    /// Specific internal energy.
    U,
    /// Pressure.
    P,
    /// Speed |v|.
    V,
}

impl From<MapFieldArg> for MapField {
    fn from(f: MapFieldArg) -> MapField {
        match f {
            MapFieldArg::Rho => MapField::Rho,
            MapFieldArg::U => MapField::U,
            MapFieldArg::P => MapField::P,
            MapFieldArg::V => MapField::V,
        }
    }
}

/// `--box`: L (the box [0, L) on every axis) or lo,hi per axis
/// (x0,x1[,y0,y1[,z0,z1]]).
pub fn parse_box(b: &[f64], dim: usize) -> anyhow::Result<[Option<(f64, f64)>; 3]> {
    let mut out = [None; 3];
    if b.len() == 1 {
        for axis in out.iter_mut().take(dim) {
            *axis = Some((0.0, b[0]));
        }
    } else if b.len() == 2 * dim {
        for (k, axis) in out.iter_mut().enumerate().take(dim) {
            *axis = Some((b[2 * k], b[2 * k + 1]));
        }
    } else {
        bail!(
            "--box takes L or {} numbers lo,hi per axis, got {} numbers",
            2 * dim,
            b.len()
        )
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line's names are the formats crate's (checkpoints
    /// store the latter, users type the former).
    #[test]
    fn names_match_the_formats_crate() {
        for &f in SnapFormatArg::value_variants() {
            let name = f.to_possible_value().unwrap();
            assert_eq!(name.get_name(), SnapFormat::from(f).name());
        }
        for &h in HConvArg::value_variants() {
            let name = h.to_possible_value().unwrap();
            assert_eq!(name.get_name(), HConv::from(h).name());
        }
        for &f in MapFieldArg::value_variants() {
            let name = f.to_possible_value().unwrap();
            assert_eq!(name.get_name(), MapField::from(f).name());
        }
    }
}
