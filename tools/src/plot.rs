//! `simd-sph plot`: the particles' density, velocity, pressure and energy
//! against x or radius, with the exact solution drawn over them.
//!
//! The exact solution is the one named by `--exact`, else the one of the
//! run that wrote the snapshot (its `run.txt`, next to the snapshot), with
//! its parameters (states, energy, gamma) from the options, else from
//! `run.txt`, else Sod's states, E = 1, and the snapshot's gamma. It is
//! evaluated at the snapshot's time (`--time` overrides).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use simd_sph::ic::State;
use simd_sph_formats::picture::{self, Curve, Panel};
use simd_sph_formats::render::format_value;
use simd_sph_formats::snapfile;
use simd_sph_formats::snapshot::Snapshot;

use crate::options::{self, HConvArg};
use crate::run::{ExactSpec, RUN_FILE, SOD};

/// The coordinate of a profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Profile {
    /// Against x, with v_x.
    X,
    /// Against the distance from the centre, with the radial velocity.
    R,
}

/// Which exact solution to draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExactKind {
    /// Riemann problem at x0 = 0 (--left, --right, --gamma).
    Sod,
    /// Sedov-Taylor blast (--energy, --gamma; ambient density 1).
    Sedov,
    /// Noh implosion (rho0 = 1, v0 = 1, --gamma).
    Noh,
    /// No exact solution, even if the run file names one.
    None,
}

/// Options of `simd-sph plot`.
#[derive(Args, Debug, Clone)]
pub struct PlotArgs {
    /// The snapshot: CSV (as `run` writes it) or HDF5 (.hdf5, .h5; cargo
    /// feature hdf5). It needs rho.
    pub snapshot: PathBuf,
    /// What the file's smoothing length means when the file does not say:
    /// swift (support radius = kernel_gamma h, SWIFT's makeIC files) or
    /// support. Default: support for CSV, swift for HDF5; a file's own
    /// marker (simd-sph's `Convention` attribute or `# simd-sph` line,
    /// SWIFT's HydroScheme group) wins.
    #[arg(long, value_enum)]
    pub h_convention: Option<HConvArg>,
    /// Against x or the radius (default: x for the shock tube and 1D
    /// snapshots, r otherwise).
    #[arg(long, value_enum)]
    pub profile: Option<Profile>,
    /// The PNG to write (1000 x 760 pixels).
    #[arg(long)]
    pub out: PathBuf,
    /// The exact solution (default: the run's, from run.txt beside the
    /// snapshot, if any).
    #[arg(long, value_enum)]
    pub exact: Option<ExactKind>,
    /// Shock tube left state rho,v,P (default: the run's, else Sod's).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub left: Option<Vec<f64>>,
    /// Shock tube right state rho,v,P.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub right: Option<Vec<f64>>,
    /// Adiabatic index (default: the run's, else the snapshot's).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Sedov explosion energy (default: the run's, else 1).
    #[arg(long)]
    pub energy: Option<f64>,
    /// Time of the exact solution (default: the snapshot's).
    #[arg(long)]
    pub time: Option<f64>,
    /// Centre of the radial profile x[,y[,z]] (default: the centre of the
    /// periodic box, 0 on open axes).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub centre: Option<Vec<f64>>,
    /// Periodic box L or lo,hi per axis, for snapshots that do not record
    /// theirs (CSV without the `# simd-sph` line).
    #[arg(
        long = "box",
        value_delimiter = ',',
        allow_hyphen_values = true,
        num_args = 1
    )]
    pub box_edges: Option<Vec<f64>>,
}

/// The exact solution recorded by the run that wrote `snapshot`, if any.
fn run_file_spec(snapshot: &Path) -> anyhow::Result<Option<ExactSpec>> {
    let dir = snapshot.parent().unwrap_or(Path::new("."));
    let path = dir.join(RUN_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    text.lines()
        .find_map(|l| l.strip_prefix("exact="))
        .map(|e| ExactSpec::from_text(e).with_context(|| format!("reading {}", path.display())))
        .transpose()
}

fn state_arg(name: &str, v: &Option<Vec<f64>>) -> anyhow::Result<Option<State>> {
    match v {
        None => Ok(None),
        Some(v) if v.len() == 3 => Ok(Some(State {
            rho: v[0],
            v: v[1],
            p: v[2],
        })),
        Some(v) => bail!(
            "--{name} takes rho,v,P (three numbers), got {} numbers",
            v.len()
        ),
    }
}

/// The exact solution to draw: `--exact`, else the run file's, with the
/// options' parameters over the run file's over the defaults.
fn choose_spec(args: &PlotArgs, snap: &Snapshot) -> anyhow::Result<Option<ExactSpec>> {
    let recorded = run_file_spec(&args.snapshot)?;
    let kind = match (args.exact, &recorded) {
        (Some(ExactKind::None), _) | (None, None) => return Ok(None),
        (Some(k), _) => k,
        (None, Some(ExactSpec::Tube(..))) => ExactKind::Sod,
        (None, Some(ExactSpec::Sedov(..))) => ExactKind::Sedov,
        (None, Some(ExactSpec::Noh(..))) => ExactKind::Noh,
    };
    let left = state_arg("left", &args.left)?;
    let right = state_arg("right", &args.right)?;
    Ok(Some(match (kind, recorded) {
        (ExactKind::Sod, Some(ExactSpec::Tube(l, r, g))) => ExactSpec::Tube(
            left.unwrap_or(l),
            right.unwrap_or(r),
            args.gamma.unwrap_or(g),
        ),
        (ExactKind::Sod, _) => ExactSpec::Tube(
            left.unwrap_or(SOD.0),
            right.unwrap_or(SOD.1),
            args.gamma.unwrap_or(snap.gamma),
        ),
        (ExactKind::Sedov, Some(ExactSpec::Sedov(e, rho, g))) => {
            ExactSpec::Sedov(args.energy.unwrap_or(e), rho, args.gamma.unwrap_or(g))
        }
        (ExactKind::Sedov, _) => ExactSpec::Sedov(
            args.energy.unwrap_or(1.0),
            1.0,
            args.gamma.unwrap_or(snap.gamma),
        ),
        (ExactKind::Noh, Some(ExactSpec::Noh(g))) => ExactSpec::Noh(args.gamma.unwrap_or(g)),
        (ExactKind::Noh, _) => ExactSpec::Noh(args.gamma.unwrap_or(snap.gamma)),
        (ExactKind::None, _) => return Ok(None),
    }))
}

fn kind_name(spec: &ExactSpec) -> &'static str {
    match spec {
        ExactSpec::Tube(..) => "Riemann",
        ExactSpec::Sedov(..) => "Sedov",
        ExactSpec::Noh(..) => "Noh",
    }
}

/// Points of the exact curve along the profile.
const CURVE_POINTS: usize = 1500;

/// `simd-sph plot`.
pub fn plot(args: &PlotArgs) -> anyhow::Result<()> {
    let path = &args.snapshot;
    let snap = snapfile::read(path, args.h_convention.map(Into::into))?;
    let n = snap.len();
    if n == 0 {
        bail!("{}: the snapshot has no particles", path.display());
    }
    let rho = snap.rho.as_ref().with_context(|| {
        format!(
            "{}: plot needs the density rho of every particle, and this snapshot has none \
             (CSV column `rho`, HDF5 dataset PartType0/Densities)",
            path.display()
        )
    })?;
    let spec = choose_spec(args, &snap)?;
    let profile = args.profile.unwrap_or(match (&spec, snap.dim) {
        (Some(ExactSpec::Tube(..)), _) | (_, 1) => Profile::X,
        _ => Profile::R,
    });
    let dim = snap.dim;
    let axes = match &args.box_edges {
        Some(b) => options::parse_box(b, dim)?,
        None => snapfile::snapshot_box(&snap),
    };

    // The coordinate and the velocity along it.
    let (coord, vel): (Vec<f64>, Vec<f64>) = match profile {
        Profile::X => (snap.pos[0].clone(), snap.vel[0].clone()),
        Profile::R => {
            let centre: Vec<f64> = match &args.centre {
                Some(c) if c.len() == dim => c.clone(),
                Some(c) => bail!(
                    "--centre takes {dim} numbers for a {dim}D snapshot, got {}",
                    c.len()
                ),
                None => (0..dim)
                    .map(|k| axes[k].map_or(0.0, |(lo, hi)| 0.5 * (lo + hi)))
                    .collect(),
            };
            (0..n)
                .map(|i| {
                    let d: Vec<f64> = (0..dim)
                        .map(|k| {
                            let mut d = snap.pos[k][i] - centre[k];
                            if let Some((lo, hi)) = axes[k] {
                                let l = hi - lo;
                                d -= l * (d / l).round();
                            }
                            d
                        })
                        .collect();
                    let r = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let vr = if r > 0.0 {
                        (0..dim).map(|k| snap.vel[k][i] * d[k]).sum::<f64>() / r
                    } else {
                        0.0
                    };
                    (r, vr)
                })
                .unzip()
        }
    };
    let pressure: Vec<f64> = match &snap.p {
        Some(p) => p.clone(),
        None => rho
            .iter()
            .zip(&snap.u)
            .map(|(r, u)| (snap.gamma - 1.0) * r * u)
            .collect(),
    };
    let data = [rho.as_slice(), &vel, &pressure, &snap.u];

    let t = args.time.unwrap_or(snap.time);
    let mut curve: Option<(Vec<f64>, [Vec<f64>; 4], String)> = None;
    if let Some(spec) = &spec {
        let box_x = if profile == Profile::X { axes[0] } else { None };
        let reference = spec
            .reference(dim, box_x)
            .context("the parameters of the exact solution")?;
        let (lo, hi) = coord
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let lo = if profile == Profile::R { 0.0 } else { lo };
        let gamma = match spec {
            ExactSpec::Tube(_, _, g) | ExactSpec::Sedov(_, _, g) | ExactSpec::Noh(g) => *g,
        };
        let xs: Vec<f64> = (0..CURVE_POINTS)
            .map(|i| lo + (hi - lo) * i as f64 / (CURVE_POINTS - 1) as f64)
            .collect();
        let mut ys: [Vec<f64>; 4] = Default::default();
        for &x in &xs {
            let (r, v, p) = reference.sample(x, t).with_context(|| {
                format!(
                    "the exact {} solution at t = {t} (the snapshot's time; --time sets another)",
                    kind_name(spec)
                )
            })?;
            let u = simd_sph::exact::internal_energy(r, p, gamma);
            for (y, value) in ys.iter_mut().zip([r, v, p, u]) {
                y.push(if value.is_finite() { value } else { f64::NAN });
            }
        }
        // Keep each panel's range near the particles': cut the curve where
        // it goes more than the particles' span beyond them (the Sedov
        // temperature diverges at r = 0), but keep plateaus the particles
        // fall short of (Noh's post-shock density).
        for (y, d) in ys.iter_mut().zip(&data) {
            let (dlo, dhi) = d
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let span = (dhi - dlo).max(dhi.abs().max(dlo.abs()) * 1e-3);
            for v in y.iter_mut() {
                if *v > dhi + span || *v < dlo - span {
                    *v = f64::NAN;
                }
            }
        }
        curve = Some((xs, ys, format!("exact ({})", kind_name(spec))));
    }

    let x_label = match profile {
        Profile::X => "x",
        Profile::R => "r",
    };
    let density_title = format!("density, t = {}", format_value(snap.time));
    let titles = [
        (density_title.as_str(), "rho"),
        (
            if profile == Profile::X {
                "velocity v_x"
            } else {
                "radial velocity"
            },
            if profile == Profile::X { "v_x" } else { "v_r" },
        ),
        ("pressure", "P"),
        ("internal energy", "u"),
    ];
    let panels: Vec<Panel<'_>> = titles
        .iter()
        .enumerate()
        .map(|(i, &(title, y_label))| Panel {
            title,
            x_label,
            y_label,
            x: &coord,
            y: data[i],
            exact: curve.as_ref().map(|(xs, ys, label)| Curve {
                x: xs,
                y: &ys[i],
                label,
            }),
        })
        .collect();
    picture::plot_profiles(&panels, &args.out)?;
    let what = match (&spec, args.exact) {
        (None, _) => "no exact solution".to_string(),
        (Some(s), Some(_)) => format!("exact {} solution", kind_name(s)),
        (Some(s), None) => format!("exact {} solution (from {RUN_FILE})", kind_name(s)),
    };
    println!(
        "{}: rho, {}, P, u against {x_label} of {n} particles at t = {}; {what}",
        args.out.display(),
        titles[1].1,
        format_value(t)
    );
    Ok(())
}
