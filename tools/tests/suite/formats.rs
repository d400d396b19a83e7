//! Snapshot formats on the command line: `run --snap-format` writes CSV,
//! VTK and HDF5 files that read back, `run --ic FILE.hdf5` runs
//! SWIFT/GADGET initial conditions, and a build without HDF5 says which
//! feature it lacks.

use std::collections::HashMap;
use std::path::Path;

use crate::common::{dir, fails, ok, read, s};
use simd_sph_formats::csv;

/// Decodes standard base64 (RFC 4648, padded).
fn base64_decode(text: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => 0,
            _ => panic!("not base64: {c}"),
        }
    };
    let clean: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let mut out = Vec::new();
    for quad in clean.chunks(4) {
        let pad = quad.iter().filter(|&&c| c == b'=').count();
        let n = quad.iter().fold(0u32, |n, &c| (n << 6) | val(c));
        out.extend_from_slice(&[(n >> 16) as u8, (n >> 8) as u8, n as u8][..3 - pad]);
    }
    out
}

/// The points of a .vtu file and its Float64 point-data arrays by name.
fn read_vtu(p: &Path) -> (usize, HashMap<String, Vec<f64>>) {
    let text = read(p);
    let points: usize = text
        .split("NumberOfPoints=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .unwrap_or_else(|| panic!("{}: no NumberOfPoints", p.display()))
        .parse()
        .unwrap();
    let mut arrays = HashMap::new();
    for part in text.split("<DataArray ").skip(1) {
        let (attrs, rest) = part.split_once('>').unwrap();
        let name = attrs
            .split("Name=\"")
            .nth(1)
            .and_then(|r| r.split('"').next());
        let binary = attrs.contains("format=\"binary\"") && attrs.contains("Float64");
        if let (Some(name), true) = (name, binary) {
            let body = rest.split("</DataArray>").next().unwrap();
            let bytes = base64_decode(body);
            // header_type UInt64: the byte count, then the values.
            let count = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
            assert_eq!(count, bytes.len() - 8, "{name}");
            let values = bytes[8..]
                .chunks(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            arrays.insert(name.to_string(), values);
        }
    }
    (points, arrays)
}

/// CSV and VTK snapshots (and HDF5 with the feature) of one run hold the
/// same particles; the CSV ones keep time and box in their comment line.
#[test]
fn snapshot_formats_read_back() {
    let _serial = crate::common::serial();
    let d = dir("formats");
    let mut formats = "csv,vtk".to_string();
    if cfg!(feature = "hdf5") {
        formats.push_str(",hdf5");
    }
    let out = ok(&[
        "run",
        "sedov",
        "--n",
        "16",
        "--max-steps",
        "10",
        "--snap-every",
        "5",
        "--snap-format",
        &formats,
        "--quiet",
        "--out",
        s(&d),
    ]);
    assert!(out.contains("final.vtu"), "{out}");
    let snap = csv::read_snapshot(&d.join("final.csv")).unwrap();
    assert_eq!(snap.len(), 256);
    assert_eq!(snap.step, 10);
    assert!(snap.time > 0.0);
    assert_eq!(&snap.box_size[..2], &[1.0, 1.0]);
    assert_eq!(&snap.periodic[..2], &[true, true]);
    let mid = csv::read_snapshot(&d.join("snap_000005.csv")).unwrap();
    assert_eq!(mid.step, 5);

    for name in ["snap_000005.vtu", "snap_000010.vtu", "final.vtu"] {
        assert!(d.join(name).exists(), "{name}");
    }
    let (points, arrays) = read_vtu(&d.join("final.vtu"));
    assert_eq!(points, 256);
    assert_eq!(arrays["rho"], snap.rho.clone().unwrap());
    assert_eq!(arrays["u"], snap.u);
    assert_eq!(arrays["mass"], snap.mass);

    #[cfg(feature = "hdf5")]
    {
        let h = simd_sph_formats::hdf5::read_snapshot(&d.join("final.hdf5")).unwrap();
        assert_eq!(h, snap);
        let h5 = simd_sph_formats::hdf5::read_snapshot(&d.join("snap_000005.hdf5")).unwrap();
        assert_eq!(h5, mid);
        // The HDF5 snapshot renders and plots like the CSV one.
        let png = d.join("map.png");
        ok(&["render", s(&d.join("final.hdf5")), "--out", s(&png)]);
        ok(&["plot", s(&d.join("final.hdf5")), "--out", s(&png)]);
    }
}

/// Without the hdf5 feature every HDF5 request names the feature.
#[cfg(not(feature = "hdf5"))]
#[test]
fn hdf5_needs_the_feature() {
    let d = dir("no-hdf5");
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("ic.hdf5");
    std::fs::write(&f, "not really").unwrap();
    let png = d.join("x.png");
    for args in [
        vec!["run", "--ic", s(&f), "--out", s(&d)],
        vec!["run", "sedov", "--snap-format", "csv,hdf5", "--out", s(&d)],
        vec!["render", s(&f), "--out", s(&png)],
        vec!["plot", s(&f), "--out", s(&png)],
    ] {
        let e = fails(&args);
        assert!(e.contains("--features hdf5"), "{args:?}: {e}");
    }
    // Nothing was run.
    assert!(!d.join("final.csv").exists());
}

#[cfg(feature = "hdf5")]
mod hdf5_ic {
    use super::*;

    use crate::common::h5w::{attr, create, dataset, edit, scalar, swift_2d_header};

    /// Lattice of n^dim points in the unit box, as N x 3 rows (z = 0 in 2D).
    fn lattice(n: usize, dim: usize) -> Vec<f64> {
        let total = n.pow(dim as u32);
        let mut rows = vec![0.0; 3 * total];
        for i in 0..total {
            let mut r = i;
            for k in 0..dim {
                rows[3 * i + k] = ((r % n) as f64 + 0.5) / n as f64;
                r /= n;
            }
        }
        rows
    }

    /// GADGET style: 3D, scalar BoxSize, f32 data, 32-bit ids and
    /// counts, masses in MassTable, no SmoothingLength.
    fn gadget_3d(path: &Path, n: usize) -> usize {
        let total = n * n * n;
        create(path, |f| {
            let h = f.create_group("Header").unwrap();
            scalar(&h, "BoxSize", 1.0f64);
            attr(&h, "NumPart_ThisFile", &[total as u32, 0, 0, 0, 0, 0]);
            attr(&h, "NumPart_Total", &[total as u32, 0, 0, 0, 0, 0]);
            attr(&h, "NumPart_Total_HighWord", &[0u32; 6]);
            attr(
                &h,
                "MassTable",
                &[1.0 / total as f64, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
            scalar(&h, "Time", 0.0f64);
            scalar(&h, "NumFilesPerSnapshot", 1i32);
            scalar(&h, "Flag_Entropy_ICs", 0i32);
            let g = f.create_group("PartType0").unwrap();
            let pos: Vec<f32> = lattice(n, 3).iter().map(|&x| x as f32).collect();
            dataset(&g, "Coordinates", &[total, 3], &pos);
            dataset(&g, "Velocities", &[total, 3], &vec![0.0f32; 3 * total]);
            let ids: Vec<u32> = (1..=total as u32).collect();
            dataset(&g, "ParticleIDs", &[total], &ids);
            dataset(&g, "InternalEnergy", &[total], &vec![1.0f32; total]);
        });
        total
    }

    /// SWIFT style: 2D (Header/Dimension), BoxSize with three entries,
    /// f64 data, plural dataset names, 64-bit ids, Masses, a velocity.
    fn swift_2d(path: &Path, n: usize) -> usize {
        let total = n * n;
        create(path, |f| {
            swift_2d_header(f, total);
            let g = f.create_group("PartType0").unwrap();
            dataset(&g, "Coordinates", &[total, 3], &lattice(n, 2));
            let mut vel = vec![0.0f64; 3 * total];
            for i in 0..total {
                vel[3 * i] = 0.1;
            }
            dataset(&g, "Velocities", &[total, 3], &vel);
            let ids: Vec<u64> = (0..total as u64).collect();
            dataset(&g, "ParticleIDs", &[total], &ids);
            dataset(&g, "Masses", &[total], &vec![1.0 / total as f64; total]);
            dataset(&g, "InternalEnergies", &[total], &vec![1.5f64; total]);
        });
        total
    }

    /// Both layouts run; the box comes from BoxSize, the dimension from
    /// the file, h is estimated.
    #[test]
    fn hdf5_initial_conditions_run() {
        let _serial = crate::common::serial();
        let d = dir("hdf5-ic");
        std::fs::create_dir_all(&d).unwrap();
        for (name, make, dim) in [
            ("gadget3d.hdf5", gadget_3d as fn(&Path, usize) -> usize, 3),
            ("swift2d.hdf5", swift_2d, 2),
        ] {
            let ic = d.join(name);
            let n = make(&ic, 8);
            let out_dir = d.join(name.trim_end_matches(".hdf5"));
            let out = ok(&[
                "run",
                "--ic",
                s(&ic),
                "--t-end",
                "0.002",
                "--quiet",
                "--snap-format",
                "hdf5",
                "--out",
                s(&out_dir),
            ]);
            let boxes = vec!["[0, 1)"; dim].join(" x ");
            assert!(out.contains(&format!("(box {boxes})")), "{out}");
            assert!(out.contains(&format!("{dim}D")), "{out}");
            assert!(out.contains(&format!("particles          {n}")), "{out}");
            let fin = simd_sph_formats::hdf5::read_snapshot(&out_dir.join("final.hdf5")).unwrap();
            assert_eq!((fin.dim, fin.len()), (dim, n));
            assert!(fin.periodic[..dim].iter().all(|&p| p));
            // Our own HDF5 output runs again as initial conditions.
            ok(&[
                "run",
                "--ic",
                s(&out_dir.join("final.hdf5")),
                "--t-end",
                "0.001",
                "--quiet",
                "--out",
                s(&out_dir.join("again")),
            ]);
        }
        // A damaged file: its name and no panic.
        let bad = d.join("bad.hdf5");
        let bytes = std::fs::read(d.join("swift2d.hdf5")).unwrap();
        std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
        for args in [
            vec!["run", "--ic", s(&bad), "--out", s(&d)],
            vec!["render", s(&bad), "--out", s(&d.join("x.png"))],
            vec!["plot", s(&bad), "--out", s(&d.join("x.png"))],
        ] {
            let e = fails(&args);
            assert!(e.contains(s(&bad)), "{args:?}: {e}");
        }
        // An IC without Velocities names the dataset.
        let f = d.join("novel.hdf5");
        swift_2d(&f, 4);
        edit(&f, |file| {
            file.group("PartType0")
                .unwrap()
                .unlink("Velocities")
                .unwrap();
        });
        let e = fails(&["run", "--ic", s(&f), "--out", s(&d)]);
        assert!(e.contains("PartType0/Velocities"), "{e}");
    }
}
