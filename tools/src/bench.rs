//! `simd-sph bench`: the benchmark of the performance issue, measured on
//! what users run: full `Simulation::step`s of moving flows, h iteration
//! included. Every problem is a `simd-sph run` problem, set up by the same
//! code from the same arguments (`run::prepare`: initial conditions, end
//! time, Config), so each row can be repeated with the `simd-sph run` line
//! printed above the table plus `--simd on|off --threads 1|2`.
//!
//! Problems: the README's job, the 2D Sedov blast 128^2 (`run sedov`) from
//! t = 0 to its end time 0.1, in the command line's default precision (f32)
//! and in f64; the 2D Kelvin-Helmholtz instability (`run kh`), 100 steps
//! from t = 0; the 2D f32 uniform box 1024^2 with 15 neighbours and the 3D
//! f32 box 64^3 (`run uniform`: jittered lattice, so the particles move and
//! h is solved for). `--quick`: the same at 32^2, 32, 64^2 and 12^3 and 3
//! steps; `--sweep`: the 2D f32 box at 2^14 .. 2^22 particles.
//!
//! Every problem runs in three configurations: the scalar reference (its
//! passes are sequential), the SIMD lane engine on 1 thread and on 2.
//!
//! Sedov is a whole job, timed as `simd-sph run` times it: each
//! configuration runs alone from start to finish, and its M updates/s is
//! the particle-updates (`Simulation::updates`: N per global step, the
//! active particles per step with time bins) / wall seconds of the
//! stepping loop, the run summary's "throughput" (the command line also
//! writes one diagnostics row per
//! step, which the bench leaves out). The scalar configuration runs only
//! the first quarter of the job's steps to keep the bench short (its row
//! says up to which t); the "vs scalar" of the SIMD rows compares the same
//! steps.
//!
//! The other problems run a fixed number of steps. All three simulations
//! are set up first, then stepped in turn, in blocks of up to 10 steps, so
//! that a change in the load of this shared machine hits them alike and
//! the speed-ups are ratios of the same run. Each block starts with one
//! unmeasured step: on this VM a 2-thread step that follows a pause or
//! another configuration's steps is slow (the idle second vCPU takes a
//! while to come back; stepping the three in turn one step at a time
//! measured a 2-thread speed-up of 1.1-1.2 at 256^2 where back-to-back
//! steps give 1.6). Each figure is the median over the measured steps
//! (Kelvin-Helmholtz 100, the boxes 10 to 100 after the warm-up, about 2 s
//! of the SIMD 1-thread configuration, or `--steps`); the phases come from
//! `StepStats` (`time_neighbours`, `time_density`, which includes the h
//! iteration, `time_force`, which includes the EOS).
//!
//! `--overhead`: the per-step cost of small problems, where the fixed cost
//! of a step (thread pool synchronisation, passes over few particles) is
//! not hidden by the pair work: the 1D Sod tube (`run sod --dim 1`) at
//! about 256, 4096 and 65536 particles and the 2D uniform box 64^2 (`run
//! uniform --n 64`), in the command line's default precision, SIMD on 1 and
//! 2 threads, stepped in turn as above, 20 to 2000 steps, about 1 s of 1
//! thread (the small tubes step on past `run`'s end time 0.2: the tube is
//! periodic); `--quick`: the first two tubes and the box, 20 steps.
//!
//! Memory: a counting global allocator in this binary tracks the bytes
//! allocated on the heap; "peak" is the largest amount live while a
//! configuration was set up (initial conditions included) and warmed up
//! (Sedov: set up and run), per particle. Allocated bytes bound the
//! resident ones from above (pages never touched are allocated but not
//! resident).

use std::alloc::{GlobalAlloc, Layout, System};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Parser};
use simd_sph::stats::PairStatistics;
use simd_sph::{Num, Real, Simulation};

use crate::run::{self, Precision, RunArgs};

/// Options of `simd-sph bench`.
#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Smoke test: small versions of the same problems (Sedov 32^2, KH 32,
    /// 2D box 64^2, 3D box 12^3) and 3 steps; with --overhead, fewer sizes.
    #[arg(long)]
    pub quick: bool,
    /// The 2D f32 box at 2^14, 2^16, 2^18, 2^20 and 2^22 particles instead
    /// of the standard problems (is the cost per particle-step flat?).
    #[arg(long, conflicts_with_all = ["quick", "overhead"])]
    pub sweep: bool,
    /// Per-step cost of small problems (1D Sod tubes, the 2D box 64^2) on
    /// 1 and 2 threads: the per-step synchronisation tax.
    #[arg(long)]
    pub overhead: bool,
    /// Measured steps per configuration of the fixed-step problems
    /// (default: KH 100, the boxes 10 to 100, about 2 s of the SIMD 1-thread
    /// configuration; 3 with --quick). Sedov always runs its whole job.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Steps before measuring, excluded (default 2; 1 with --quick).
    #[arg(long)]
    pub warmup: Option<usize>,
}

/// Heap bytes now allocated through the global allocator.
static LIVE: AtomicUsize = AtomicUsize::new(0);
/// Largest `LIVE` since the last `reset_peak`.
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, counting live and peak bytes (two relaxed atomic
/// operations per allocation; the step allocates little).
struct Counting;

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn grew(bytes: usize) {
    let now = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every method forwards to the system allocator with the caller's
// own arguments, so the GlobalAlloc contract is the system allocator's; the
// only addition is counting bytes in atomics, which allocates nothing.
// Implementing GlobalAlloc needs `unsafe`; this is the crate's only unsafe
// code, and it exists to measure peak memory per particle (simd-sph bench).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged; the caller upholds alloc's contract.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged; the caller upholds alloc_zeroed's contract.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from System through this allocator with this layout.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: ptr came from System through this allocator with this layout.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

/// Restarts the peak at the current live bytes; returns them.
fn reset_peak() -> usize {
    let now = LIVE.load(Ordering::Relaxed);
    PEAK.store(now, Ordering::Relaxed);
    now
}

/// One benchmark problem: the `simd-sph run` arguments that set it up.
struct Problem {
    /// The label without dimension and precision (the rows add them).
    name: String,
    /// What follows `simd-sph run` (the bench adds --simd and --threads).
    run: Vec<String>,
    /// How it is timed.
    job: Job,
}

/// The whole job to the end time, or a number of steps.
#[derive(Clone, Copy)]
enum Job {
    /// From t = 0 to the problem's end time, as `simd-sph run` runs it.
    Whole,
    /// Measured steps (None: about `Plan::seconds`).
    Steps(Option<usize>),
}

impl Problem {
    fn new(name: &str, run: &str, job: Job) -> Problem {
        Problem {
            name: name.to_string(),
            run: run.split_whitespace().map(str::to_string).collect(),
            job,
        }
    }

    /// The row label: dimension, name, precision.
    fn label<T: Real, const D: usize>(&self) -> String {
        format!("{D}D {} {}", self.name, T::NAME)
    }
}

/// A configuration: the scalar reference or the lane engine, and threads.
#[derive(Clone, Copy, PartialEq)]
struct Setting {
    simd: bool,
    threads: usize,
}

const SCALAR: Setting = Setting {
    simd: false,
    threads: 1,
};
const SIMD_1: Setting = Setting {
    simd: true,
    threads: 1,
};
const SIMD_2: Setting = Setting {
    simd: true,
    threads: 2,
};

/// The configurations of the main table, in row order.
const SETTINGS: [Setting; 3] = [SCALAR, SIMD_1, SIMD_2];

/// Measured steps per configuration in one turn (main table).
const BLOCK: usize = 10;
/// The same for `--overhead`, whose steps are short: longer turns, so the
/// one unmeasured step per turn is enough to wake the second thread.
const OVERHEAD_BLOCK: usize = 50;

/// How fixed-step problems are measured.
#[derive(Clone, Copy)]
struct Plan {
    /// Measured steps per configuration; None: about `seconds` of the SIMD
    /// 1-thread configuration (from its last warm-up step), within `range`.
    steps: Option<usize>,
    warmup: usize,
    block: usize,
    seconds: f64,
    range: (usize, usize),
}

/// One step's record: grid, density, force and wall seconds, h
/// iterations, mean neighbours, particles updated; the density passes'
/// lanes within reach and evaluated, the force pass's.
type Sample = [f64; 11];

fn sample<T: Real, const D: usize>(sim: &Simulation<T, D>, wall: f64) -> Sample {
    let st = &sim.stats;
    [
        st.time_neighbours,
        st.time_density,
        st.time_force,
        wall,
        st.h_iterations as f64,
        st.mean_neighbours,
        st.active as f64,
        st.lanes_density.within as f64,
        st.lanes_density.evaluated as f64,
        st.lanes_force.within as f64,
        st.lanes_force.evaluated as f64,
    ]
}

/// One configuration's figures: medians of seconds per step (phases and
/// the whole step), mean h iterations, and totals.
#[derive(Clone, Copy, Default)]
struct Figures {
    grid: f64,
    density: f64,
    force: f64,
    step: f64,
    h_iterations: f64,
    neighbours: f64,
    /// Mean particles updated per step (N with a global step).
    active: f64,
    steps: usize,
    /// Seconds: the whole job's stepping loop, or the measured steps.
    wall: f64,
    peak_bytes: usize,
    /// Fractions of the evaluated lanes within reach: density passes, force
    /// pass (None on the scalar path).
    lanes: Option<(f64, f64)>,
}

impl Figures {
    fn of(samples: &[Sample]) -> Figures {
        let med = |k: usize| median(samples.iter().map(|s| s[k]).collect());
        let sum = |k: usize| samples.iter().map(|s| s[k]).sum::<f64>();
        Figures {
            grid: med(0),
            density: med(1),
            force: med(2),
            step: med(3),
            h_iterations: sum(4) / samples.len().max(1) as f64,
            neighbours: med(5),
            active: sum(6) / samples.len().max(1) as f64,
            steps: samples.len(),
            wall: sum(3),
            peak_bytes: 0,
            lanes: (sum(8) + sum(10) > 0.0)
                .then(|| (sum(7) / sum(8).max(1.0), sum(9) / sum(10).max(1.0))),
        }
    }
}

/// One table row.
struct Row {
    label: String,
    setting: Setting,
    f: Figures,
    /// Particle-updates per second.
    rate: f64,
    /// Step-time ratios (how many times faster), where they apply.
    vs_scalar: Option<f64>,
    vs_one: Option<f64>,
}

/// One problem's results: N, pair counts (SIMD 1-thread simulation after
/// its last step) and the rows.
struct Measured {
    n: usize,
    pairs: PairStatistics,
    rows: Vec<Row>,
}

/// `simd-sph run` parsed alone, to build its `RunArgs` from a problem's
/// arguments exactly as the command line does.
#[derive(Parser)]
#[command(name = "simd-sph run")]
struct RunLine {
    #[command(flatten)]
    args: RunArgs,
}

/// The `simd-sph run` arguments of `problem` in configuration `s`.
fn run_args(problem: &Problem, s: Setting) -> anyhow::Result<RunArgs> {
    let threads = s.threads.to_string();
    let simd = if s.simd { "on" } else { "off" };
    let line = std::iter::once("run")
        .chain(problem.run.iter().map(String::as_str))
        .chain(["--simd", simd, "--threads", &threads, "--quiet"]);
    let line = RunLine::try_parse_from(line)
        .with_context(|| format!("simd-sph run {}", problem.run.join(" ")))?;
    Ok(line.args)
}

/// Precision and dimension of `problem`, as `simd-sph run` picks them.
fn kind(problem: &Problem) -> anyhow::Result<(Precision, usize)> {
    let args = run_args(problem, SIMD_1)?;
    Ok((
        args.precision,
        args.dim.unwrap_or_else(|| args.default_dim()),
    ))
}

/// The simulation `simd-sph run` starts from, and its end time.
fn start<T: Real, const D: usize>(args: &RunArgs) -> anyhow::Result<(Simulation<T, D>, f64)> {
    let (s, _, t_end, config) = run::prepare::<T, D>(args, None)?;
    Ok((Simulation::new(s.particles, s.domain, config)?, t_end))
}

/// `$f::<T, D>(args...)` for the precision and dimension of `$problem`.
macro_rules! typed {
    ($problem:expr, $f:ident($($arg:expr),*)) => {
        match kind($problem)? {
            (Precision::F32, 1) => $f::<f32, 1>($($arg),*),
            (Precision::F32, 2) => $f::<f32, 2>($($arg),*),
            (Precision::F32, 3) => $f::<f32, 3>($($arg),*),
            (Precision::F64, 1) => $f::<f64, 1>($($arg),*),
            (Precision::F64, 2) => $f::<f64, 2>($($arg),*),
            (Precision::F64, 3) => $f::<f64, 3>($($arg),*),
            (_, d) => Err(anyhow::anyhow!("--dim {d}: the dimension must be 1, 2 or 3")),
        }
    };
}

/// Runs `simd-sph bench`.
pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    let warmup = args.warmup.unwrap_or(if args.quick { 1 } else { 2 });
    anyhow::ensure!(args.steps != Some(0), "--steps must be at least 1");
    anyhow::ensure!(warmup > 0, "--warmup must be at least 1");
    if args.overhead {
        return overhead(args, warmup);
    }
    let steps = args.steps.or(args.quick.then_some(3));
    let plan = Plan {
        steps,
        warmup,
        block: BLOCK,
        seconds: 2.0,
        range: (10, 100),
    };
    let uniform2 = |side: usize| {
        Problem::new(
            &format!("uniform {side}^2"),
            &format!("uniform --dim 2 --n {side} --precision f32 --neighbours 15"),
            Job::Steps(None),
        )
    };
    let uniform3 = |side: usize| {
        Problem::new(
            &format!("uniform {side}^3"),
            &format!("uniform --dim 3 --n {side} --precision f32"),
            Job::Steps(None),
        )
    };
    // The README's job (the command line's defaults) in its default
    // precision (f32) and in f64, then KH and the boxes.
    let problems = if args.quick {
        vec![
            Problem::new("Sedov 32^2", "sedov --n 32", Job::Whole),
            Problem::new("Sedov 32^2", "sedov --n 32 --precision f64", Job::Whole),
            Problem::new("KH 32", "kh --n 32", Job::Steps(None)),
            uniform2(64),
            uniform3(12),
        ]
    } else if args.sweep {
        [128, 256, 512, 1024, 2048].map(uniform2).into()
    } else {
        vec![
            Problem::new("Sedov 128^2", "sedov", Job::Whole),
            Problem::new("Sedov 128^2", "sedov --precision f64", Job::Whole),
            Problem::new("KH 128", "kh", Job::Steps(Some(100))),
            uniform2(1024),
            uniform3(64),
        ]
    };
    let mut out = String::new();
    writeln!(
        out,
        "simd-sph bench: full steps of `simd-sph run` problems (their set-up, end time and \
         Config), f32 on {} lanes, f64 on {}; scalar reference, SIMD 1 thread, SIMD 2 threads \
         (--simd on|off --threads 1|2). Fixed-step problems: medians over the measured steps \
         after {warmup} warm-up steps, configurations stepped in turn in blocks of up to \
         {BLOCK} steps. Sedov: the whole job per configuration, one after the other.",
        <<f32 as Real>::Lanes as Num>::LANES,
        <<f64 as Real>::Lanes as Num>::LANES,
    )?;
    writeln!(out)?;
    for p in &problems {
        let how = match p.job {
            Job::Whole => "the whole job".to_string(),
            Job::Steps(k) => match steps.or(k) {
                Some(k) => format!("{k} steps"),
                None => format!("{} to {} steps", plan.range.0, plan.range.1),
            },
        };
        writeln!(
            out,
            "- {}: `simd-sph run {}`, {how}",
            p.name,
            p.run.join(" ")
        )?;
    }
    writeln!(out)?;
    writeln!(
        out,
        "| problem | N | neighbours | pair eff. | lanes in reach | engine | threads | grid ns | \
         density ns | force ns | step ns | M updates/s | vs scalar | vs 1 thread | h iter./step | \
         steps | wall s | peak B/particle |"
    )?;
    writeln!(out, "|{}", "---|".repeat(18))?;
    emit(&out);
    for problem in &problems {
        let m = match problem.job {
            Job::Whole => typed!(problem, measure_job(problem)),
            Job::Steps(k) => {
                let plan = Plan {
                    steps: plan.steps.or(k),
                    ..plan
                };
                typed!(problem, measure_steps(problem, &SETTINGS, &plan))
            }
        }
        .with_context(|| format!("benchmark simd-sph run {}", problem.run.join(" ")))?;
        emit(&main_rows(&m));
    }
    emit(
        "\nns: per particle-step (per updated particle: N with a global step, the mean \
         active count with time bins), medians over the steps (grid: plan, Morton sort, cells; \
         density: passes and h iteration; force: EOS and force pass; step: the whole \
         Simulation::step, wall clock). M updates/s: Sedov particle-updates / wall s, the \
         run summary's throughput; the others updated particles per step / median step. vs scalar, vs 1 thread: ratios of \
         the median step times (Sedov: vs scalar over the scalar row's steps, the first \
         quarter of the job, whose steps are cheaper than the later ones, so the scalar \
         row's M updates/s is not the whole job's). h iter./step: mean Newton passes of the h solve. wall s: Sedov \
         the stepping loop of the job (the scalar row: its first quarter); the others the \
         measured steps. neighbours: median over the steps of the mean count inside the \
         support (self included). pair eff.: fraction of the cell stencil's candidate pairs \
         within support, in the SIMD 1-thread simulation after its last step. lanes in reach: \
         of the lanes the pair function evaluated on the lane engine, the fraction holding a \
         pair within reach, density passes / force pass, over the measured steps (the run \
         summary's \"lanes in reach\"). peak B/particle: heap \
         bytes (counting allocator) during set-up and warm-up (Sedov: set-up and run).\n",
    );
    if let Some(hwm) = vm_hwm() {
        emit(&format!(
            "process peak resident set (VmHWM): {:.0} MiB\n",
            hwm / 1048576.0
        ));
    }
    Ok(())
}

/// `simd-sph bench --overhead`: the second table.
fn overhead(args: &BenchArgs, warmup: usize) -> anyhow::Result<()> {
    // Sod's right state has 1/8 of the left density: n_left + n_left / 8
    // particles in 1D.
    let sod = |target: usize| {
        let n = (target as f64 / 1.125).round() as usize;
        Problem::new(
            &format!("Sod n={n}"),
            &format!("sod --dim 1 --n {n}"),
            Job::Steps(None),
        )
    };
    let targets: &[usize] = if args.quick {
        &[256, 4096]
    } else {
        &[256, 4096, 65536]
    };
    let mut problems: Vec<Problem> = targets.iter().map(|&t| sod(t)).collect();
    problems.push(Problem::new(
        "uniform 64^2",
        "uniform --dim 2 --n 64",
        Job::Steps(None),
    ));
    let plan = Plan {
        steps: args.steps.or(args.quick.then_some(20)),
        warmup,
        block: OVERHEAD_BLOCK,
        seconds: 1.0,
        range: (20, 2000),
    };
    let settings = [SIMD_1, SIMD_2];
    let mut out = String::new();
    writeln!(
        out,
        "simd-sph bench --overhead: per-step cost of small problems (the per-step \
         synchronisation tax), SIMD on 1 and 2 threads; medians over the measured steps \
         ({} after {warmup} warm-up steps), stepped in turn in blocks of up to \
         {OVERHEAD_BLOCK} steps.",
        match plan.steps {
            Some(k) => format!("{k}"),
            None => format!(
                "{} to {}, about {} s of 1 thread",
                plan.range.0, plan.range.1, plan.seconds
            ),
        }
    )?;
    writeln!(out)?;
    for p in &problems {
        writeln!(out, "- {}: `simd-sph run {}`", p.name, p.run.join(" "))?;
    }
    writeln!(out)?;
    writeln!(
        out,
        "| problem | N | threads | h iter./step | steps | grid us | density us | force us | \
         step us | ns/particle-step | vs 1 thread |"
    )?;
    writeln!(out, "|{}", "---|".repeat(11))?;
    emit(&out);
    for problem in &problems {
        let m = typed!(problem, measure_steps(problem, &settings, &plan))
            .with_context(|| format!("benchmark simd-sph run {}", problem.run.join(" ")))?;
        emit(&overhead_rows(&m));
    }
    emit(
        "\nus: median wall time per step, microseconds (grid, density, force: the phases of \
         StepStats; step: the whole Simulation::step). ns/particle-step: median step / N (with \
         time bins: / the mean active count). \
         vs 1 thread: 1-thread median step / 2-thread median step (below 1: the second \
         thread costs more than it saves).\n",
    );
    Ok(())
}

/// Writes to stdout as soon as a row is ready. A closed pipe (`| head`)
/// is not an error of the benchmark, but nobody reads the rest: stop
/// rather than keep the machine busy.
fn emit(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if out
        .write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .is_err()
    {
        std::process::exit(0);
    }
}

/// Sets up `settings` of a fixed-step `problem`, steps them in turn and
/// takes the medians.
fn measure_steps<T: Real, const D: usize>(
    problem: &Problem,
    settings: &[Setting],
    plan: &Plan,
) -> anyhow::Result<Measured> {
    let mut sims = Vec::with_capacity(settings.len());
    let mut warm = Vec::with_capacity(settings.len());
    let mut peaks = Vec::with_capacity(settings.len());
    for &s in settings {
        let before = reset_peak();
        let (mut sim, _) = start::<T, D>(&run_args(problem, s)?)?;
        let mut last = 0.0;
        for _ in 0..plan.warmup {
            let t = Instant::now();
            sim.step()?;
            last = t.elapsed().as_secs_f64();
        }
        warm.push(last);
        peaks.push(PEAK.load(Ordering::Relaxed).saturating_sub(before));
        sims.push(sim);
    }
    let reference = settings.iter().position(|&s| s == SIMD_1).unwrap_or(0);
    let steps = plan.steps.unwrap_or_else(|| {
        let (lo, hi) = plan.range;
        (plan.seconds / warm[reference])
            .ceil()
            .clamp(lo as f64, hi as f64) as usize
    });
    let mut samples = vec![Vec::with_capacity(steps); settings.len()];
    let mut left = steps;
    while left > 0 {
        let block = left.min(plan.block);
        for (sim, samples) in sims.iter_mut().zip(samples.iter_mut()) {
            sim.step()?; // unmeasured: wakes the pool after the others' block
            for _ in 0..block {
                let t = Instant::now();
                sim.step()?;
                samples.push(sample(sim, t.elapsed().as_secs_f64()));
            }
        }
        left -= block;
    }
    let figures: Vec<Figures> = samples
        .iter()
        .zip(&peaks)
        .map(|(s, &peak_bytes)| Figures {
            peak_bytes,
            ..Figures::of(s)
        })
        .collect();
    let sim = &sims[reference];
    let p = &sim.particles;
    let n = p.len();
    let pairs = sim.grid().pair_statistics(&p.pos, &p.h);
    let step_of = |want: Setting| {
        settings
            .iter()
            .position(|&s| s == want)
            .map(|i| figures[i].step)
    };
    let label = problem.label::<T, D>();
    let rows = settings
        .iter()
        .zip(&figures)
        .map(|(&setting, &f)| Row {
            label: label.clone(),
            setting,
            f,
            // N / median step with a global step.
            rate: f.active / f.step,
            vs_scalar: setting
                .simd
                .then(|| step_of(SCALAR))
                .flatten()
                .map(|s| s / f.step),
            vs_one: (setting.threads > 1)
                .then(|| {
                    step_of(Setting {
                        threads: 1,
                        ..setting
                    })
                })
                .flatten()
                .map(|s| s / f.step),
        })
        .collect();
    Ok(Measured { n, pairs, rows })
}

/// One configuration's run of a whole job.
struct JobRun {
    f: Figures,
    /// Wall seconds of each step.
    walls: Vec<f64>,
    /// The time reached.
    time: f64,
    /// Particle-updates of the stepping loop (`Simulation::updates`).
    updates: u64,
    n: usize,
    pairs: PairStatistics,
}

/// Runs `problem` in configuration `s` from t = 0 to its end time, or for
/// the first `max_steps` steps, stepping as `simd-sph run` does.
fn job<T: Real, const D: usize>(
    problem: &Problem,
    s: Setting,
    max_steps: Option<usize>,
) -> anyhow::Result<JobRun> {
    let before = reset_peak();
    let (mut sim, t_end) = start::<T, D>(&run_args(problem, s)?)?;
    let limit = max_steps.unwrap_or(usize::MAX);
    let mut samples = Vec::new();
    let updates_before = sim.updates;
    // The loop of `run::drive`, without its output.
    let t_run = Instant::now();
    while sim.time < t_end * (1.0 - 1e-12) && samples.len() < limit {
        let t = Instant::now();
        sim.step_to(t_end)?;
        samples.push(sample(&sim, t.elapsed().as_secs_f64()));
    }
    let wall = t_run.elapsed().as_secs_f64();
    anyhow::ensure!(!samples.is_empty(), "the job took no step (t_end {t_end})");
    let f = Figures {
        wall,
        peak_bytes: PEAK.load(Ordering::Relaxed).saturating_sub(before),
        ..Figures::of(&samples)
    };
    let p = &sim.particles;
    Ok(JobRun {
        f,
        walls: samples.iter().map(|s| s[3]).collect(),
        time: sim.time,
        updates: sim.updates - updates_before,
        n: p.len(),
        pairs: sim.grid().pair_statistics(&p.pos, &p.h),
    })
}

/// The whole job in the SIMD configurations, then the first quarter of
/// its steps in the scalar one (the slowest, cut to keep the bench short).
fn measure_job<T: Real, const D: usize>(problem: &Problem) -> anyhow::Result<Measured> {
    let one = job::<T, D>(problem, SIMD_1, None)?;
    let two = job::<T, D>(problem, SIMD_2, None)?;
    let window = one.f.steps.div_ceil(4);
    let scalar = job::<T, D>(problem, SCALAR, Some(window))?;
    let label = problem.label::<T, D>();
    let row = |r: &JobRun, setting: Setting, vs_scalar, vs_one| Row {
        label: format!("{label} t=0-{}", short(r.time)),
        setting,
        f: r.f,
        rate: r.updates as f64 / r.f.wall,
        vs_scalar,
        vs_one,
    };
    // The SIMD medians over the scalar row's steps.
    let window_step = |r: &JobRun| median(r.walls[..window.min(r.walls.len())].to_vec());
    let rows = vec![
        row(&scalar, SCALAR, None, None),
        row(&one, SIMD_1, Some(scalar.f.step / window_step(&one)), None),
        row(
            &two,
            SIMD_2,
            Some(scalar.f.step / window_step(&two)),
            Some(one.f.step / two.f.step),
        ),
    ];
    Ok(Measured {
        n: one.n,
        pairs: one.pairs,
        rows,
    })
}

/// The median (mean of the middle two for an even count; NaN if empty).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// A ratio with two decimals, or "-" where it does not apply.
fn ratio(r: Option<f64>) -> String {
    r.map_or_else(|| "-".into(), |r| format!("{r:.2}"))
}

/// The main table's rows of one problem.
fn main_rows(m: &Measured) -> String {
    let n = m.n as f64;
    let mut s = String::new();
    for r in &m.rows {
        let f = &r.f;
        // Per updated particle (N per global step).
        let ns = |t: f64| significant(t / f.active * 1e9);
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {:.0} |",
            r.label,
            m.n,
            f.neighbours,
            m.pairs.efficiency(),
            f.lanes
                .map_or("-".to_string(), |(d, f)| format!("{d:.2} / {f:.2}")),
            if r.setting.simd { "simd" } else { "scalar" },
            r.setting.threads,
            ns(f.grid),
            ns(f.density),
            ns(f.force),
            ns(f.step),
            significant(r.rate / 1e6),
            ratio(r.vs_scalar),
            ratio(r.vs_one),
            f.h_iterations,
            f.steps,
            significant(f.wall),
            f.peak_bytes as f64 / n,
        );
    }
    s
}

/// The overhead table's rows of one problem.
fn overhead_rows(m: &Measured) -> String {
    let us = |t: f64| significant(t * 1e6);
    let mut s = String::new();
    for r in &m.rows {
        let f = &r.f;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} |",
            r.label,
            m.n,
            r.setting.threads,
            f.h_iterations,
            f.steps,
            us(f.grid),
            us(f.density),
            us(f.force),
            us(f.step),
            significant(f.step / f.active * 1e9),
            ratio(r.vs_one),
        );
    }
    s
}

/// `x` with three significant digits (at least), without an exponent.
fn significant(x: f64) -> String {
    let digits = if x > 0.0 && x.is_finite() {
        (2 - x.log10().floor() as i32).clamp(0, 9) as usize
    } else {
        0
    };
    format!("{x:.digits$}")
}

/// `x` rounded to three significant digits, in its shortest form (0.1,
/// 0.0234).
fn short(x: f64) -> String {
    if !(x > 0.0 && x.is_finite()) {
        return format!("{x}");
    }
    let scale = 10f64.powi(2 - x.log10().floor() as i32);
    format!("{}", (x * scale).round() / scale)
}

/// The process's peak resident set in bytes (Linux `VmHWM`), if known.
fn vm_hwm() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}
