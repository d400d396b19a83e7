use simd_sph::exact::sedov::Sedov;
use simd_sph::{ic, Config, Simulation, TimeStepping};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(64);
    let bins = args.get(2).map(|s| s == "bins").unwrap_or(true);
    let limiter = args.get(3).map(|s| s != "off").unwrap_or(true);
    let t_end: f64 = std::env::var("TEND")
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.05);
    let s = ic::sedov::<f32, 2>(n, 1.0, 1.0, 5.0 / 3.0).unwrap();
    let mut cfg = Config::new(2, 5.0 / 3.0);
    if bins {
        cfg.timestep = TimeStepping::Bins;
    }
    if !limiter {
        cfg.max_step_ratio = None;
    }
    if let Ok(r) = std::env::var("RATIO") {
        cfg.max_step_ratio = Some(r.parse().unwrap());
    }
    if std::env::var("SEED").is_ok() {
        cfg.use_seed_scheme();
    }
    if std::env::var("NOGRADH").is_ok() {
        cfg.grad_h = false;
    }
    if std::env::var("NOCOND").is_ok() {
        cfg.conduction = 0.0;
    }
    if let Ok(r) = std::env::var("CFL") {
        cfg.cfl = r.parse().unwrap();
    }
    let wall = std::time::Instant::now();
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    let d0 = sim.diagnostics();
    let mut maxbins = 0;
    let mut ph = [0.0f64; 4];
    sim.run_until(t_end, |s, _| {
        maxbins = maxbins.max(s.stats.bins);
        let st = &s.stats;
        ph[0] += st.time_neighbours;
        ph[1] += st.time_density;
        ph[2] += st.time_force;
        ph[3] += st.time_other;
        true
    })
    .unwrap();
    println!(
        "phases: neighbours {:.3} density {:.3} force {:.3} other {:.3}",
        ph[0], ph[1], ph[2], ph[3]
    );
    let d = sim.diagnostics();
    let p = &sim.particles;
    // shock radius: density-weighted radius of peak: crude: radius of max rho
    let mut best = (0.0f64, 0.0f64);
    for i in 0..p.len() {
        let r = ((p.pos[0][i] as f64).powi(2) + (p.pos[1][i] as f64).powi(2)).sqrt();
        if p.rho[i] as f64 > best.0 {
            best = (p.rho[i] as f64, r);
        }
    }
    let exact = 1.1538 * (t_end * t_end).powf(0.25);
    println!("bins {bins} limiter {limiter}: steps {} updates {} ({:.1} full) wall {:.2}s drift {:.2e} rmax {:.4} exact {:.4} maxbins {}",
        sim.steps, sim.updates, sim.updates as f64 / p.len() as f64, wall.elapsed().as_secs_f64(),
        (d.total - d0.total) / d0.total, best.1, exact, maxbins);
    println!(
        "exact {:.4}",
        Sedov::new(2, 5.0 / 3.0, 1.0, 1.0)
            .unwrap()
            .shock_radius(t_end)
            .unwrap()
    );
}
