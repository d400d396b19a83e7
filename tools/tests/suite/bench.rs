//! `simd-sph bench --quick` and `--overhead --quick`: the tables have their
//! shape (columns, one row per problem and configuration, numbers where
//! numbers belong), and the Sedov job is the one `simd-sph run` runs.
//! Timings are not checked: they depend on the machine and its load.

use crate::common::{dir, fails, ok, s};

/// The Markdown table rows of `out` (header, separator, rows), as cells.
fn table(out: &str) -> Vec<Vec<&str>> {
    out.lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect()
}

/// The cell as a number, or a panic naming row and column.
fn number(row: &[&str], i: usize, name: &str, col: usize) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|e| panic!("row {i} {name}: {:?}: {e}", row[col]))
}

/// A ratio column: a positive number where it applies, "-" elsewhere.
fn check_ratio(row: &[&str], i: usize, name: &str, col: usize, applies: bool) {
    if applies {
        let r = number(row, i, name, col);
        assert!(r.is_finite() && r > 0.0, "row {i} {name} = {r}");
    } else {
        assert_eq!(row[col], "-", "row {i} {name}");
    }
}

#[test]
fn quick_bench_prints_one_table() {
    let out = ok(&["bench", "--quick", "--steps", "2", "--warmup", "1"]);
    let table = table(&out);
    let header = &table[0];
    let columns = [
        "problem",
        "N",
        "neighbours",
        "pair eff.",
        "lanes in reach",
        "engine",
        "threads",
        "grid ns",
        "density ns",
        "force ns",
        "step ns",
        "M updates/s",
        "vs scalar",
        "vs 1 thread",
        "h iter./step",
        "steps",
        "wall s",
        "peak B/particle",
    ];
    assert_eq!(header, &columns, "{out}");
    assert!(table[1].iter().all(|c| c.chars().all(|ch| ch == '-')));
    let rows = &table[2..];
    // Label prefix, N (None: not a lattice count), whole job.
    let problems = [
        ("2D Sedov 32^2 f32 t=0-", Some(1024), true),
        ("2D Sedov 32^2 f64 t=0-", Some(1024), true),
        ("2D KH 32 f32", None, false),
        ("2D uniform 64^2 f32", Some(4096), false),
        ("3D uniform 12^3 f32", Some(1728), false),
    ];
    let settings = [("scalar", "1"), ("simd", "1"), ("simd", "2")];
    assert_eq!(rows.len(), problems.len() * settings.len(), "{out}");
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {i}: {row:?}");
        let ((label, count, whole), (engine, threads)) = (problems[i / 3], settings[i % 3]);
        assert!(row[0].starts_with(label), "row {i}: {:?}", row[0]);
        assert_eq!(
            (row[col("engine")], row[col("threads")]),
            (engine, threads),
            "row {i}"
        );
        let n: usize = row[col("N")].parse().unwrap();
        assert!(n > 0, "row {i}");
        if let Some(count) = count {
            assert_eq!(n, count, "row {i}");
        }
        assert_eq!(row[col("N")], rows[i - i % 3][col("N")], "row {i}");
        for name in [
            "neighbours",
            "pair eff.",
            "grid ns",
            "density ns",
            "force ns",
            "step ns",
            "M updates/s",
            "steps",
            "wall s",
            "peak B/particle",
        ] {
            let v = number(row, i, name, col(name));
            assert!(v.is_finite() && v > 0.0, "row {i} {name} = {v}");
        }
        let h = number(row, i, "h iter./step", col("h iter./step"));
        assert!(h.is_finite() && h >= 0.0, "row {i} h iterations {h}");
        let eff = number(row, i, "pair eff.", col("pair eff."));
        assert!(eff < 1.0, "row {i}: efficiency {eff}");
        // Lanes in reach: "density / force" fractions on the lane engine,
        // "-" on the scalar path (which has no lanes). Every evaluated row
        // has a lane within reach, so at least 1 in LANES (16 at most).
        let lanes = row[col("lanes in reach")];
        if engine == "simd" {
            let f: Vec<f64> = lanes.split(" / ").map(|x| x.parse().unwrap()).collect();
            assert_eq!(f.len(), 2, "row {i}: {lanes}");
            assert!(
                f.iter().all(|&x| (1.0 / 16.0..=1.0).contains(&x)),
                "row {i}: lanes in reach {lanes}"
            );
        } else {
            assert_eq!(lanes, "-", "row {i}");
        }
        check_ratio(row, i, "vs scalar", col("vs scalar"), engine == "simd");
        check_ratio(row, i, "vs 1 thread", col("vs 1 thread"), threads == "2");
        let steps: usize = row[col("steps")].parse().unwrap();
        if whole {
            // The throughput of the run summary: particle-updates / wall.
            // The Sedov job runs on time bins (the command line's default
            // for sedov), so a step updates N particles at most, and the
            // cheapest bins at least one in 2^10 of them here.
            let rate = number(row, i, "M updates/s", col("M updates/s"));
            let wall = number(row, i, "wall s", col("wall s"));
            let whole_box = n as f64 * steps as f64 / wall / 1e6;
            assert!(
                rate <= whole_box * 1.02 && rate >= whole_box / 1024.0,
                "row {i}: {rate} M updates/s, N * steps / wall = {whole_box}"
            );
            // SIMD rows: the whole job to t = 0.1; scalar: its first quarter.
            let whole_job: usize = rows[i - i % 3 + 1][col("steps")].parse().unwrap();
            let t: f64 = row[0][label.len()..].parse().unwrap();
            if engine == "simd" {
                assert_eq!((steps, t), (whole_job, 0.1), "row {i}");
            } else {
                assert_eq!(steps, whole_job.div_ceil(4), "row {i}");
                assert!(t > 0.0 && t < 0.1, "row {i}: t = {t}");
            }
        } else {
            assert_eq!(steps, 2, "row {i}");
        }
    }
    // The Sedov rows run `simd-sph run sedov --n 32`: the same steps.
    let d = dir("bench-sedov");
    let run = ok(&["run", "sedov", "--n", "32", "--quiet", "--out", s(&d)]);
    let steps = run
        .lines()
        .find_map(|l| l.trim().strip_prefix("steps"))
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or_else(|| panic!("no steps in {run}"));
    assert_eq!(rows[1][col("steps")], steps, "{out}\n{run}");
    // ... and the same particle-updates, whose rate the bench reports.
    let updates: usize = run
        .lines()
        .find_map(|l| l.trim().strip_prefix("particle-updates"))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no particle-updates in {run}"));
    let n: usize = rows[1][col("N")].parse().unwrap();
    assert!(updates <= n * steps.parse::<usize>().unwrap(), "{run}");
    let rate: f64 = rows[1][col("M updates/s")].parse().unwrap();
    let wall: f64 = rows[1][col("wall s")].parse().unwrap();
    let counted = rate * 1e6 * wall;
    assert!(
        (counted / updates as f64 - 1.0).abs() < 0.05,
        "bench counts {counted} particle-updates, the run {updates}\n{out}\n{run}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn quick_overhead_prints_one_table() {
    let out = ok(&["bench", "--overhead", "--quick", "--steps", "3"]);
    let table = table(&out);
    let header = &table[0];
    let columns = [
        "problem",
        "N",
        "threads",
        "h iter./step",
        "steps",
        "grid us",
        "density us",
        "force us",
        "step us",
        "ns/particle-step",
        "vs 1 thread",
    ];
    assert_eq!(header, &columns, "{out}");
    assert!(table[1].iter().all(|c| c.chars().all(|ch| ch == '-')));
    let rows = &table[2..];
    // Sod tubes: n_left + n_left / 8 particles, close to 256 and 4096.
    let problems = [
        ("1D Sod n=228 f32", 257),
        ("1D Sod n=3641 f32", 4096),
        ("2D uniform 64^2 f32", 4096),
    ];
    assert_eq!(rows.len(), problems.len() * 2, "{out}");
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {i}: {row:?}");
        let (label, n) = problems[i / 2];
        let threads = if i % 2 == 0 { "1" } else { "2" };
        assert_eq!(
            (row[0], row[col("N")], row[col("threads")]),
            (label, n.to_string().as_str(), threads),
            "row {i}"
        );
        assert_eq!(row[col("steps")], "3", "row {i}");
        for name in [
            "grid us",
            "density us",
            "force us",
            "step us",
            "ns/particle-step",
        ] {
            let v = number(row, i, name, col(name));
            assert!(v.is_finite() && v > 0.0, "row {i} {name} = {v}");
        }
        let h = number(row, i, "h iter./step", col("h iter./step"));
        assert!(h.is_finite() && h >= 0.0, "row {i} h iterations {h}");
        check_ratio(row, i, "vs 1 thread", col("vs 1 thread"), threads == "2");
    }
}

#[test]
fn bench_refuses_zero_steps() {
    let err = fails(&["bench", "--quick", "--steps", "0"]);
    assert!(err.contains("--steps"), "{err}");
}
