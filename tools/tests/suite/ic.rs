//! Initial conditions as other codes write them: positions on or beyond
//! the periodic box edge (SWIFT wraps them) and SWIFT's smoothing length.

use crate::common::{dir, fails, read, s, simd_sph};

/// A 16 x 16 lattice at x = i/16, y = j/16 for j = 1..=16, so that the
/// last row lies exactly on the upper edge y = 1 (as SWIFT's
/// UniformBox_2D makeIC writes it); particle 1 is moved to x = -0.25 and
/// particle 2 to x = 3.5 (their lattice x plus -1 and +3 box lengths).
/// Returns (id, x, y) rows.
fn edge_lattice() -> Vec<(u64, f64, f64)> {
    let n = 16;
    let mut rows = Vec::new();
    for j in 1..=n {
        for i in 0..n {
            let id = rows.len() as u64;
            rows.push((id, i as f64 / n as f64, j as f64 / n as f64));
        }
    }
    rows[1].1 = 0.75 - 1.0;
    rows[2].1 = 0.5 + 3.0;
    rows
}

/// Particles with y = 1 (16) plus the two shifted in x.
const WRAPPED: usize = 16 + 2;

fn write_csv(path: &std::path::Path, rows: &[(u64, f64, f64)], x1: &str) {
    let mut text = String::from("# simd-sph dim=2 box=1,1,0 periodic=1,1,0\nid,x,y,vx,vy,m,u\n");
    for &(id, x, y) in rows {
        let x = if id == 1 {
            x1.to_string()
        } else {
            x.to_string()
        };
        text.push_str(&format!("{id},{x},{y},0,0,{},1\n", 1.0 / rows.len() as f64));
    }
    std::fs::write(path, text).unwrap();
}

/// Runs one tiny step; returns stderr.
fn run_ic(ic: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        "--ic",
        s(ic),
        "--dt",
        "1e-7",
        "--max-steps",
        "1",
        "--quiet",
        "--precision",
        "f64",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    let o = simd_sph(&args);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        o.status.success(),
        "{args:?} failed:\n{}\n{stderr}",
        String::from_utf8_lossy(&o.stdout)
    );
    stderr
}

/// final.csv as id -> (x, y).
fn final_positions(out: &std::path::Path) -> std::collections::HashMap<u64, (f64, f64)> {
    let text = read(&out.join("final.csv"));
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ci, cx, cy) = (col("id"), col("x"), col("y"));
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (
                v[ci].parse().unwrap(),
                (v[cx].parse().unwrap(), v[cy].parse().unwrap()),
            )
        })
        .collect()
}

fn check_wrapped(out: &std::path::Path, stderr: &str) {
    assert!(
        stderr.contains(&format!(
            "wrapped {WRAPPED} particle positions into the periodic box"
        )),
        "{stderr}"
    );
    let pos = final_positions(out);
    assert_eq!(pos.len(), 256);
    for (id, &(x, y)) in &pos {
        assert!(
            (0.0..1.0).contains(&x) && (0.0..1.0).contains(&y),
            "{id}: {x}, {y}"
        );
    }
    // The particles barely move in one step of 1e-7.
    let near = |a: f64, b: f64| (a - b).abs() < 1e-6;
    assert!(near(pos[&1].0, 0.75), "{:?}", pos[&1]);
    assert!(near(pos[&2].0, 0.5), "{:?}", pos[&2]);
    // The row on y = 1 is now on y = 0.
    assert!(
        near(pos[&(15 * 16 + 3)].1, 0.0),
        "{:?}",
        pos[&(15 * 16 + 3)]
    );
}

#[test]
fn csv_positions_on_and_beyond_the_periodic_edge_are_wrapped() {
    let _serial = crate::common::serial();
    let d = dir("wrap-csv");
    std::fs::create_dir_all(&d).unwrap();
    let ic = d.join("edge.csv");
    write_csv(&ic, &edge_lattice(), "-0.25");
    let out = d.join("out");
    let stderr = run_ic(&ic, &out, &[]);
    check_wrapped(&out, &stderr);
    // Not finite: still refused, naming the file, the particle's line
    // and the field.
    let nan = d.join("nan.csv");
    write_csv(&nan, &edge_lattice(), "NaN");
    let e = fails(&["run", "--ic", s(&nan), "--out", s(&d.join("nan"))]);
    assert!(
        e.contains("nan.csv:4: column 'x': 'NaN' is not finite"),
        "{e}"
    );
}

#[cfg(feature = "hdf5")]
mod hdf5_ic {
    use super::*;
    use crate::common::h5w::{create, dataset, swift_2d_header};

    /// SWIFT's makeIC layout in 2D: no HydroScheme group, no marker,
    /// SmoothingLength `h` (SWIFT's convention) when given.
    pub(crate) fn swift_ic(path: &std::path::Path, rows: &[(u64, f64, f64)], h: Option<f64>) {
        let n = rows.len();
        create(path, |f| {
            swift_2d_header(f, n);
            let g = f.create_group("PartType0").unwrap();
            let coords: Vec<f64> = rows.iter().flat_map(|r| [r.1, r.2, 0.0]).collect();
            dataset(&g, "Coordinates", &[n, 3], &coords);
            dataset(&g, "Velocities", &[n, 3], &vec![0.0f64; 3 * n]);
            let ids: Vec<u64> = rows.iter().map(|r| r.0).collect();
            dataset(&g, "ParticleIDs", &[n], &ids);
            dataset(&g, "Masses", &[n], &vec![1.0 / n as f64; n]);
            dataset(&g, "InternalEnergy", &[n], &vec![1.0f64; n]);
            if let Some(h) = h {
                dataset(&g, "SmoothingLength", &[n], &vec![h; n]);
            }
        });
    }

    #[test]
    fn hdf5_positions_on_and_beyond_the_periodic_edge_are_wrapped() {
        let _serial = crate::common::serial();
        let d = dir("wrap-hdf5");
        std::fs::create_dir_all(&d).unwrap();
        let ic = d.join("edge.hdf5");
        swift_ic(&ic, &edge_lattice(), None);
        let out = d.join("out");
        let stderr = run_ic(&ic, &out, &[]);
        check_wrapped(&out, &stderr);
        let mut rows = edge_lattice();
        rows[1].1 = f64::NAN;
        let nan = d.join("nan.hdf5");
        swift_ic(&nan, &rows, None);
        let e = fails(&["run", "--ic", s(&nan), "--out", s(&d.join("nan"))]);
        assert!(
            e.contains("nan.hdf5") && e.contains("Coordinates[1, 0] (particle 1) = NaN"),
            "{e}"
        );
    }

    /// `--h-convention` on `run --ic` and `render`: SWIFT's h is taken by
    /// default for an HDF5 file without a marker, and said so.
    #[test]
    fn hdf5_swift_smoothing_length_convention_on_the_command_line() {
        let _serial = crate::common::serial();
        let d = dir("h-conv");
        std::fs::create_dir_all(&d).unwrap();
        let ic = d.join("swift.hdf5");
        let mut rows = edge_lattice();
        rows.iter_mut().for_each(|r| r.2 = r.2.min(0.99));
        swift_ic(&ic, &rows, Some(0.1));
        let note = "smoothing length read as SWIFT's h: support radius = 1.778002 h";
        let stderr = run_ic(&ic, &d.join("a"), &[]);
        assert!(stderr.contains(note), "{stderr}");
        let stderr = run_ic(&ic, &d.join("b"), &["--h-convention", "support"]);
        assert!(!stderr.contains(note), "{stderr}");
        let o = simd_sph(&[
            "render",
            s(&d.join("a").join("final.csv")),
            "--h-convention",
            "swift",
            "--out",
            s(&d.join("a.png")),
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{stderr}");
        // final.csv has simd-sph's `# simd-sph` line: the flag is overruled.
        assert!(stderr.contains("--h-convention swift ignored"), "{stderr}");
    }
}
