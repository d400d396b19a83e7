//! Sums whose bits do not depend on the order of their terms: each term
//! is turned into an integer multiple of one power of two (chosen from the
//! largest term, 93 bits below it), and integers add exactly in any order.
//! The diagnostics are summed so, in one process and over ranks alike.

/// Headroom above the largest term, in bits: room for 2^33 terms.
const HEADROOM: i32 = 33;

/// The exponent of the unit in which terms up to `max_abs` are summed:
/// the largest term is below 2^(e + 126 - HEADROOM).
pub fn unit_exponent(max_abs: f64) -> i32 {
    let e = if max_abs > 0.0 && max_abs.is_finite() {
        max_abs.log2().floor() as i32 + 1
    } else {
        0
    };
    e + HEADROOM - 126
}

/// `x` in units of 2^e, truncated toward zero (what lies below the unit is
/// dropped; the same for a term whichever order it is summed in). From
/// the bits: the 53-bit significand shifted into place, no float-to-i128
/// library call. `x` must be below 2^(e + 126) in magnitude.
#[inline]
pub fn to_fixed(x: f64, e: i32) -> i128 {
    let bits = x.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32;
    if exp == 0 {
        // Zero or subnormal: below any unit the sums use.
        return 0;
    }
    let m = ((bits & ((1u64 << 52) - 1)) | (1u64 << 52)) as i128;
    // x = m 2^(exp - 1075) = (m 2^(exp - 1075 - e)) units.
    let shift = exp - 1075 - e;
    let v = if shift >= 0 {
        m << shift.min(126)
    } else if shift > -64 {
        m >> -shift
    } else {
        0
    };
    if bits >> 63 == 1 {
        v.wrapping_neg()
    } else {
        v
    }
}

/// A sum of terms in units of 2^e, each truncated toward zero as by
/// [`to_fixed`], with the same integer result in any order, formed mostly
/// in float arithmetic: a term scaled to q = x 2^-e (exact, a power-of-two
/// scaling; |q| < 2^93) splits exactly into two integers below 2^47, the
/// parts of q at 2^47 and 1 (the remainder is exact: below 2^47 and a
/// multiple of q's last place, which is at most 2^40); f64 sums of at
/// most 64 such integers are below 2^53, exact, so they are moved into an
/// i128 every [`FLUSH`] terms. No variable 128-bit shifts and no
/// saturating float-to-int casts per term: a multiply, two truncations
/// and a fused subtraction per four terms and part. Where 2^-e is not a
/// normal number, terms go through [`to_fixed`] itself.
#[derive(Debug, Clone, Copy)]
pub struct FixedSum {
    e: i32,
    /// 2^-e when the float path applies.
    scale: Option<f64>,
    parts: [f64; 2],
    /// The same parts, four terms at a time ([`FixedSum::add_lanes`]).
    lanes: LaneParts,
    pending: u32,
    total: i128,
}

/// Terms per move of the float parts into the integer total (a part is
/// below 2^47: 64 of them sum exactly).
pub const FLUSH: u32 = 64;

const P47: f64 = (1u64 << 47) as f64;

/// The lanes the float path adds terms in: the widest f64 lanes of the
/// build target (8 with AVX-512, else 4), so a pass over the particles
/// takes half the instructions where the registers allow.
pub type SumLanes = crate::lanes::F64Lanes;

/// Terms per [`SumLanes`] value.
pub const SUM_LANES: usize = <SumLanes as crate::real::Num>::LANES;

/// A term in units, q, as its two integer parts at 2^47 and 1 (see
/// [`FixedSum`]), for one value or four lanes (`splat` a constant,
/// `trunc` toward zero).
#[inline(always)]
fn split<V>(q: V, splat: impl Fn(f64) -> V, trunc: impl Fn(V) -> V) -> [V; 2]
where
    V: Copy + std::ops::Mul<Output = V> + std::ops::Sub<Output = V>,
{
    let a = trunc(q * splat(1.0 / P47));
    let b = trunc(q - a * splat(P47));
    [a, b]
}

impl FixedSum {
    /// An empty sum in units of 2^e (from [`unit_exponent`]).
    pub fn new(e: i32) -> Self {
        let scale = (-1000..=1000).contains(&e).then(|| pow2(-e));
        FixedSum {
            e,
            scale,
            parts: [0.0; 2],
            lanes: LaneParts::ZERO,
            pending: 0,
            total: 0,
        }
    }

    /// Adds the terms of `x`, as one [`FixedSum::add`] each: in lanes
    /// when every term takes the float path.
    #[inline(always)]
    pub fn add_lanes(&mut self, x: SumLanes) {
        match self.scale {
            Some(scale) if x.is_finite().all() => {
                self.lanes.add(x, scale);
                self.pending += SUM_LANES as u32;
                if self.pending >= FLUSH {
                    self.flush();
                }
            }
            _ => {
                for t in x.to_array() {
                    self.add(t);
                }
            }
        }
    }

    /// Adds `x` (below 2^(e + 126 - HEADROOM) in magnitude).
    #[inline(always)]
    pub fn add(&mut self, x: f64) {
        match self.scale {
            Some(scale) if x.is_finite() => {
                let parts = split(x * scale, |c| c, f64::trunc);
                for (s, p) in self.parts.iter_mut().zip(parts) {
                    *s += p;
                }
                self.pending += 1;
                if self.pending >= FLUSH {
                    self.flush();
                }
            }
            _ => self.total = self.total.wrapping_add(to_fixed(x, self.e)),
        }
    }

    /// 2^-e, when the terms can take the float path (see [`LaneParts`]).
    pub fn scale(&self) -> Option<f64> {
        self.scale
    }

    /// Adds the parts [`LaneParts::add`] made of at most [`FLUSH`] terms
    /// in this sum's unit (with its [`FixedSum::scale`]). The same
    /// integers as [`FixedSum::add_lanes`] of those terms, when they are
    /// finite; else some integer, as for a sum whose terms are not all
    /// finite.
    #[inline(always)]
    pub fn absorb(&mut self, l: LaneParts) {
        let [high, low] = l.parts.map(|p| p.reduce_add() as i64 as i128);
        self.total = self.total.wrapping_add((high << 47) + low);
    }

    fn flush(&mut self) {
        // Each part is a sum of integers below 2^47, at most FLUSH of them
        // in all: below 2^53, exact (and so is this sum of the lanes').
        let mut sums = [0i128; 2];
        for ((s, p), l) in sums.iter_mut().zip(self.parts).zip(self.lanes.parts) {
            *s = p as i64 as i128 + l.reduce_add() as i64 as i128;
        }
        self.lanes = LaneParts::ZERO;
        let part = (sums[0] << 47) + sums[1];
        // Wrapping: exact for terms in range (the sums' bound), and no
        // panic for a sum in a unit too small, which is then not used.
        self.total = self.total.wrapping_add(part);
        self.parts = [0.0; 2];
        self.pending = 0;
    }

    /// The sum with `other` (the same unit).
    pub fn merge(mut self, mut other: FixedSum) -> FixedSum {
        debug_assert_eq!(self.e, other.e);
        self.flush();
        other.flush();
        self.total = self.total.wrapping_add(other.total);
        self
    }

    /// The integer sum, in units of 2^e.
    pub fn fixed(mut self) -> i128 {
        self.flush();
        self.total
    }
}

/// The parts of up to [`FLUSH`] terms, [`SUM_LANES`] at a time, kept in two
/// registers: a loop that fills one per slot and hands it to
/// [`FixedSum::absorb`] keeps its sums out of memory and takes no branch
/// per term.
#[derive(Debug, Clone, Copy)]
pub struct LaneParts {
    parts: [SumLanes; 2],
}

impl LaneParts {
    /// No terms.
    pub const ZERO: LaneParts = LaneParts {
        parts: [SumLanes::ZERO; 2],
    };

    /// Adds the terms of `x`, scaled by `scale` (the sum's
    /// [`FixedSum::scale`]).
    #[inline(always)]
    pub fn add(&mut self, x: SumLanes, scale: f64) {
        let parts = split(x * SumLanes::splat(scale), SumLanes::splat, SumLanes::trunc);
        for (l, p) in self.parts.iter_mut().zip(parts) {
            *l += p;
        }
    }

    /// Zero in every lane while the parts are finite, NaN where one is not
    /// (a term that was not finite, or too large for the unit, makes it so).
    #[inline(always)]
    pub fn zeroed(&self) -> SumLanes {
        let z = SumLanes::splat(0.0);
        self.parts[0] * z + self.parts[1] * z
    }
}

/// A fixed-point sum back as a number (one rounding).
pub fn from_fixed(s: i128, e: i32) -> f64 {
    s as f64 * pow2(e)
}

/// 2^k for the exponents of f64 and past them (as a product of two, so
/// neither factor overflows).
fn pow2(k: i32) -> f64 {
    let half = k / 2;
    2f64.powi(half) * 2f64.powi(k - half)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sum_does_not_depend_on_the_order_and_is_close_to_exact() {
        let terms: Vec<f64> = (0..10_000)
            .map(|i| ((i as f64) * 0.7).sin() * 10f64.powi(i % 7 - 3))
            .collect();
        let max = terms.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let e = unit_exponent(max);
        let fwd: i128 = terms.iter().map(|&x| to_fixed(x, e)).sum();
        let back: i128 = terms.iter().rev().map(|&x| to_fixed(x, e)).sum();
        assert_eq!(fwd, back);
        // Against a compensated (Kahan-Babuska) sum.
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for &x in &terms {
            let t = s + x;
            c += if s.abs() >= x.abs() {
                (s - t) + x
            } else {
                (x - t) + s
            };
            s = t;
        }
        let exact = s + c;
        assert!((from_fixed(fwd, e) - exact).abs() <= 1e-15 * exact.abs().max(max));
    }

    /// Pseudo-random terms from `seed` (xorshift): `term(max, spread)` has
    /// either sign, a random significand and a magnitude between max / 2
    /// and 2^-spread of that.
    fn random_terms(seed: u64) -> impl FnMut(f64, i32) -> f64 {
        let mut x = seed;
        move |max, spread| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mant = 1.0 + (x >> 12) as f64 / (1u64 << 52) as f64;
            let shift = (x % (spread as u64 + 1)) as i32;
            let sign = if x & 1 == 1 { -1.0 } else { 1.0 };
            sign * max * mant / 2.0 * 2f64.powi(-shift)
        }
    }

    /// Lane parts of FLUSH terms at a time, absorbed, give the integers
    /// of the bit path, for units from the terms' own maximum and far
    /// above it, with a sum that already holds terms of its own.
    #[test]
    fn lane_parts_give_the_integers_of_the_bit_path() {
        let mut term = random_terms(0x2545f4914f6cdd1d);
        for max_exp in [-300, -20, 0, 7, 40, 300] {
            for spread in [0, 60, 200] {
                let max = 2f64.powi(max_exp) * 1.37;
                let e = unit_exponent(max * 2f64.powi(spread / 4));
                let mut sum = FixedSum::new(e);
                let scale = sum.scale().expect("a unit with a float path");
                sum.add(max / 7.0);
                let mut want = to_fixed(max / 7.0, e);
                for _ in 0..5 {
                    let mut parts = LaneParts::ZERO;
                    for _ in 0..FLUSH as usize / SUM_LANES {
                        let ts: [f64; SUM_LANES] = std::array::from_fn(|_| term(max, spread));
                        want += ts.iter().map(|&t| to_fixed(t, e)).sum::<i128>();
                        parts.add(SumLanes::new(ts), scale);
                    }
                    sum.absorb(parts);
                }
                assert_eq!(sum.fixed(), want, "unit 2^{e}");
            }
        }
    }

    #[test]
    fn the_float_path_gives_the_integers_of_the_bit_path() {
        // Terms over many magnitudes and both signs, against units from
        // their own maximum and from maxima far above them; one term at a
        // time and all of them, across the flushes.
        let mut term = random_terms(0x9e3779b97f4a7c15);
        for max_exp in [-1030, -300, -60, -20, -1, 0, 1, 7, 40, 300, 1000] {
            let max = 2f64.powi(max_exp) * 1.37;
            for spread in [0, 10, 60, 100, 200] {
                let top = max * 2f64.powi(spread / 4);
                if !top.is_finite() {
                    continue;
                }
                let e = unit_exponent(top);
                let mut all = FixedSum::new(e);
                let mut want = 0i128;
                let count = if max_exp == 0 {
                    FLUSH as usize + 5000
                } else {
                    3000
                };
                for j in 0..count {
                    let t = term(max, spread);
                    want += to_fixed(t, e);
                    // Every fourth term with others in lanes.
                    if j % 4 == 0 {
                        let ts: [f64; SUM_LANES] = std::array::from_fn(|k| match k % 4 {
                            0 => t / (1.0 + k as f64),
                            1 => -t / 3.0,
                            2 => t * 0.75,
                            _ => -t,
                        });
                        all.add_lanes(SumLanes::new(ts));
                        want += ts[1..].iter().map(|&x| to_fixed(x, e)).sum::<i128>();
                    } else {
                        all.add(t);
                    }
                    if j < 3000 {
                        let mut one = FixedSum::new(e);
                        one.add(t);
                        assert_eq!(one.fixed(), to_fixed(t, e), "term {t:e}, unit 2^{e}");
                    }
                }
                for t in [0.0, -0.0, f64::MIN_POSITIVE, -f64::MIN_POSITIVE / 3.0] {
                    let mut one = FixedSum::new(e);
                    one.add(t);
                    assert_eq!(one.fixed(), to_fixed(t, e), "term {t:e}, unit 2^{e}");
                }
                let (mut left, mut right) = (FixedSum::new(e), FixedSum::new(e));
                left.add(max);
                right.add(-max / 3.0);
                assert_eq!(
                    left.merge(right).fixed(),
                    to_fixed(max, e) + to_fixed(-max / 3.0, e)
                );
                assert_eq!(all.fixed(), want, "unit 2^{e}");
            }
        }
    }
}
