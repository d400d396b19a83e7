//! Individual time steps ("time bins", `TimeStepping::Bins`): the physics
//! of the runs against the global step and the exact solutions, the
//! Saitoh-Makino limiter and its wake-up, and the bookkeeping (threads,
//! resume, dimensions).
//!
//! `cargo test --release --test suite bins:: -- --nocapture` prints the measured
//! figures (`FIGURE bins: ...`).

use crate::common;

use simd_sph::exact::riemann::State;
use simd_sph::exact::sedov::Sedov;
use simd_sph::timebins::TICKS;
use simd_sph::{ic, Config, Particles, Simulation, TimeStepping};

const GAMMA: f64 = 5.0 / 3.0;

// ---------------------------------------------------------------------------
// Helpers.

/// A 2D Sedov blast (E = 1, rho = 1, gamma 5/3) on `n`^2 particles.
fn sedov_2d(n: usize, cfg: Config) -> Simulation<f64, 2> {
    let s = ic::sedov::<f64, 2>(n, 1.0, 1.0, GAMMA).unwrap();
    Simulation::new(s.particles, s.domain, cfg).unwrap()
}

fn bins_config(dim: usize, gamma: f64) -> Config {
    let mut cfg = Config::new(dim, gamma);
    cfg.timestep = TimeStepping::Bins;
    cfg
}

/// What a run to its end time measured.
#[derive(Debug, Default)]
struct Run {
    /// Largest |E(t) - E(0)| / E(0) over the run.
    worst_drift: f64,
    /// (E(end) - E(0)) / E(0).
    drift: f64,
    /// |sum m v| / sum m |v| at the end.
    momentum: f64,
    /// Whether some step updated only part of the particles.
    partial: bool,
    /// Most distinct step lengths in one step.
    max_bins: usize,
    /// Mass at the end minus mass at the start (exactly 0 expected).
    mass_change: f64,
    wall: f64,
}

/// |sum m v| / sum m |v| now.
fn momentum_ratio<const D: usize>(d: &simd_sph::Diagnostics<D>) -> f64 {
    let p = d.momentum.iter().map(|x| x * x).sum::<f64>().sqrt();
    p / d.momentum_scale.max(1e-300)
}

fn run_to<const D: usize>(sim: &mut Simulation<f64, D>, t_end: f64) -> Run {
    let wall = std::time::Instant::now();
    let n = sim.particles.len();
    let d0 = sim.diagnostics();
    let mut r = Run::default();
    sim.run_until(t_end, |s, d| {
        r.worst_drift = r.worst_drift.max((d.total - d0.total).abs() / d0.total);
        r.partial |= s.stats.active < n;
        r.max_bins = r.max_bins.max(s.stats.bins);
        true
    })
    .unwrap();
    assert!(
        sim.block.is_none(),
        "not synchronised at the end of run_until"
    );
    let d = sim.diagnostics();
    r.drift = (d.total - d0.total) / d0.total;
    r.momentum = momentum_ratio(&d);
    r.mass_change = d.mass - d0.mass;
    r.wall = wall.elapsed().as_secs_f64();
    r
}

/// Shock radius (density peak) of a 2D Sedov run with `n` per side, and
/// its relative error against `exact::sedov`.
fn shock_radius(sim: &Simulation<f64, 2>, n: usize, t: f64) -> (f64, f64, f64) {
    let p = &sim.particles;
    let dx = 1.0 / n as f64;
    let (r_peak, rho_peak) = common::peak(&common::radial_profile(&p.pos, &p.rho, dx, 0.5), dx);
    let r_exact = Sedov::new(2, GAMMA, 1.0, 1.0)
        .unwrap()
        .shock_radius(t)
        .unwrap();
    (r_peak, (r_peak - r_exact) / r_exact, rho_peak)
}

// ---------------------------------------------------------------------------
// 1. Sedov 2D with bins.

/// 2D Sedov 128^2 to t = 0.05 (the set-up of tests/sedov.rs) with bins:
/// the shock radius within 2% of the exact one, total energy to 1e-3, and
/// the work: at most a quarter of the particle-updates of the global step.
///
/// The global run is the same run (128^2, measured here, about 10 s in
/// release on 2 cores): the ratio depends on the resolution (the blast's
/// shortest steps shrink faster than the cold gas's), so a coarser global
/// run would not measure the same thing (measured: at 64^2 345 global steps
/// against 80 full-box updates with bins, ratio 4.3; at 128^2 835 against
/// 129, ratio 6.5). The energy bound 1e-3 fails at present: +1.67e-3.
#[test]
fn sedov_2d_with_bins() {
    const T_END: f64 = 0.05;
    let n = 128;
    let mut sim = sedov_2d(n, bins_config(2, GAMMA));
    let r = run_to(&mut sim, T_END);
    let (r_peak, err, rho_peak) = shock_radius(&sim, n, T_END);
    let full = sim.updates as f64 / (n * n) as f64;

    let mut global = sedov_2d(n, Config::new(2, GAMMA));
    let rg = run_to(&mut global, T_END);
    let (rg_peak, err_g, _) = shock_radius(&global, n, T_END);
    assert_eq!(global.updates, global.steps * (n * n) as u64);

    common::figure(
        "bins",
        "sedov 128^2 bins",
        format!(
            "{} sub-steps, {} updates = {full:.1} full-box updates, max bins {}, wall {:.1}s; \
             shock r = {r_peak:.4} (err {:+.2}%, bound 2%), peak rho {rho_peak:.3}; \
             energy drift end {:+.3e}, worst {:.3e} (bound 1e-3); momentum {:.2e}",
            sim.steps,
            sim.updates,
            r.max_bins,
            r.wall,
            100.0 * err,
            r.drift,
            r.worst_drift,
            r.momentum
        ),
    );
    common::figure(
        "bins",
        "sedov 128^2 global",
        format!(
            "{} steps (wall {:.1}s), shock r = {rg_peak:.4} (err {:+.2}%), energy drift \
             {:+.3e}; work ratio global / bins {:.2} (bound >= 4)",
            global.steps,
            rg.wall,
            100.0 * err_g,
            rg.drift,
            global.steps as f64 / full
        ),
    );

    assert!(rho_peak > 2.0, "no shock: peak density {rho_peak}");
    assert!(
        err.abs() <= 0.02,
        "shock radius {r_peak}: error {err:+e} beyond 2%"
    );
    assert!(
        full <= global.steps as f64 / 4.0,
        "{full} full-box updates with bins, not 1/4 of the {} global steps",
        global.steps
    );
    // Momentum is not kept to round-off with bins (a pair's forces are
    // applied at different times): a loose bound.
    assert!(r.momentum <= 1e-6, "momentum {:e}", r.momentum);
    assert!(
        r.worst_drift <= 1e-3,
        "energy drift with bins {:e} > 1e-3 (end {:+e})",
        r.worst_drift,
        r.drift
    );
}

// ---------------------------------------------------------------------------
// 2. Without the limiter.

/// Without the limiter (`max_step_ratio = None`; the default is Some(4))
/// the cold gas ahead of the blast keeps its long step while the shock
/// runs into it: the run is detectably wrong.
#[test]
fn sedov_without_limiter_is_wrong() {
    const T_END: f64 = 0.05;
    let n = 64;
    assert_eq!(Config::new(2, GAMMA).max_step_ratio, Some(4.0));
    let mut cfg = bins_config(2, GAMMA);
    cfg.max_step_ratio = None;
    let mut sim = sedov_2d(n, cfg);
    let r = run_to(&mut sim, T_END);
    let (r_peak, err, rho_peak) = shock_radius(&sim, n, T_END);
    common::figure(
        "bins",
        "sedov 64^2 without limiter",
        format!(
            "{} sub-steps, energy drift {:+.3e} (worst {:.3e}), shock r = {r_peak:.4} (err \
             {:+.2}%), peak rho {rho_peak:.3}, wall {:.1}s",
            sim.steps,
            r.drift,
            r.worst_drift,
            100.0 * err,
            r.wall
        ),
    );
    assert!(
        r.worst_drift > 1e-2 || err.abs() > 0.05,
        "without the limiter the run looks right: drift {:e}, radius error {err:+e}",
        r.worst_drift
    );
}

// ---------------------------------------------------------------------------
// 3. Sod with bins.

const SOD_GAMMA: f64 = 1.4;
const SOD_T: f64 = 0.2;
const SOD_LEFT: State = State::new(1.0, 0.0, 1.0);
const SOD_RIGHT: State = State::new(0.125, 0.0, 0.1);

fn sod_sim(n_left: usize, cfg: Config) -> Simulation<f64, 1> {
    let st = |s: State| ic::State {
        rho: s.rho,
        v: s.v,
        p: s.p,
    };
    let s = ic::shock_tube::<f64, 1>(n_left, st(SOD_LEFT), st(SOD_RIGHT), SOD_GAMMA).unwrap();
    Simulation::new(s.particles, s.domain, cfg).unwrap()
}

/// Mean |rho - rho_exact| over |x| < 0.4 (tests/sod.rs's window).
fn sod_l1(sim: &Simulation<f64, 1>) -> f64 {
    let tube = common::Tube::new(SOD_LEFT, SOD_RIGHT, SOD_GAMMA);
    let p = &sim.particles;
    let (mut n, mut l1) = (0usize, 0.0);
    for i in 0..p.len() {
        let x = p.pos[0][i];
        if x.abs() < 0.4 {
            n += 1;
            l1 += (p.rho[i] - tube.at(x, SOD_T).rho).abs();
        }
    }
    l1 / n as f64
}

/// 1D Sod, n_left = 800, the recommended scheme: the L1 density error with
/// bins at most 1.1 times the global step's.
#[test]
fn sod_with_bins() {
    let n_left = 800;
    let mut global = sod_sim(n_left, Config::new(1, SOD_GAMMA));
    let rg = run_to(&mut global, SOD_T);
    let mut bins = sod_sim(n_left, bins_config(1, SOD_GAMMA));
    let rb = run_to(&mut bins, SOD_T);
    let (l1_g, l1_b) = (sod_l1(&global), sod_l1(&bins));
    let n = bins.particles.len() as f64;
    common::figure(
        "bins",
        "sod 1D n_left 800",
        format!(
            "L1(rho) global {l1_g:.5} ({} steps, {:.2}s), bins {l1_b:.5} ({} sub-steps, {:.1} \
             full updates, max bins {}, {:.2}s), ratio {:.3} (bound 1.1); energy drift \
             global {:+.2e} bins {:+.2e}; momentum global {:.2e} bins {:.2e}",
            global.steps,
            rg.wall,
            bins.steps,
            bins.updates as f64 / n,
            rb.max_bins,
            rb.wall,
            l1_b / l1_g,
            rg.drift,
            rb.drift,
            rg.momentum,
            rb.momentum
        ),
    );
    assert!(rb.partial, "bins never left a particle inactive");
    assert!(
        l1_b <= 1.1 * l1_g,
        "L1(rho) with bins {l1_b} > 1.1 x global {l1_g}"
    );
}

// ---------------------------------------------------------------------------
// 4. The limiter wakes the cold gas before the shock arrives.

/// Periodic separation in the unit box [-0.5, 0.5)^2.
fn wrap(d: f64) -> f64 {
    d - d.round()
}

/// Shortest step (ticks) among a's neighbours within max(h_a, h_b),
/// a excluded, by brute force, and that neighbour.
fn shortest_neighbour_step(p: &Particles<f64, 2>, a: usize) -> (u64, usize) {
    let mut shortest = (u64::MAX, usize::MAX);
    for b in 0..p.len() {
        if b == a {
            continue;
        }
        let dx = wrap(p.pos[0][a] - p.pos[0][b]);
        let dy = wrap(p.pos[1][a] - p.pos[1][b]);
        let h = p.h[a].max(p.h[b]);
        if dx * dx + dy * dy < h * h {
            shortest = shortest.min((p.step_end[b] - p.step_begin[b], b));
        }
    }
    shortest
}

/// One kind of limiter violation: a's step longer than 4 times that of
/// its neighbour b with the shortest step, classified by (a's step began
/// at this tick, a's step ends within 4 of b's steps from b's start (a was
/// woken in time), b's step began at this tick, a's and b's steps began at
/// the same tick, b was woken (its step cut) and ends before a); the value
/// is (count, worst ratio).
type Kinds = std::collections::BTreeMap<(bool, bool, bool, bool, bool), (usize, f64)>;

/// What the cold-particle run measured.
struct ColdRun {
    id: u64,
    x0: f64,
    /// Tick length of the (single) block.
    tick: f64,
    /// The tracked particle's step after the first sub-step (ticks).
    first_step: u64,
    /// (t, |v|, rho, step) when its step first became shorter.
    shrunk: Option<(f64, f64, f64, u64)>,
    /// (t, step) when |v| first exceeded 1e-3 (the shock's foot).
    foot: Option<(f64, u64)>,
    /// (t, step) when |v| first exceeded 0.1 (the shock).
    shocked: Option<(f64, u64)>,
    shortest_own: u64,
    final_rho: f64,
    final_v: f64,
    checks: usize,
    violations: usize,
    worst_ratio: f64,
    /// Times at which the tracked particle itself violated the invariant.
    own_violations: Vec<f64>,
    kinds: Kinds,
    sub_steps: usize,
    wall: f64,
}

/// 2D Sedov 64^2 to t = 0.08, in one block (the cold gas's own step is far
/// longer than the run), tracking the cold particle nearest (0.3, 0), which
/// the shock reaches at t ~ (0.3 / 1.15)^2 = 0.068, and checking the limiter
/// on every 16th particle (and the tracked one) after every sub-step.
fn cold_run() -> ColdRun {
    const T_END: f64 = 0.08;
    let wall = std::time::Instant::now();
    let n = 64;
    let mut sim = sedov_2d(n, bins_config(2, GAMMA));
    let p = &sim.particles;
    let target = (0..p.len())
        .min_by(|&a, &b| {
            let d = |i: usize| (p.pos[0][i] - 0.3).powi(2) + p.pos[1][i].powi(2);
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let id = p.id[target];
    let x0 = p.pos[0][target];
    let idx = |s: &Simulation<f64, 2>| s.particles.id.iter().position(|&i| i == id).unwrap();

    sim.step_to(T_END).unwrap();
    let block = sim.block.expect("a block is open");
    let i = idx(&sim);
    let first_step = sim.particles.step_end[i] - sim.particles.step_begin[i];
    // Each particle's step at the last sub-step, and those woken since
    // their step began (by id: the sort moves them).
    let steps_by_id = |s: &Simulation<f64, 2>| -> std::collections::HashMap<u64, (u64, u64)> {
        let p = &s.particles;
        (0..p.len())
            .map(|i| (p.id[i], (p.step_begin[i], p.step_end[i])))
            .collect()
    };
    let mut last = steps_by_id(&sim);
    let mut cut = std::collections::HashSet::new();
    let mut r = ColdRun {
        id,
        x0,
        tick: block.tick_len(),
        first_step,
        shrunk: None,
        foot: None,
        shocked: None,
        shortest_own: first_step,
        final_rho: 0.0,
        final_v: 0.0,
        checks: 0,
        violations: 0,
        worst_ratio: 0.0,
        own_violations: Vec::new(),
        kinds: Kinds::new(),
        sub_steps: 1,
        wall: 0.0,
    };
    while sim.time < T_END * (1.0 - 1e-12) {
        sim.step_to(T_END).unwrap();
        r.sub_steps += 1;
        let Some(block) = sim.block else {
            break;
        };
        let p = &sim.particles;
        let i = idx(&sim);
        let step = p.step_end[i] - p.step_begin[i];
        // Mid-block: the predicted velocity is everybody's at this time.
        let v = p.vel_pred[0][i].hypot(p.vel_pred[1][i]);
        if r.shrunk.is_none() && step < first_step {
            r.shrunk = Some((sim.time, v, p.rho[i], step));
        }
        if r.foot.is_none() && v > 1e-3 {
            r.foot = Some((sim.time, step));
        }
        if r.shocked.is_none() && v > 0.1 {
            r.shocked = Some((sim.time, step));
        }
        r.shortest_own = r.shortest_own.min(step);
        let now = block.tick;
        let steps = steps_by_id(&sim);
        for (id, &(begin, end)) in &steps {
            match last.get(id) {
                Some(&(b0, e0)) if b0 == begin && end < e0 => {
                    cut.insert(*id);
                }
                Some(&(b0, _)) if b0 != begin => {
                    cut.remove(id);
                }
                _ => {}
            }
        }
        last = steps;
        for a in (0..p.len()).step_by(16).chain([i]) {
            let s = p.step_end[a] - p.step_begin[a];
            let (ngb, b) = shortest_neighbour_step(p, a);
            let ratio = s as f64 / ngb as f64;
            r.checks += 1;
            r.worst_ratio = r.worst_ratio.max(ratio);
            if ratio > 4.0 {
                r.violations += 1;
                if a == i {
                    r.own_violations.push(sim.time);
                }
                let key = (
                    p.step_begin[a] == now,
                    p.step_end[a] <= p.step_begin[b] + 4 * ngb,
                    p.step_begin[b] == now,
                    p.step_begin[a] == p.step_begin[b],
                    cut.contains(&p.id[b]) && p.step_end[b] < p.step_end[a],
                );
                let e = r.kinds.entry(key).or_insert((0, 0.0));
                e.0 += 1;
                e.1 = e.1.max(ratio);
            }
        }
    }
    let p = &sim.particles;
    let i = idx(&sim);
    r.final_rho = p.rho[i];
    r.final_v = p.vel[0][i].hypot(p.vel[1][i]);
    r.wall = wall.elapsed().as_secs_f64();
    r
}

fn report_cold(r: &ColdRun) {
    let own: Vec<String> = r.own_violations.iter().map(|t| format!("{t:.4}")).collect();
    common::figure(
        "bins",
        "cold particle",
        format!(
            "id {} at x = {:.4}: first step {:.3e} ({} ticks); first shrink {:?} (t, |v|, \
             rho, ticks); foot (|v| > 1e-3) {:?}, shock (|v| > 0.1) {:?} (t, ticks); \
             shortest step {:.3e}; final rho {:.3} |v| {:.3}; {} sub-steps, wall {:.1}s",
            r.id,
            r.x0,
            r.first_step as f64 * r.tick,
            r.first_step,
            r.shrunk,
            r.foot,
            r.shocked,
            r.shortest_own as f64 * r.tick,
            r.final_rho,
            r.final_v,
            r.sub_steps,
            r.wall
        ),
    );
    common::figure(
        "bins",
        "limiter invariant",
        format!(
            "{} checks, {} with a step > 4 x the shortest neighbour's (worst ratio {}); \
             tracked particle at t = [{}]; by kind (a began now, a woken in time, b began now, \
             a and b began together, b woken and ends before a) -> (count, worst ratio): {:?}",
            r.checks,
            r.violations,
            r.worst_ratio,
            own.join(", "),
            r.kinds
        ),
    );
}

/// A cold particle ahead of the 2D Sedov blast (see `cold_run`): its step
/// must shrink (the limiter propagating the blast's short steps outwards
/// and waking it up) while it is still at rest at the background density,
/// it must be on a short step when the shock arrives, and the limiter's
/// guarantees hold after every sub-step on the sample: a particle whose
/// step began now takes no step longer than 4 times that of a neighbour in
/// the middle of its step, and a particle in the middle of a step longer
/// than 4 times that of a neighbour which began now is woken (its step
/// ends within 4 of the neighbour's steps).
#[test]
fn cold_particle_woken_before_shock() {
    let r = cold_run();
    report_cold(&r);
    let tick = r.tick;
    let (t_shrink, v_shrink, rho_shrink, _) =
        r.shrunk.expect("the cold particle's step never shrank");
    let (t_shock, step_shock) = r
        .shocked
        .expect("the shock never reached the tracked particle");
    assert!(
        r.first_step as f64 * tick > 0.01,
        "the cold particle started on a short step: {:e}",
        r.first_step as f64 * tick
    );
    assert!(
        t_shrink < t_shock,
        "its step shrank at t = {t_shrink} only after the shock reached it at {t_shock}"
    );
    assert!(
        v_shrink < 1e-3 && (rho_shrink - 1.0).abs() < 1e-2,
        "at its first shrink (t = {t_shrink}) it was already moving: |v| = {v_shrink}, rho = \
         {rho_shrink}"
    );
    // At the foot of the shock it is already on a short step, and when
    // the shock hits it its step is within a factor 8 of the shortest it
    // takes in the shock (it started on the whole block).
    let (t_foot, step_foot) = r.foot.expect("the tracked particle never moved");
    assert!(
        step_foot <= r.first_step / 16,
        "at the foot of the shock (t = {t_foot}) its step is still {step_foot} ticks of {}",
        r.first_step
    );
    assert!(
        step_shock <= 8 * r.shortest_own,
        "on a step of {step_shock} ticks as the shock arrived, {} x its shortest",
        step_shock as f64 / r.shortest_own as f64
    );
    assert!(
        r.final_rho > 1.5,
        "the shock did not compress it: rho = {}",
        r.final_rho
    );
    for (&(a_now, a_woken, b_now, together, b_woken), &(count, worst)) in &r.kinds {
        assert!(
            !a_now || b_now,
            "{count} particles took a new step longer than 4 x a neighbour's in the middle of its \
             step (worst ratio {worst})"
        );
        assert!(
            a_now || a_woken || !b_now,
            "{count} particles not woken by a neighbour's new step 4 x shorter (worst ratio \
             {worst})"
        );
        // What remains: a woken (its step ends within 4 of b's steps); b
        // woken (its cut step ends before a's, where it is limited again
        // and wakes a if need be); or a and b limited in the same update
        // against each other's candidate steps (see
        // `limiter_invariant_after_every_step`).
        assert!(
            a_woken || b_woken || together,
            "{count} violations (worst ratio {worst}) neither woken nor from a common update: \
             kind {:?}",
            (a_now, a_woken, b_now, together, b_woken)
        );
    }
}

/// The limiter's invariant after every sub-step (`cold_run`): a sampled
/// particle's step is at most 4 times the shortest step among its
/// neighbours, unless one of the two was woken up: the long one ends
/// within 4 of the short one's steps from its start, or the short one's
/// step was cut and ends first (it is limited again there and wakes the
/// long one if need be). Particles updated at the same
/// tick are limited against each other's final steps (the limiter iterates
/// to a fixed point), so no violation may come from a common update.
#[test]
fn limiter_invariant_after_every_step() {
    let r = cold_run();
    report_cold(&r);
    let unexplained: Vec<_> = r
        .kinds
        .iter()
        .filter(|(&(_, a_woken, _, _, b_woken), _)| !(a_woken || b_woken))
        .collect();
    assert!(
        unexplained.is_empty(),
        "limiter invariant broken without a wake-up in {} of {} checks; by kind (a began now, \
         a woken, b began now, together, b woken) -> (count, worst ratio): {:?}",
        unexplained.iter().map(|(_, (c, _))| c).sum::<usize>(),
        r.checks,
        unexplained
    );
}

// ---------------------------------------------------------------------------
// 5. Threads.

fn sedov_steps(n: usize, threads: usize, steps: usize) -> Simulation<f64, 2> {
    let mut cfg = bins_config(2, GAMMA);
    cfg.threads = threads;
    let mut sim = sedov_2d(n, cfg);
    for _ in 0..steps {
        sim.step_to(0.05).unwrap();
    }
    sim
}

/// 2D Sedov 64^2 (above the 2048 particles below which a step stays on one
/// thread), 40 sub-steps with bins: bitwise the same with 1, 2, 3 threads.
#[test]
fn bins_bitwise_for_thread_counts() {
    let steps = 40;
    let one = sedov_steps(64, 1, steps);
    assert!(
        one.block.is_some(),
        "the block ended within {steps} sub-steps"
    );
    assert!(
        one.stats.active < one.particles.len(),
        "no inactive particles"
    );
    for threads in [2, 3] {
        let other = sedov_steps(64, threads, steps);
        assert_eq!(other.time.to_bits(), one.time.to_bits(), "time differs");
        assert_eq!(other.block, one.block, "block differs");
        assert_eq!(other.updates, one.updates, "updates differ");
        common::assert_bitwise(
            &format!("{threads} threads"),
            &other.particles,
            &one.particles,
        );
    }
    common::figure(
        "bins",
        "threads",
        format!(
            "{steps} sub-steps to t = {:.3e}, {} updates, last step {} active of {}",
            one.time,
            one.updates,
            one.stats.active,
            one.particles.len()
        ),
    );
}

// ---------------------------------------------------------------------------
// 6. Resume mid-block.

/// Run 25 sub-steps of a 2D Sedov 48^2 with bins, checkpoint in the middle
/// of the block (particles, time, steps, next_dt, block, updates), restore
/// and continue both to t = 0.02: bitwise the same particles.
#[test]
fn resume_with_bins_bitwise() {
    const T_END: f64 = 0.02;
    let mut sim = sedov_2d(48, bins_config(2, GAMMA));
    for _ in 0..25 {
        sim.step_to(T_END).unwrap();
    }
    let block = sim.block.expect("the checkpoint is mid-block");
    assert!(block.tick > 0 && block.tick < TICKS);
    let mut resumed = common::restored(&sim);
    // A block that does not fit the particles is refused, naming one.
    // A block placing now at the end of some particle's step (so its step
    // is over), whose time there rounds to the simulation's.
    let mut ends: Vec<u64> = sim.particles.step_end.clone();
    ends.sort_unstable();
    let wrong = ends
        .iter()
        .rev()
        .filter(|&&e| e < TICKS && e != block.tick)
        .map(|&tick| {
            let mut b = block;
            b.tick = tick;
            b.start = sim.time - tick as f64 * b.tick_len();
            b
        })
        .find(|b| b.time_at(b.tick) == sim.time)
        .expect("a tick at which the time rounds back");
    match resumed.set_block(Some(wrong)) {
        Err(simd_sph::Error::InvalidValue { field, .. }) => assert_eq!(field, "step_end"),
        Err(e) => panic!("refused {wrong:?} for another reason: {e}"),
        Ok(()) => panic!(
            "took a block at tick {} that the steps do not hold",
            wrong.tick
        ),
    }
    resumed.set_block(sim.block).unwrap();
    resumed.updates = sim.updates;
    let at = (sim.steps, sim.time);
    sim.run_until(T_END, |_, _| true).unwrap();
    resumed.run_until(T_END, |_, _| true).unwrap();
    common::figure(
        "bins",
        "resume",
        format!(
            "checkpoint at sub-step {} t = {:.3e} (tick {}), end at {} sub-steps t = {}",
            at.0, at.1, block.tick, sim.steps, sim.time
        ),
    );
    assert!(
        sim.steps > at.0 + 5,
        "too few sub-steps after the checkpoint"
    );
    assert_eq!(resumed.time.to_bits(), sim.time.to_bits(), "time differs");
    assert_eq!(resumed.steps, sim.steps, "steps differ");
    assert_eq!(resumed.updates, sim.updates, "updates differ");
    assert_eq!(resumed.block, sim.block, "block differs");
    assert_eq!(
        resumed.next_dt.to_bits(),
        sim.next_dt.to_bits(),
        "next_dt differs"
    );
    common::assert_bitwise("resumed", &resumed.particles, &sim.particles);
}

// ---------------------------------------------------------------------------
// 7. Dimensions.

fn check_dims(what: &str, r: &Run, drift_bound: f64) {
    common::figure(
        "bins",
        what,
        format!(
            "mass change {:e}, energy drift end {:+.3e} worst {:.3e} (bound {drift_bound:e}), \
             momentum {:.2e}, partial {}, max bins {}, wall {:.1}s",
            r.mass_change, r.drift, r.worst_drift, r.momentum, r.partial, r.max_bins, r.wall
        ),
    );
    assert_eq!(r.mass_change, 0.0, "{what}: mass changed");
    assert!(
        r.worst_drift <= drift_bound,
        "{what}: energy drift {:e} > {drift_bound:e}",
        r.worst_drift
    );
    assert!(r.partial, "{what}: every step updated every particle");
    assert!(r.max_bins > 1, "{what}: one bin only");
    assert!(r.momentum <= 1e-5, "{what}: momentum {:e}", r.momentum);
}

/// Bins in 1D (Sod, n_left = 400), 2D (Sedov 32^2) and 3D (Sedov 16^3):
/// mass exactly conserved, energy drift within 1e-3 (measured 3e-5, 3e-4,
/// 2e-4), momentum |sum m v| / sum m|v| within 1e-5 (measured 6e-7 in 1D,
/// 1e-16 in the symmetric Sedov runs), some particles inactive, more than
/// one bin.
#[test]
fn bins_in_1d_2d_3d() {
    let mut sod = sod_sim(400, bins_config(1, SOD_GAMMA));
    let r1 = run_to(&mut sod, SOD_T);
    check_dims("1D Sod 400 bins", &r1, 1e-3);

    let mut s2 = sedov_2d(32, bins_config(2, GAMMA));
    let r2 = run_to(&mut s2, 0.05);
    check_dims("2D Sedov 32^2 bins", &r2, 1e-3);

    let s = ic::sedov::<f64, 3>(16, 1.0, 1.0, GAMMA).unwrap();
    let mut s3 = Simulation::new(s.particles, s.domain, bins_config(3, GAMMA)).unwrap();
    let r3 = run_to(&mut s3, 0.05);
    check_dims("3D Sedov 16^3 bins", &r3, 1e-3);
}

// ---------------------------------------------------------------------------
// 8. An end time inside an open block.

/// `step` opens a block as long as the longest step allows; a later
/// `run_until(t)` with t inside it cuts every step reaching past t, so the
/// particles meet at t: synchronised (no block open), at t to the tick,
/// and with the energy of a run that aimed at t from the start.
#[test]
fn end_time_inside_an_open_block() {
    let t_end = 0.01;
    let mut aimed = sedov_2d(32, bins_config(2, GAMMA));
    let e0 = aimed.diagnostics().total;
    run_to(&mut aimed, t_end);
    let mut sim = sedov_2d(32, bins_config(2, GAMMA));
    sim.step().unwrap();
    let block = sim.block.expect("a block is open after one step");
    assert!(
        block.start + block.len > t_end,
        "the block ({block:?}) does not reach past t = {t_end}: nothing to cut"
    );
    let r = run_to(&mut sim, t_end);
    assert!(
        (sim.time - t_end).abs() <= 1e-12 * t_end,
        "ended at t = {}, not {t_end}",
        sim.time
    );
    let (e_aimed, e_cut) = (aimed.diagnostics().total, sim.diagnostics().total);
    common::figure(
        "bins",
        "end time inside a block",
        format!(
            "block to {:.4}, cut at {t_end}: energy drift {:.2e} (aimed from the start {:.2e})",
            block.start + block.len,
            r.drift,
            (e_aimed - e0) / e0
        ),
    );
    assert!(
        r.drift.abs() <= 1e-3 && ((e_cut - e_aimed) / e0).abs() <= 1e-3,
        "energy after the cut {e_cut} against {e_aimed} aimed (E0 = {e0})"
    );
}
