//! Measuring runs against the exact solutions: the Sedov blast's radial
//! density profile and its peak, and the periodic Sod tube's exact states.

use simd_sph::exact::riemann::{RiemannSolution, State};

/// Mean density in radial bins of width `dr` out to `r_max` (2D, centred
/// on the origin).
pub fn radial_profile(pos: &[Vec<f64>; 2], rho: &[f64], dr: f64, r_max: f64) -> Vec<f64> {
    let bins = (r_max / dr) as usize;
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for i in 0..rho.len() {
        let r = (pos[0][i] * pos[0][i] + pos[1][i] * pos[1][i]).sqrt();
        let b = (r / dr) as usize;
        if b < bins {
            sum[b] += rho[i];
            count[b] += 1;
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(&s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
        .collect()
}

/// Radius of the density peak: the largest bin, refined by the vertex of
/// the parabola through it and its two neighbours. Returns (radius, peak).
pub fn peak(profile: &[f64], dr: f64) -> (f64, f64) {
    let (k, &top) = profile
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    let centre = |b: f64| (b + 0.5) * dr;
    if k == 0 || k + 1 >= profile.len() {
        return (centre(k as f64), top);
    }
    let (l, m, r) = (profile[k - 1], profile[k], profile[k + 1]);
    let denom = l - 2.0 * m + r;
    let shift = if denom < 0.0 {
        0.5 * (l - r) / denom
    } else {
        0.0
    };
    (centre(k as f64 + shift.clamp(-0.5, 0.5)), top)
}

/// The exact solution in the whole periodic tube [-1, 1) of
/// `ic::shock_tube`: the Riemann problem (left | right) at x = 0 for
/// |x| < 1/2, the mirrored one (right | left) at x = +-1 beyond.
pub struct Tube {
    left: State,
    right: State,
    /// The problem at x = 0.
    pub centre: RiemannSolution,
    /// The mirrored problem at x = +-1.
    pub ends: RiemannSolution,
}

impl Tube {
    pub fn new(left: State, right: State, gamma: f64) -> Self {
        Tube {
            left,
            right,
            centre: RiemannSolution::new(left, right, gamma).unwrap(),
            ends: RiemannSolution::new(right, left, gamma).unwrap(),
        }
    }

    pub fn at(&self, x: f64, t: f64) -> State {
        if x.abs() < 0.5 {
            self.centre.sample(x, 0.0, t).unwrap()
        } else if x > 0.0 {
            self.ends.sample(x, 1.0, t).unwrap()
        } else {
            self.ends.sample(x, -1.0, t).unwrap()
        }
    }

    /// The undisturbed state at x if the whole interval [x - w, x + w] is
    /// still untouched by any wave at time t.
    pub fn quiet(&self, x: f64, w: f64, t: f64) -> Option<State> {
        [self.left, self.right]
            .into_iter()
            .find(|&s| [x - w, x, x + w].iter().all(|&y| self.at(y, t) == s))
    }
}
