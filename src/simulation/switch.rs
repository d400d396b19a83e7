//! The viscosity switches: the Balsara factor and the time-dependent
//! alpha (Morris and Monaghan 1997, or Cullen and Dehnen 2010), computed
//! per updated particle from the flow the density pass measured. A model
//! of its own, used by the force computation (`calc_forces`).

use rayon::prelude::*;

use super::pool::in_pool;
use super::{Simulation, MIN_LEN};
use crate::config::{AlphaSource, Config};
use crate::real::Real;

impl<T: Real, const D: usize> Simulation<T, D> {
    /// The viscosity switches of the updated particles: their alpha (the
    /// time-dependent viscosity, advanced over their step: `dt`, or with
    /// bins the step that ends now), div v and strength.
    pub(super) fn update_strength(&mut self, dt: f64) {
        let switch = Switch::of(&self.config, dt);
        let (p, out) = (&self.particles, &self.density_out);
        let block = self.block;
        let list = &self.updating;
        // The refreshed neighbours (bins) take their strength now, with
        // their alpha as it is (a step of 0: no time-dependent growth).
        let ring: &[u32] = if self.partial { &self.ring } else { &[] };
        let updated = list.len();
        in_pool(&self.pool, || {
            list.par_iter()
                .chain(ring.par_iter())
                .enumerate()
                .with_min_len(MIN_LEN)
                .map(|(j, &i)| {
                    let i = i as usize;
                    let rho = p.rho[i].to_f64();
                    let div = -out[3][i].to_f64() / rho;
                    let curl = (4..out.len())
                        .map(|k| out[k][i].to_f64().powi(2))
                        .sum::<f64>()
                        .sqrt()
                        / rho;
                    let flow = Flow {
                        div,
                        div_prev: p.div_v[i].to_f64(),
                        curl,
                        c: p.sound_speed[i].to_f64(),
                        h: p.h[i].to_f64(),
                    };
                    let step = match block {
                        _ if j >= updated => 0.0,
                        Some(b) => (p.step_end[i] - p.step_begin[i]) as f64 * b.tick_len(),
                        None => switch.dt,
                    };
                    let (a, f) = switch.apply(p.alpha[i].to_f64(), &flow, step);
                    let alpha = if switch.alpha_min.is_some() {
                        T::from_f64(a)
                    } else {
                        p.alpha[i]
                    };
                    (alpha, T::from_f64(div), T::from_f64(a * f))
                })
                .collect_into_vec(&mut self.switched)
        });
        let p = &mut self.particles;
        for (&i, &(alpha, div, strength)) in self.updating.iter().zip(&self.switched) {
            let i = i as usize;
            p.alpha[i] = alpha;
            p.div_v[i] = div;
            p.strength[i] = strength;
        }
        for (&i, &(_, _, strength)) in ring.iter().zip(&self.switched[updated..]) {
            p.strength[i as usize] = strength;
        }
    }
}

/// The viscosity switches of one step: the Balsara factor and the
/// time-dependent alpha (Morris and Monaghan 1997, or Cullen and Dehnen
/// 2010).
struct Switch {
    balsara: bool,
    alpha_min: Option<f64>,
    alpha_max: f64,
    source: AlphaSource,
    dt: f64,
}

/// One particle's flow: div v now and at the last step, |curl v|, c, h.
struct Flow {
    div: f64,
    div_prev: f64,
    curl: f64,
    c: f64,
    h: f64,
}

/// Relaxation rate of the time-dependent alpha: 1/tau = DECAY c / h, h the
/// support radius, so alpha falls back over about five support-crossing
/// times of sound (Morris and Monaghan 1997 take tau = h' / (0.1..0.2 c)
/// with their h' = h / 2, i.e. DECAY = 0.2..0.4).
const ALPHA_DECAY: f64 = 0.2;

impl Switch {
    fn of(config: &Config, dt: f64) -> Self {
        Switch {
            balsara: config.balsara,
            alpha_min: config.alpha_min,
            alpha_max: config.alpha,
            source: config.alpha_source,
            dt,
        }
    }

    /// The particle's new alpha and its Balsara factor f (1 when off).
    /// Morris and Monaghan: d alpha/dt = -(alpha - alpha_min)/tau +
    /// S (alpha_max - alpha), S = f max(0, -div v), implicitly over dt
    /// (stable for any dt). Cullen and Dehnen: alpha = max(alpha_loc, the
    /// old alpha relaxed towards alpha_loc over tau) with alpha_loc =
    /// alpha_max h^2 A / (h^2 A + c^2), A = f max(0, -d(div v)/dt).
    fn apply(&self, alpha: f64, flow: &Flow, dt: f64) -> (f64, f64) {
        let c_over_h = flow.c / flow.h;
        let f = if self.balsara {
            let denom = flow.div.abs() + flow.curl + 1e-4 * c_over_h;
            if denom > 0.0 {
                flow.div.abs() / denom
            } else {
                1.0
            }
        } else {
            1.0
        };
        let Some(alpha_min) = self.alpha_min else {
            return (self.alpha_max, f);
        };
        let rate = ALPHA_DECAY * c_over_h;
        let a = match self.source {
            AlphaSource::Compression => {
                let source = f * (-flow.div).max(0.0);
                (alpha + dt * (alpha_min * rate + source * self.alpha_max))
                    / (1.0 + dt * (rate + source))
            }
            AlphaSource::CompressionRate => {
                let ddiv = if dt > 0.0 {
                    (flow.div - flow.div_prev) / dt
                } else {
                    0.0
                };
                let h2a = flow.h * flow.h * f * (-ddiv).max(0.0);
                let denom = h2a + flow.c * flow.c;
                let local = if denom > 0.0 {
                    self.alpha_max * h2a / denom
                } else {
                    0.0
                };
                if alpha <= local {
                    local
                } else {
                    local + (alpha - local) * (-dt * rate).exp()
                }
            }
        };
        (a.clamp(alpha_min, self.alpha_max), f)
    }
}
