//! Runs on many processes (cargo feature `mpi`): `mpirun -n R simd-sph
//! run ...` gives, for R = 1 to 4, the files of one process, byte for
//! byte; a checkpoint written on some ranks resumes on any number; bad
//! input stops every rank with one clear message. Every command has a
//! time limit, so a rank waiting forever fails the test instead of hanging.
//!
//! Needs Open MPI's `mpirun` (.ci/install-mpi.sh). Without it the tests
//! say so and pass, unless SIMD_SPH_REQUIRE_MPI=1 (CI), where they fail.

mod common;

use common::{dir, read, s};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The longest any one command may take.
const LIMIT: Duration = Duration::from_secs(120);

/// The rank counts compared with one process.
const RANKS: [usize; 4] = [1, 2, 3, 4];

const BIN: &str = env!("CARGO_BIN_EXE_simd-sph");

/// Whether `mpirun` is here; if not, a skip (with the reason printed) or,
/// with SIMD_SPH_REQUIRE_MPI=1, a failure.
fn have_mpirun() -> bool {
    let found = Command::new("mpirun")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        if std::env::var("SIMD_SPH_REQUIRE_MPI").is_ok_and(|v| v == "1") {
            panic!("SIMD_SPH_REQUIRE_MPI=1 but `mpirun` is not on PATH (.ci/install-mpi.sh)");
        }
        eprintln!("skipped: `mpirun` is not on PATH (install MPI with .ci/install-mpi.sh)");
    }
    found
}

/// Runs `cmd` to its end, or kills it after [`LIMIT`] and fails.
fn finish(mut cmd: Command, what: &str) -> Output {
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let pid = child.id();
    let start = Instant::now();
    // The output is read on another thread so that a full pipe cannot stall
    // the command; this one watches the clock.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    loop {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(out) => return out.unwrap_or_else(|e| panic!("{what}: {e}")),
            Err(_) if start.elapsed() > LIMIT => {
                // SIGTERM first: mpirun passes it on to its ranks.
                let _ = Command::new("kill")
                    .args(["-TERM", &pid.to_string()])
                    .status();
                std::thread::sleep(Duration::from_secs(3));
                let _ = Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status();
                panic!("{what}: still running after {} s: killed", LIMIT.as_secs());
            }
            Err(_) => {}
        }
    }
}

/// `simd-sph args` as one process, no mpirun.
fn single(args: &[&str]) -> Output {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    finish(cmd, &format!("simd-sph {args:?}"))
}

/// `mpirun -n ranks simd-sph args` (as root too, more ranks than cores).
fn mpirun(ranks: usize, args: &[&str]) -> Output {
    let mut cmd = mpirun_command(ranks);
    cmd.arg(BIN).args(args);
    finish(cmd, &format!("mpirun -n {ranks} simd-sph {args:?}"))
}

fn mpirun_command(ranks: usize) -> Command {
    let mut cmd = Command::new("mpirun");
    cmd.args(["-n", &ranks.to_string(), "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    cmd
}

/// Asserts that the command succeeded.
fn succeeded(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Asserts that `b` holds the same final.csv and diagnostics.csv as `a`.
fn same_files(a: &Path, b: &Path, what: &str) {
    for f in ["final.csv", "diagnostics.csv"] {
        let (x, y) = (read(&a.join(f)), read(&b.join(f)));
        assert!(x == y, "{what}: {f} differs from one process's");
    }
}

/// Asserts that directory `b` holds exactly the files of `a`, byte for byte.
fn same_dirs(a: &Path, b: &Path, what: &str) {
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap_or_else(|e| panic!("{}: {e}", d.display()))
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b), "{what}: other files than one process's");
    for f in names(a) {
        let (x, y) = (std::fs::read(a.join(&f)), std::fs::read(b.join(&f)));
        assert!(
            x.unwrap() == y.unwrap(),
            "{what}: {f} differs from one process's"
        );
    }
}

/// Runs `args` (without --out) as one process and on each of [`RANKS`],
/// and compares the files: final.csv and diagnostics.csv first, then
/// every file of the output directory.
fn same_on_every_rank_count(name: &str, args: &[&str]) {
    if !have_mpirun() {
        return;
    }
    let one = dir(&format!("{name}-single"));
    let mut a = args.to_vec();
    a.extend(["--out", s(&one)]);
    succeeded(&single(&a), &format!("simd-sph {a:?}"));
    for r in RANKS {
        let d = dir(&format!("{name}-{r}"));
        let mut a = args.to_vec();
        a.extend(["--out", s(&d)]);
        let what = format!("mpirun -n {r} simd-sph {a:?}");
        let out = mpirun(r, &a);
        succeeded(&out, &what);
        // Only rank 0 prints the summary.
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            stdout.matches("simd-sph run").count(),
            1,
            "{what}: one summary expected:\n{stdout}"
        );
        same_files(&one, &d, &what);
        same_dirs(&one, &d, &what);
    }
}

/// The options every run here shares: one thread per rank, no progress
/// bar. The time stepping is each problem's default (time bins for the
/// blasts, a global step for KH) unless a test names it.
const COMMON: [&str; 3] = ["--threads", "1", "--quiet"];

fn with_common<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut a = args.to_vec();
    a.extend(COMMON);
    a
}

/// The transport alone: every rank gathers and exchanges known bytes.
#[test]
fn transport_delivers_every_byte() {
    if !have_mpirun() {
        return;
    }
    for r in RANKS {
        let out = mpirun(r, &["comm-check"]);
        succeeded(&out, &format!("mpirun -n {r} simd-sph comm-check"));
        assert!(String::from_utf8_lossy(&out.stdout).contains("deliver every byte"));
    }
}

/// The README's main job at 48^2 instead of 128^2: the 2D Sedov blast
/// with its default time bins (limiter, wake-ups, partial passes) to
/// t = 0.02.
#[test]
fn sedov_2d_is_identical_on_1_to_4_ranks() {
    let args = with_common(&["run", "sedov", "--n", "48", "--t-end", "0.02"]);
    same_on_every_rank_count("sedov2d", &args);
}

/// The same blast with one global step.
#[test]
fn sedov_2d_global_step_is_identical_on_1_to_4_ranks() {
    let args = with_common(&[
        "run",
        "sedov",
        "--n",
        "32",
        "--t-end",
        "0.01",
        "--timestep",
        "global",
    ]);
    same_on_every_rank_count("sedov2d-global", &args);
}

/// 2D Kelvin-Helmholtz: the shear moves particles from rank to rank. With
/// snapshots in two formats, frames and a checkpoint, and the KH mode
/// log of every step.
#[test]
fn kh_is_identical_on_1_to_4_ranks() {
    let args = with_common(&[
        "run",
        "kh",
        "--n",
        "32",
        "--max-steps",
        "40",
        "--snap-every",
        "10",
        "--snap-format",
        "csv,vtk",
        "--render-every",
        "20",
        "--checkpoint-every",
        "20",
    ]);
    same_on_every_rank_count("kh", &args);
}

/// KH on time bins: particles change rank while their steps differ.
#[test]
fn kh_with_time_bins_is_identical_on_1_to_4_ranks() {
    let args = with_common(&[
        "run",
        "kh",
        "--n",
        "32",
        "--max-steps",
        "40",
        "--timestep",
        "bins",
    ]);
    same_on_every_rank_count("kh-bins", &args);
}

/// 3D Sedov blast, 2197 particles, a few steps.
#[test]
fn sedov_3d_is_identical_on_1_to_4_ranks() {
    let args = with_common(&[
        "run",
        "sedov",
        "--dim",
        "3",
        "--n",
        "13",
        "--max-steps",
        "8",
    ]);
    same_on_every_rank_count("sedov3d", &args);
}

/// A checkpoint written on 2 ranks is the one a single process writes,
/// and resumed on 3 ranks or on one process it ends as the run that was
/// never interrupted. Time bins: the checkpoints fall inside blocks.
#[test]
fn checkpoint_of_2_ranks_resumes_on_3_and_on_1() {
    if !have_mpirun() {
        return;
    }
    let base = with_common(&["run", "sedov", "--n", "32", "--t-end", "0.01"]);
    let straight = dir("ckpt-straight");
    let mut a = base.clone();
    a.extend(["--out", s(&straight)]);
    succeeded(&single(&a), "the uninterrupted run");
    // Checkpoints at steps 7, 14, 21, 28; stopped at 30.
    let interrupted = ["--checkpoint-every", "7", "--max-steps", "30"];
    let one = dir("ckpt-single");
    let mut a = base.clone();
    a.extend(interrupted);
    a.extend(["--out", s(&one)]);
    succeeded(&single(&a), "the interrupted run on one process");
    let two = dir("ckpt-2");
    let mut a = base.clone();
    a.extend(interrupted);
    a.extend(["--out", s(&two)]);
    succeeded(&mpirun(2, &a), "the interrupted run on 2 ranks");
    assert!(
        std::fs::read(one.join("checkpoint.bin")).unwrap()
            == std::fs::read(two.join("checkpoint.bin")).unwrap(),
        "the checkpoint of 2 ranks differs from one process's"
    );
    for (name, ranks) in [("on 3 ranks", Some(3)), ("on one process", None)] {
        let d = dir(&format!("ckpt-resumed-{}", ranks.unwrap_or(0)));
        copy_dir(&two, &d);
        let resume = ["resume", s(&d), "--max-steps", "1000000"];
        let out = match ranks {
            Some(r) => mpirun(r, &resume),
            None => single(&resume),
        };
        succeeded(&out, &format!("resume {name}"));
        same_files(&straight, &d, &format!("resumed {name}"));
    }
}

/// Copies the files of directory `from` into a new directory `to`.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// One particle of an --ic file with negative mass, on 3 ranks: every
/// rank exits non-zero, and the message (printed once) names the particle
/// and the field.
#[test]
fn bad_particle_stops_every_rank_with_its_message() {
    if !have_mpirun() {
        return;
    }
    let d = dir("mpi-bad");
    std::fs::create_dir_all(&d).unwrap();
    let ic = d.join("bad.csv");
    let mut csv = String::from("id,x,y,vx,vy,m,u\n");
    for i in 0..30 {
        let m = if i == 17 { "-2" } else { "1" };
        csv.push_str(&format!("{i},{},{},0,0,{m},1\n", 0.03 * i as f64, 0.5));
    }
    std::fs::write(&ic, csv).unwrap();
    let out_dir = d.join("out");
    let args = with_common(&["run", "--ic", s(&ic), "--out", s(&out_dir)]);
    let check = |stderr: &str, what: &str| {
        assert!(
            stderr.contains("particle id 17") && stderr.contains("m = -2"),
            "{what}: the message should name particle 17 and its mass:\n{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{what} panicked:\n{stderr}");
        assert_eq!(
            stderr.matches("error:").count(),
            1,
            "{what}: one message expected:\n{stderr}"
        );
    };
    let out = single(&args);
    assert!(!out.status.success(), "one process should fail");
    check(&String::from_utf8_lossy(&out.stderr), "one process");
    let out = mpirun(3, &args);
    assert!(!out.status.success(), "3 ranks should fail");
    check(&String::from_utf8_lossy(&out.stderr), "3 ranks");
    // Each rank's own exit status, through a shell around it that always
    // exits 0 (so that mpirun stops no rank early).
    let codes = d.join("codes.txt");
    let mut cmd = mpirun_command(3);
    cmd.args([
        "sh",
        "-c",
        "\"$0\" \"$@\"; echo \"$OMPI_COMM_WORLD_RANK $?\" >> \"$CODES\"",
        BIN,
    ])
    .args(&args)
    .env("CODES", &codes);
    let out = finish(cmd, "3 ranks, each in a shell");
    let text = read(&codes);
    let mut seen: Vec<&str> = text.lines().collect();
    seen.sort();
    assert_eq!(seen.len(), 3, "3 exit codes expected:\n{text}");
    for (r, line) in seen.iter().enumerate() {
        let (rank, code) = line.split_once(' ').unwrap();
        assert_eq!(rank, r.to_string(), "{text}");
        assert_ne!(code, "0", "rank {r} exited 0:\n{text}");
    }
    check(&String::from_utf8_lossy(&out.stderr), "3 ranks in shells");
}
