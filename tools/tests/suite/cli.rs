//! The `simd-sph` command line end to end: runs, restarts and bad input.

use crate::common::{dir, fails, ok, read, simd_sph};

/// A run interrupted after a checkpoint and resumed ends bitwise identical
/// (final.csv holds every value in round-trip precision) to an
/// uninterrupted one, diagnostics included.
#[test]
fn resume_is_bitwise_identical() {
    for precision in ["f64", "f32"] {
        let a = dir(&format!("straight-{precision}"));
        let b = dir(&format!("restarted-{precision}"));
        let common = [
            "run",
            "sedov",
            "--n",
            "32",
            "--t-end",
            "0.01",
            "--quiet",
            "--precision",
            precision,
        ];
        let mut straight = common.to_vec();
        straight.extend(["--out", a.to_str().unwrap()]);
        ok(&straight);
        let mut first = common.to_vec();
        first.extend([
            "--out",
            b.to_str().unwrap(),
            "--checkpoint-every",
            "7",
            "--max-steps",
            "30",
        ]);
        ok(&first);
        // The interrupted run went on past its last checkpoint (step 28).
        ok(&["resume", b.to_str().unwrap(), "--max-steps", "1000000"]);
        assert_eq!(
            read(&a.join("final.csv")),
            read(&b.join("final.csv")),
            "{precision}: final states differ"
        );
        assert_eq!(
            read(&a.join("diagnostics.csv")),
            read(&b.join("diagnostics.csv")),
            "{precision}: diagnostics differ"
        );
    }
}

/// A small Sedov run in `d` with a checkpoint every 2 steps, plus `extra`.
fn sedov_with_checkpoints(d: &std::path::Path, extra: &[&str]) {
    let out = d.to_str().unwrap();
    let mut args = vec![
        "run",
        "sedov",
        "--n",
        "16",
        "--t-end",
        "0.002",
        "--quiet",
        "--checkpoint-every",
        "2",
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", out]);
    ok(&args);
}

/// A corrupted or truncated checkpoint is refused with its name, and the
/// previous state on disk is untouched.
#[test]
fn damaged_checkpoint_is_refused() {
    let d = dir("damaged");
    sedov_with_checkpoints(&d, &[]);
    let ck = d.join("checkpoint.bin");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() / 2]).unwrap();
    let err = fails(&["resume", d.to_str().unwrap()]);
    assert!(
        err.contains("checkpoint.bin") && err.contains("truncated or corrupted"),
        "{err}"
    );
    let mut flipped = bytes.clone();
    flipped[100] ^= 1;
    std::fs::write(&ck, &flipped).unwrap();
    let err = fails(&["resume", d.to_str().unwrap()]);
    assert!(err.contains("checksum"), "{err}");
}

/// A run prints its summary and writes the promised files.
#[test]
fn run_writes_outputs_and_summary() {
    let d = dir("outputs");
    let s = ok(&[
        "run",
        "sod",
        "--n",
        "100",
        "--t-end",
        "0.05",
        "--quiet",
        "--snap-every",
        "10",
        "--out",
        d.to_str().unwrap(),
    ]);
    for key in [
        "particles",
        "steps",
        "wall time",
        "particle-updates/s",
        "mass error",
        "momentum error",
        "energy error",
    ] {
        assert!(s.contains(key), "summary lacks {key}:\n{s}");
    }
    // A `# simd-sph` comment line with time, gamma and box, then the header.
    let fin = read(&d.join("final.csv"));
    let mut lines = fin.lines();
    let meta = lines.next().unwrap();
    assert!(meta.starts_with("# simd-sph dim=1 time=0.05 "), "{meta}");
    assert_eq!(lines.next().unwrap(), "id,x,vx,m,h,rho,u,p");
    let diag = read(&d.join("diagnostics.csv"));
    assert_eq!(
        diag.lines().next().unwrap(),
        "t,dt,mass,px,ekin,eth,etot,active,updates,bins"
    );
    assert!(d.join("snap_000010.csv").exists());
}

/// A user's own particles run from a CSV, h estimated when absent.
#[test]
fn runs_from_user_csv() {
    let d = dir("ic");
    std::fs::create_dir_all(&d).unwrap();
    let mut csv = String::from("id,x,y,vx,vy,m,u\n");
    let n = 20;
    for j in 0..n {
        for i in 0..n {
            let id = j * n + i;
            csv.push_str(&format!(
                "{id},{},{},0,0,{},1\n",
                (i as f64 + 0.5) / n as f64,
                (j as f64 + 0.5) / n as f64,
                1.0 / (n * n) as f64
            ));
        }
    }
    let ic = d.join("ic.csv");
    std::fs::write(&ic, csv).unwrap();
    let s = ok(&[
        "run",
        "--ic",
        ic.to_str().unwrap(),
        "--box",
        "1",
        "--t-end",
        "0.01",
        "--quiet",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(s.contains("particles          400"), "{s}");
}

/// Bad input: one clear message, non-zero exit, no panic.
#[test]
fn bad_input_gives_one_clear_message() {
    let d = dir("bad");
    std::fs::create_dir_all(&d).unwrap();
    let out = d.to_str().unwrap();
    let e = fails(&["run", "kh", "--dim", "3", "--out", out]);
    assert!(e.contains("two-dimensional"), "{e}");
    let e = fails(&["run", "sod", "--left", "1,0", "--out", out]);
    assert!(e.contains("--left takes rho,v,P"), "{e}");
    let e = fails(&["run", "sod", "--left", "-1,0,1", "--out", out]);
    assert!(e.contains("left"), "{e}");
    let e = fails(&["run", "sedov", "--gamma", "0.9", "--out", out]);
    assert!(e.contains("gamma"), "{e}");
    let e = fails(&["run", "sedov", "--cfl", "3", "--out", out]);
    assert!(e.contains("cfl"), "{e}");
    let e = fails(&["run", "sedov", "--max-step-ratio", "1", "--out", out]);
    assert!(
        e.contains("'1' for '--max-step-ratio") && e.contains(">= 2"),
        "{e}"
    );
    let e = fails(&["run", "sedov", "--max-step-ratio", "x", "--out", out]);
    assert!(e.contains("'x' for '--max-step-ratio"), "{e}");
    let e = fails(&["run", "sedov", "--timestep", "foo", "--out", out]);
    assert!(
        e.contains("'foo' for '--timestep") && e.contains("global, bins"),
        "{e}"
    );
    let e = fails(&[
        "run",
        "sedov",
        "--timestep",
        "bins",
        "--dt",
        "0.001",
        "--out",
        out,
    ]);
    assert!(e.contains("time bins"), "{e}");
    // A particle with negative mass, and one at x = NaN.
    let ic = d.join("bad.csv");
    std::fs::write(&ic, "id,x,vx,m,u\n0,0.1,0,1,1\n7,0.5,0,-2,1\n").unwrap();
    let e = fails(&[
        "run",
        "--ic",
        ic.to_str().unwrap(),
        "--dim",
        "1",
        "--out",
        out,
    ]);
    assert!(e.contains("bad.csv:3") && e.contains("-2"), "{e}");
    // A position off the periodic box is wrapped into it (as SWIFT
    // does); a non-finite one is refused.
    std::fs::write(&ic, "id,x,vx,m,u\n0,0.1,0,1,1\n3,NaN,0,1,1\n").unwrap();
    let e = fails(&[
        "run",
        "--ic",
        ic.to_str().unwrap(),
        "--dim",
        "1",
        "--box",
        "1",
        "--out",
        out,
    ]);
    assert!(
        e.contains("bad.csv:3: column 'x': 'NaN' is not finite"),
        "{e}"
    );
    let e = fails(&["run", "--ic", "/nonexistent/ic.csv", "--out", out]);
    assert!(e.contains("/nonexistent/ic.csv"), "{e}");
}

/// FNV-1a 64, the checkpoint's checksum, to re-seal an edited file.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// `body` with its checksum appended.
fn sealed(mut body: Vec<u8>) -> Vec<u8> {
    let sum = fnv1a(&body);
    body.extend_from_slice(&sum.to_le_bytes());
    body
}

/// A checkpoint records the build (precision, lanes, fma, avx512f,
/// version); `resume` on another build refuses, naming both, unless
/// --allow-other-build; a checkpoint without the record (format 1) loads
/// with a warning.
#[test]
fn resume_checks_the_build() {
    let d = dir("build");
    sedov_with_checkpoints(&d, &["--max-steps", "4"]);
    let ck = d.join("checkpoint.bin");
    let bytes = std::fs::read(&ck).unwrap();
    let body = bytes[..bytes.len() - 8].to_vec();
    // The record is the text block after magic, version, precision, dim.
    let len = u64::from_le_bytes(body[24..32].try_into().unwrap()) as usize;
    let record = String::from_utf8(body[32..32 + len].to_vec()).unwrap();
    let lanes = record
        .split_whitespace()
        .find_map(|kv| kv.strip_prefix("lanes="))
        .unwrap_or_else(|| panic!("no lanes in {record:?}"))
        .to_string();
    // Another lane width of the same number of digits.
    let mut other = lanes.clone().into_bytes();
    let last = other.last_mut().unwrap();
    *last = if *last == b'9' { b'8' } else { *last + 1 };
    let other = String::from_utf8(other).unwrap();
    let edited = record.replace(&format!("lanes={lanes}"), &format!("lanes={other}"));
    let mut b = body.clone();
    b.splice(32..32 + len, edited.bytes());
    std::fs::write(&ck, sealed(b)).unwrap();
    let e = fails(&["resume", d.to_str().unwrap()]);
    assert!(
        e.contains(&format!("lanes={lanes}"))
            && e.contains(&format!("lanes={other}"))
            && e.contains("bitwise identical")
            && e.contains("--allow-other-build"),
        "{e}"
    );
    let out = simd_sph(&["resume", d.to_str().unwrap(), "--allow-other-build"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains(&format!("lanes={other}")),
        "{stderr}"
    );

    // Format 3 added the kernel tag (u32) after the thread count (u64 at
    // byte 136 of a 2D file without the build record).
    let kernel_at = 136 + 8 + (8 + len);
    assert_eq!(body[kernel_at..kernel_at + 4], 0u32.to_le_bytes(), "cubic");
    // An unknown tag is an error naming it.
    let mut b = body.clone();
    b[kernel_at..kernel_at + 4].copy_from_slice(&9u32.to_le_bytes());
    std::fs::write(&ck, sealed(b)).unwrap();
    let e = fails(&["resume", d.to_str().unwrap()]);
    assert!(e.contains("unknown kernel tag 9"), "{e}");
    let n = u64::from_le_bytes(body[32 + len..40 + len].try_into().unwrap()) as usize;
    // Format 4: no time stepping after the hydrodynamics options (tag,
    // ratio flag and value, particle-updates, block flag, start, length,
    // tick: 52 bytes, 36 after the kernel tag), no step_begin and step_end
    // at the end (a length word and n u64 each) and no omega and strength
    // before them (a length word and n f32 each); loads with a global step.
    let options_end = kernel_at + 4 + 36;
    let mut v4 = body.clone();
    v4.truncate(v4.len() - 2 * (8 + 8 * n));
    // As the builds between the time bins' first commit and format 5
    // wrote it: omega and strength still there.
    let mut v4_bins_era = v4.clone();
    v4.truncate(v4.len() - 2 * (8 + 4 * n));
    for v in [&mut v4, &mut v4_bins_era] {
        v.drain(options_end..options_end + 52);
        v[12..16].copy_from_slice(&4u32.to_le_bytes());
    }
    for (what, v) in [("format 4", &v4), ("format 4 with omega", &v4_bins_era)] {
        std::fs::write(&ck, sealed(v.clone())).unwrap();
        let out = simd_sph(&["resume", d.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            stdout.contains("time steps         global"),
            "{what}: {stdout}"
        );
    }
    // Format 3: no hydrodynamics options after the kernel tag (viscosity
    // form, Balsara, alpha_min flag and value, alpha source, grad-h,
    // conduction: 36 bytes) and no alpha and div_v fields at the end (a
    // length word and n f32 values each); loads with the seed's scheme.
    let mut v3 = v4;
    v3.truncate(v3.len() - 2 * (8 + 4 * n));
    v3.drain(kernel_at + 4..kernel_at + 4 + 36);
    v3[12..16].copy_from_slice(&3u32.to_le_bytes());
    std::fs::write(&ck, sealed(v3.clone())).unwrap();
    let out = simd_sph(&["resume", d.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("scheme             kernel cubic, viscosity M92 alpha 0.7 beta 1.4\n"),
        "format 3 runs the seed's equations (alpha and beta are stored): {stdout}"
    );
    // Format 2: no kernel tag either; loads with the cubic spline.
    let mut v2 = v3;
    v2.drain(kernel_at..kernel_at + 4);
    v2[12..16].copy_from_slice(&2u32.to_le_bytes());
    std::fs::write(&ck, sealed(v2.clone())).unwrap();
    let out = simd_sph(&["resume", d.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // Format 1: no record either; loads, with a warning.
    let mut v1 = v2;
    v1.drain(24..32 + len);
    v1[12..16].copy_from_slice(&1u32.to_le_bytes());
    std::fs::write(&ck, sealed(v1)).unwrap();
    let out = simd_sph(&["resume", d.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("unknown build"), "{stderr}");
}

/// `--kernel` names the kernel; the Wendland kernels are refused, naming
/// the kernel, until the pair loops use them, and an unknown name lists
/// the choices.
#[test]
fn kernel_option() {
    let d = dir("kernel");
    let out = d.to_str().unwrap();
    let run = |kernel| {
        [
            "run",
            "sedov",
            "--n",
            "8",
            "--max-steps",
            "1",
            "--quiet",
            "--kernel",
            kernel,
            "--out",
            out,
        ]
    };
    // Each kernel runs, with its own neighbour target (2D: 18, 26, 41).
    for (k, target) in [("cubic", 18), ("wendland-c2", 26), ("wendland-c4", 41)] {
        let mut args = run(k).to_vec();
        args.retain(|a| *a != "--quiet");
        let stdout = ok(&args);
        assert!(
            stdout.contains(&format!("kernel {k}"))
                && stdout.contains(&format!("(target {target})")),
            "{stdout}"
        );
    }
    let e = fails(&run("quintic"));
    assert!(e.contains("quintic") && e.contains("wendland-c4"), "{e}");
}

/// The number after `key` at the start of a summary line.
fn summary_number(summary: &str, key: &str) -> u64 {
    let line = summary
        .lines()
        .find(|l| l.trim_start().starts_with(key))
        .unwrap_or_else(|| panic!("no {key} line:\n{summary}"));
    line.trim_start()[key.len()..]
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number in {line:?}"))
}

/// diagnostics.csv: the column names and the rows as numbers.
fn diagnostics(d: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = read(&d.join("diagnostics.csv"));
    let mut lines = text.lines();
    let names = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

/// `--timestep bins`: the summary says so and counts the particle-updates
/// (fewer than N per step), diagnostics.csv has the active particles, the
/// cumulative updates and the bins of every step.
#[test]
fn bins_run_counts_updates() {
    let n = 32 * 32;
    let d = dir("bins");
    let out = d.to_str().unwrap();
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "run",
            "sedov",
            "--n",
            "32",
            "--t-end",
            "0.01",
            "--quiet",
            "--timestep",
            "bins",
        ];
        a.extend_from_slice(extra);
        a.extend(["--out", out]);
        a
    };
    let s = ok(&args(&[]));
    assert!(
        s.contains("time steps         bins (limiter ratio 4)"),
        "{s}"
    );
    let steps = summary_number(&s, "steps");
    let updates = summary_number(&s, "particle-updates");
    assert!(steps > 0 && updates < n * steps, "{s}");
    assert!(
        s.contains("full-box equivalents") && s.contains("active per step") && s.contains("bins)"),
        "{s}"
    );
    let (names, rows) = diagnostics(&d);
    let col = |name: &str| names.iter().position(|c| c == name).unwrap();
    assert_eq!(
        names[names.len() - 3..],
        ["active", "updates", "bins"],
        "{names:?}"
    );
    let (active, cumulative, bins) = (col("active"), col("updates"), col("bins"));
    assert_eq!(rows.len() as u64, steps + 1);
    assert_eq!(rows[0][active], 0.0);
    let mut sum = 0.0;
    for r in &rows[1..] {
        assert!(r[active] >= 1.0 && r[active] <= n as f64, "{r:?}");
        assert!(r[bins] >= 1.0, "{r:?}");
        sum += r[active];
        assert_eq!(r[cumulative], sum, "{r:?}");
    }
    assert_eq!(sum, updates as f64);
    assert!(rows.iter().any(|r| r[active] < n as f64 && r[bins] > 1.0));
    // The last step ends the block: everybody synchronised.
    assert_eq!(rows.last().unwrap()[active], n as f64);

    let s = ok(&args(&["--max-step-ratio", "off"]));
    assert!(s.contains("time steps         bins (limiter off)"), "{s}");
    let s = ok(&args(&["--max-step-ratio", "8"]));
    assert!(s.contains("bins (limiter ratio 8)"), "{s}");
    let s = ok(&args(&["--max-step-ratio", "6.5"]));
    assert!(s.contains("bins (limiter ratio 6.5, acting as 4)"), "{s}");
    // The global step: N updates per step.
    let s = ok(&[
        "run",
        "sedov",
        "--n",
        "32",
        "--t-end",
        "0.002",
        "--quiet",
        "--timestep",
        "global",
        "--out",
        out,
    ]);
    assert!(s.contains("time steps         global"), "{s}");
    assert_eq!(
        summary_number(&s, "particle-updates"),
        n * summary_number(&s, "steps"),
        "{s}"
    );
}

/// With bins, a run resumed from a checkpoint written inside a block of
/// time bins (between two sub-steps, particles unsynchronised) ends
/// bitwise identical to an uninterrupted one, diagnostics included; a new
/// end time inside the open block is met with every particle synchronised.
#[test]
fn bins_resume_mid_block_is_bitwise_identical() {
    let n = 32.0 * 32.0;
    for precision in ["f64", "f32"] {
        let a = dir(&format!("bins-straight-{precision}"));
        let b = dir(&format!("bins-restarted-{precision}"));
        let common = [
            "run",
            "sedov",
            "--n",
            "32",
            "--t-end",
            "0.01",
            "--quiet",
            "--timestep",
            "bins",
            "--precision",
            precision,
        ];
        let mut straight = common.to_vec();
        straight.extend(["--out", a.to_str().unwrap()]);
        ok(&straight);
        let mut first = common.to_vec();
        first.extend([
            "--out",
            b.to_str().unwrap(),
            "--checkpoint-every",
            "7",
            "--max-steps",
            "30",
        ]);
        ok(&first);
        // The last checkpoint (step 28) is inside a block: its step
        // updated only some particles.
        let (names, rows) = diagnostics(&b);
        let active = names.iter().position(|c| c == "active").unwrap();
        assert!(rows[28][active] < n, "{precision}: step 28 at a sync point");
        // An earlier end inside the open block: the steps are cut there
        // (in a copy of the run, which goes on below).
        let c = dir(&format!("bins-earlier-{precision}"));
        std::fs::create_dir_all(&c).unwrap();
        for f in std::fs::read_dir(&b).unwrap() {
            let f = f.unwrap().path();
            if f.is_file() {
                std::fs::copy(&f, c.join(f.file_name().unwrap())).unwrap();
            }
        }
        ok(&[
            "resume",
            c.to_str().unwrap(),
            "--t-end",
            "0.008",
            "--max-steps",
            "1000000",
        ]);
        let (names, rows) = diagnostics(&c);
        let t = names.iter().position(|c| c == "t").unwrap();
        let last = rows.last().unwrap();
        assert_eq!(last[t], 0.008, "{precision}: the earlier end was not met");
        assert_eq!(last[active], n, "{precision}: not synchronised at the end");
        ok(&["resume", b.to_str().unwrap(), "--max-steps", "1000000"]);
        assert_eq!(
            read(&a.join("final.csv")),
            read(&b.join("final.csv")),
            "{precision}: final states differ"
        );
        assert_eq!(
            read(&a.join("diagnostics.csv")),
            read(&b.join("diagnostics.csv")),
            "{precision}: diagnostics differ"
        );
    }
}

/// `--step-times`: DIR/step_times.csv has a row per step, numbered from 1,
/// with the step's updated particles as diagnostics.csv counts them and
/// its wall seconds at least the sum of its phases; a resumed run keeps the
/// rows up to its checkpoint and goes on from there, each step once.
#[test]
fn step_times_has_a_row_per_step_and_resumes() {
    let d = dir("step-times");
    ok(&[
        "run",
        "sedov",
        "--n",
        "32",
        "--t-end",
        "0.01",
        "--quiet",
        "--step-times",
        "--checkpoint-every",
        "5",
        "--max-steps",
        "12",
        "--out",
        d.to_str().unwrap(),
    ]);
    // Interrupted at step 12, the checkpoint at 10: rows 11 and 12 are
    // replaced by the resumed run's.
    ok(&["resume", d.to_str().unwrap(), "--max-steps", "1000000"]);
    let text = read(&d.join("step_times.csv"));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t,active,wall_s,neighbours_s,density_s,force_s,other_s"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let (names, diag) = diagnostics(&d);
    let active = names.iter().position(|c| c == "active").unwrap();
    // diagnostics.csv starts with the initial state (no step).
    assert_eq!(rows.len(), diag.len() - 1, "a row per step");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (k + 1) as f64, "step numbers: {text}");
        assert_eq!(
            r[2],
            diag[k + 1][active],
            "step {}: updated particles",
            k + 1
        );
        let phases: f64 = r[4..8].iter().sum();
        assert!(
            r[4..8].iter().all(|&s| s >= 0.0) && r[3] + 1e-8 >= phases,
            "step {}: wall {} against its phases {phases}",
            k + 1,
            r[3]
        );
    }
}
