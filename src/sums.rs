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
        -v
    } else {
        v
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
}
