//! A numerically stable quadratic solver.
//!
//! `a t² + 2 b t + c = 0` (note the half coefficient `b`). The discriminant
//! `b² − a c` is computed with Kahan's fused-multiply-add correction, so it
//! is accurate even when the two products nearly cancel (near-tangent rays),
//! and the roots avoid cancellation by computing the larger one first:
//! `q = −(b + sign(b)·√disc)`, `t = q / a` and `t = c / q`.

/// `b² − a c`, accurate to a few ulps even under cancellation (Kahan).
#[must_use]
#[inline]
pub fn discriminant(a: f64, b: f64, c: f64) -> f64 {
    let w = a * c;
    let e = (-a).mul_add(c, w); // the rounding error of w, exactly
    let f = b.mul_add(b, -w);
    f + e
}

/// The real roots of `a t² + 2 b t + c = 0`, ascending, when `a != 0` and the
/// discriminant is not negative.
#[must_use]
#[inline]
pub fn roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = discriminant(a, b, c);
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    let q = -(b + disc.sqrt().copysign(b));
    if q == 0.0 {
        // b = 0 and disc = 0, so c = 0: a double root at 0.
        return Some((0.0, 0.0));
    }
    let (x, y) = (q / a, c / q);
    Some(if x <= y { (x, y) } else { (y, x) })
}

/// The naive textbook roots `(−b ± √(b² − a c)) / a`, kept only to measure
/// what the stable form gains.
#[must_use]
pub fn naive_roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - a * c;
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (x, y) = ((-b - s) / a, (-b + s) / a);
    Some(if x <= y { (x, y) } else { (y, x) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cancellation_free_small_root() {
        // t² − 2e8 t + 1 = 0 has roots ≈ 1e-8 and 2e8: the naive form loses
        // the small one entirely.
        let (lo, hi) = roots(1.0, -1e8, 1.0).unwrap();
        assert!((lo - 5e-9).abs() / 5e-9 < 1e-15, "{lo}");
        assert!((hi - 2e8).abs() / 2e8 < 1e-15);
        let (nlo, _) = naive_roots(1.0, -1e8, 1.0).unwrap();
        assert!((nlo - 5e-9).abs() / 5e-9 > 1e-3, "naive form should cancel: {nlo}");
    }

    #[test]
    fn discriminant_is_exact_for_representable_products() {
        // b² − ac with b² and ac equal up to the last bits.
        let b = 1.0 + f64::EPSILON;
        let d = discriminant(1.0, b, 1.0 + 2.0 * f64::EPSILON);
        assert_eq!(d, f64::EPSILON * f64::EPSILON);
    }
}
