//! `simd-sph render`: the options and the command. The maps themselves
//! (gridding, colours, the grid file) are `simd_sph_formats::render`,
//! shared with the other front ends.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use simd_sph_formats::picture;
use simd_sph_formats::render::{
    format_value, make_map, particles_of, span, write_grid, MapSpec, View,
};
use simd_sph_formats::snapfile;
use simd_sph_formats::snapshot::Snapshot;

use crate::options::{self, HConvArg, MapFieldArg};

/// Options of `simd-sph render`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The snapshot: CSV (as `run` writes it) or HDF5 (.hdf5, .h5; cargo
    /// feature hdf5). It needs the columns/datasets h and rho.
    pub snapshot: PathBuf,
    /// What the file's smoothing length means when the file does not say:
    /// swift (support radius = kernel_gamma h, SWIFT's makeIC files) or
    /// support. Default: support for CSV, swift for HDF5; a file's own
    /// marker (simd-sph's `Convention` attribute or `# simd-sph` line,
    /// SWIFT's HydroScheme group) wins.
    #[arg(long, value_enum)]
    pub h_convention: Option<HConvArg>,
    /// The field: rho (the SPH density sum m W), u, p, v (speed |v|).
    #[arg(long, value_enum, default_value_t = MapFieldArg::Rho)]
    pub field: MapFieldArg,
    /// Colours on a log10 scale.
    #[arg(long)]
    pub log: bool,
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Grid cells along the longer side of the map (the map is 480 pixels).
    #[arg(long, default_value_t = 480)]
    pub res: usize,
    /// 3D: the slice at this z (default: the centre of the box).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "project")]
    pub slice: Option<f64>,
    /// 3D: integrate along z (column density for rho; rho-weighted mean
    /// along the line of sight for u, p, v).
    #[arg(long)]
    pub project: bool,
    /// The window x0,x1,y0,y1 (default: the periodic box, or the gas).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub extent: Option<Vec<f64>>,
    /// Periodic box L or lo,hi per axis, for snapshots that do not record
    /// theirs (CSV without the `# simd-sph` line).
    #[arg(
        long = "box",
        value_delimiter = ',',
        allow_hyphen_values = true,
        num_args = 1
    )]
    pub box_edges: Option<Vec<f64>>,
    /// Also write the grid as CSV (x, y, value per cell).
    #[arg(long)]
    pub grid_out: Option<PathBuf>,
}

/// `simd-sph render`.
pub fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let path = &args.snapshot;
    let snap = snapfile::read(path, args.h_convention.map(Into::into))?;
    match snap.dim {
        2 => render_typed::<2>(args, &snap),
        3 => render_typed::<3>(args, &snap),
        d => bail!(
            "{}: a {d}D snapshot; render makes maps of 2D and 3D snapshots (for 1D use \
             `simd-sph plot --profile x`)",
            path.display()
        ),
    }
}

fn render_typed<const D: usize>(args: &RenderArgs, snap: &Snapshot) -> anyhow::Result<()> {
    let path = &args.snapshot;
    if D == 2 && (args.project || args.slice.is_some()) {
        bail!(
            "{}: --slice and --project are for 3D snapshots; this one is 2D",
            path.display()
        );
    }
    let p = particles_of::<D>(snap, path, "render")?;
    let axes = match &args.box_edges {
        Some(b) => options::parse_box(b, D)?,
        None => snapfile::snapshot_box(snap),
    };
    let domain = snapfile::domain::<f64, D>(&axes)
        .with_context(|| format!("the box of {}", path.display()))?;
    let extent = match &args.extent {
        None => None,
        Some(e) if e.len() == 4 => Some([e[0], e[1], e[2], e[3]]),
        Some(e) => bail!(
            "--extent takes x0,x1,y0,y1 (four numbers), got {} numbers",
            e.len()
        ),
    };
    let spec = MapSpec {
        field: args.field.into(),
        view: if args.project {
            View::Project
        } else {
            View::Slice(args.slice)
        },
        res: args.res,
        extent,
    };
    let map = make_map(&p, &domain, snap.time, &spec)
        .with_context(|| format!("rendering {}", path.display()))?;
    picture::render_map(
        &map.values,
        map.nx,
        map.ny,
        map.extent,
        args.log,
        &map.label,
        &args.out,
    )?;
    if let Some(g) = &args.grid_out {
        write_grid(g, &map, args.field.into(), snap.time)?;
    }
    let finite: Vec<f64> = map
        .values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = span(&finite, 0.0);
    let mut line = format!(
        "{}: {} ({}) on {} x {} cells, values {} to {}",
        args.out.display(),
        map.label,
        map.view,
        map.nx,
        map.ny,
        format_value(lo),
        format_value(hi)
    );
    if let Some(m) = map.mass {
        let total: f64 = snap.mass.iter().sum();
        line.push_str(&format!(
            "; mass on the map {} (particles {})",
            format_value(m),
            format_value(total)
        ));
    }
    println!("{line}");
    Ok(())
}
