//! `simd-sph render`, `plot` and `run --render-every` end to end: the
//! pictures show the physics where it is (the Sedov ring at the exact
//! radius, the mass in a column projection), have the promised size, and
//! bad snapshots end in a message naming the file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common::{dir, fails, ok, read, s};
use simd_sph::exact::sedov::Sedov;

/// One 2D Sedov run (64^2 particles, E = 1, rho = 1, gamma = 5/3, to
/// t = 0.1) shared by the tests that need a blast.
fn sedov_64() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = dir("sedov64");
        ok(&["run", "sedov", "--n", "64", "--quiet", "--out", s(&d)]);
        d
    })
}

/// The grid file `render --grid-out` writes: (nx, ny, extent, x, y, value).
struct Grid {
    extent: [f64; 4],
    nx: usize,
    ny: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    v: Vec<f64>,
}

fn read_grid(p: &Path) -> Grid {
    let text = read(p);
    let mut lines = text.lines();
    let meta = lines.next().unwrap();
    assert!(meta.starts_with("# simd-sph map "), "{meta}");
    let key = |k: &str| -> &str {
        meta.split_whitespace()
            .find_map(|t| t.strip_prefix(k).and_then(|r| r.strip_prefix('=')))
            .unwrap_or_else(|| panic!("no {k} in {meta}"))
    };
    let e: Vec<f64> = key("extent")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let mut g = Grid {
        extent: [e[0], e[1], e[2], e[3]],
        nx: key("nx").parse().unwrap(),
        ny: key("ny").parse().unwrap(),
        x: Vec::new(),
        y: Vec::new(),
        v: Vec::new(),
    };
    lines.next().unwrap();
    for l in lines {
        let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
        g.x.push(f[0]);
        g.y.push(f[1]);
        g.v.push(f[2]);
    }
    assert_eq!(g.v.len(), g.nx * g.ny);
    g
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(p: &Path) -> (u32, u32) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        p.display()
    );
    assert_eq!(&b[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// Total particle mass of a snapshot CSV (the `m` column).
fn csv_mass(p: &Path) -> f64 {
    let text = read(p);
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let m = header.iter().position(|&c| c == "m").unwrap();
    lines
        .map(|l| l.split(',').nth(m).unwrap().parse::<f64>().unwrap())
        .sum()
}

/// The density map of the blast has its ring, the azimuthally averaged
/// maximum of the interpolated grid, within 5% of the exact shock radius.
#[test]
fn sedov_map_ring_is_at_the_exact_radius() {
    let d = sedov_64();
    let png = d.join("rho.png");
    let grid = d.join("rho.csv");
    let out = ok(&[
        "render",
        s(&d.join("final.csv")),
        "--field",
        "rho",
        "--out",
        s(&png),
        "--grid-out",
        s(&grid),
    ]);
    assert!(out.contains("mass on the map"), "{out}");
    let g = read_grid(&grid);
    assert_eq!(g.extent, [-0.5, 0.5, -0.5, 0.5]);
    // Rings one particle spacing wide about the centre.
    let dr = 1.0 / 64.0;
    let bins = (0.5 / dr) as usize;
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for i in 0..g.v.len() {
        let b = ((g.x[i].powi(2) + g.y[i].powi(2)).sqrt() / dr) as usize;
        if b < bins {
            sum[b] += g.v[i];
            count[b] += 1;
        }
    }
    let (peak, _) = (0..bins)
        .map(|b| (b, sum[b] / count[b].max(1) as f64))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let r_map = (peak as f64 + 0.5) * dr;
    let r_exact = Sedov::new(2, 5.0 / 3.0, 1.0, 1.0)
        .unwrap()
        .shock_radius(0.1)
        .unwrap();
    let err = (r_map - r_exact) / r_exact;
    assert!(
        err.abs() < 0.05,
        "ring at r = {r_map}, exact shock radius {r_exact}: relative error {err}"
    );
    let (w, h) = png_size(&png);
    assert!(w > 480 && h > 480, "{w} x {h}");
}

/// The Sedov run's summary compares the shock radius with the exact one,
/// and `plot` finds the exact solution from the run's run.txt.
#[test]
fn plot_infers_the_exact_solution_and_has_its_size() {
    let d = sedov_64();
    let png = d.join("profile.png");
    let out = ok(&["plot", s(&d.join("final.csv")), "--out", s(&png)]);
    assert!(
        out.contains("against r") && out.contains("exact Sedov solution (from run.txt)"),
        "{out}"
    );
    assert_eq!(png_size(&png), (1000, 760));

    let t = dir("sod-plot");
    let summary = ok(&["run", "sod", "--n", "200", "--quiet", "--out", s(&t)]);
    let l1: f64 = summary
        .lines()
        .find_map(|l| l.trim().strip_prefix("density L1 error"))
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no L1 line in\n{summary}"))
        .parse()
        .unwrap();
    assert!(l1 > 0.0 && l1 < 0.02, "Sod L1 density error {l1}");
    let png = t.join("sod.png");
    let out = ok(&[
        "plot",
        s(&t.join("final.csv")),
        "--profile",
        "x",
        "--exact",
        "sod",
        "--out",
        s(&png),
    ]);
    assert!(
        out.contains("v_x") && out.contains("exact Riemann"),
        "{out}"
    );
    assert_eq!(png_size(&png), (1000, 760));
    // No exact solution on request.
    let out = ok(&[
        "plot",
        s(&t.join("final.csv")),
        "--exact",
        "none",
        "--out",
        s(&png),
    ]);
    assert!(out.contains("no exact solution"), "{out}");
}

/// The summary of a Sedov run states the shock radius and its error.
#[test]
fn sedov_summary_states_the_shock_radius() {
    let d = dir("sedov-summary");
    let out = ok(&[
        "run",
        "sedov",
        "--n",
        "32",
        "--t-end",
        "0.05",
        "--quiet",
        "--out",
        s(&d),
    ]);
    let line = out
        .lines()
        .find(|l| l.contains("shock radius"))
        .unwrap_or_else(|| panic!("no shock radius in\n{out}"));
    let pct: f64 = line
        .split("relative error ")
        .nth(1)
        .and_then(|r| r.split('%').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(pct.abs() < 10.0, "{line}");
}

/// The column density of a 3D snapshot integrates to the particles' mass.
#[test]
fn column_projection_conserves_mass() {
    let d = dir("sedov3d");
    ok(&[
        "run",
        "sedov",
        "--dim",
        "3",
        "--n",
        "16",
        "--t-end",
        "0.01",
        "--quiet",
        "--out",
        s(&d),
    ]);
    let fin = d.join("final.csv");
    let grid = d.join("column.csv");
    let png = d.join("column.png");
    ok(&[
        "render",
        s(&fin),
        "--project",
        "--res",
        "160",
        "--out",
        s(&png),
        "--grid-out",
        s(&grid),
    ]);
    let g = read_grid(&grid);
    let cell =
        (g.extent[1] - g.extent[0]) / g.nx as f64 * (g.extent[3] - g.extent[2]) / g.ny as f64;
    let on_map: f64 = g.v.iter().sum::<f64>() * cell;
    let mass = csv_mass(&fin);
    assert!(
        ((on_map - mass) / mass).abs() < 0.02,
        "column density integrates to {on_map}, the particles have {mass}"
    );
    // A slice and a field other than rho render too.
    ok(&[
        "render",
        s(&fin),
        "--slice",
        "0.1",
        "--field",
        "p",
        "--log",
        "--out",
        s(&png),
    ]);
    assert!(png_size(&png).0 > 0);
}

/// `run --render-every K` writes frames from step 0 every K steps.
#[test]
fn run_writes_frames() {
    let d = dir("frames");
    let out = ok(&[
        "run",
        "sedov",
        "--n",
        "16",
        "--max-steps",
        "12",
        "--render-every",
        "5",
        "--field",
        "u",
        "--quiet",
        "--out",
        s(&d),
    ]);
    assert!(out.contains("3 frames"), "{out}");
    for step in [0, 5, 10] {
        let f = d.join(format!("frame_{step:06}.png"));
        assert!(png_size(&f).0 > 0, "{}", f.display());
    }
    let e = fails(&["run", "sod", "--render-every", "5", "--out", s(&d)]);
    assert!(e.contains("1D"), "{e}");
}

/// Truncated and malformed snapshots: a message naming the file, a
/// non-zero exit, no panic.
#[test]
fn bad_snapshots_name_the_file() {
    let d = dir("bad-snapshots");
    std::fs::create_dir_all(&d).unwrap();
    let png = d.join("x.png");
    let good = sedov_64().join("final.csv");
    let text = read(&good);

    let cut = d.join("truncated.csv");
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    let garbage = d.join("garbage.csv");
    std::fs::write(&garbage, "this is not,a snapshot\n1,2\n").unwrap();
    let empty = d.join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let no_rho = d.join("no-rho.csv");
    std::fs::write(&no_rho, "id,x,y,vx,vy,m,h,u\n0,0.1,0.2,0,0,1,0.3,1\n").unwrap();
    let nan = d.join("nan.csv");
    std::fs::write(
        &nan,
        "id,x,y,vx,vy,m,h,rho,u\n0,0.1,0.2,0,0,1,0.3,1,1\n1,0.1,0.2,0,0,1,0.3,nan,1\n",
    )
    .unwrap();
    let missing = d.join("missing.csv");
    for cmd in ["render", "plot"] {
        for (file, says) in [
            (&cut, "fields, header has"),
            (&garbage, "unknown column"),
            (&empty, "no header"),
            (&no_rho, "rho"),
            (&nan, "not finite"),
            (&missing, "No such file"),
        ] {
            let e = fails(&[cmd, s(file), "--out", s(&png)]);
            assert!(
                e.contains(s(file)) && e.contains(says),
                "{cmd} {}: {e}",
                file.display()
            );
        }
    }
    let no_h = d.join("no-h.csv");
    std::fs::write(&no_h, "id,x,y,vx,vy,m,rho,u\n0,0.1,0.2,0,0,1,1,1\n").unwrap();
    let e = fails(&["render", s(&no_h), "--out", s(&png)]);
    assert!(
        e.contains(s(&no_h)) && e.contains("smoothing length"),
        "{e}"
    );
    // A 1D snapshot has no map; 2D has no slices.
    let one_d = d.join("one-d.csv");
    std::fs::write(&one_d, "id,x,vx,m,h,rho,u\n0,0.1,0,1,0.3,1,1\n").unwrap();
    let e = fails(&["render", s(&one_d), "--out", s(&png)]);
    assert!(e.contains(s(&one_d)) && e.contains("1D"), "{e}");
    let e = fails(&["render", s(&good), "--project", "--out", s(&png)]);
    assert!(e.contains("3D"), "{e}");
    let e = fails(&["render", s(&good), "--res", "0", "--out", s(&png)]);
    assert!(e.contains("--res"), "{e}");
    // An output that cannot be written names itself.
    let e = fails(&["render", s(&good), "--out", "/nonexistent/dir/x.png"]);
    assert!(e.contains("/nonexistent/dir/x.png"), "{e}");
}
