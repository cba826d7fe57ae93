//! Real roots of polynomials up to degree 4 on an interval, isolated
//! through the roots of the derivative.
//!
//! Between two consecutive real roots of `p'` the polynomial is monotonic,
//! so it has a root there exactly when it changes sign; the derivative's
//! roots come the same way from its own derivative, down to the quadratic,
//! which [`super::quadratic`] solves without cancellation. Each bracketed
//! root is then refined by [`refine`], a safeguarded Newton iteration that
//! falls back to bisection, so it converges for any bracket: no closed form
//! (Ferrari's resolvent cubic loses half the digits near double roots) and
//! no root is ever lost or duplicated by rounding in a discriminant.
//!
//! The caller may refine the brackets on a better-conditioned function
//! than the expanded polynomial (the torus does, on its distance function).

use smallvec::SmallVec;

use super::quadratic;

/// A real root and the direction the polynomial crosses zero there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    /// Where.
    pub x: f64,
    /// Whether the polynomial goes from negative to non-negative there.
    pub rising: bool,
}

/// Up to four roots, inline.
pub type Roots = SmallVec<[Root; 4]>;

/// The most iterations [`refine`] takes. Bisection alone halves a bracket
/// of width 4 to below 10⁻²⁹ in 100 steps; Newton, which it guards, needs
/// about five for a simple root.
const MAX_STEPS: usize = 100;

/// `p(x)` and `p'(x)` for `p = c[0] + c[1] x + c[2] x² + …`, by Horner's rule.
#[must_use]
#[inline]
pub fn eval(c: &[f64], x: f64) -> (f64, f64) {
    let (mut p, mut dp) = (0.0f64, 0.0f64);
    // Plain products: `mul_add` is a library call on targets without FMA.
    for &a in c.iter().rev() {
        dp = dp * x + p;
        p = p * x + a;
    }
    (p, dp)
}

/// A root of `f` (which returns the value and the derivative) between `a`
/// and `b`, where `f` changes sign (zero counts as positive); `fa` and
/// `fb` are `f(a)` and `f(b)`. It starts from the secant's root and takes
/// Newton steps are taken while they stay inside the shrinking
/// bracket and at least halve the step before last (as in Numerical
/// Recipes' `rtsafe`); otherwise the bracket is bisected. It stops when a
/// Newton step is at most `tol` (f's own rounding then decides the rest),
/// or the bracket holds no float between its ends.
#[must_use]
pub fn refine(f: impl Fn(f64) -> (f64, f64), (a, fa): (f64, f64), (b, fb): (f64, f64), tol: f64) -> f64 {
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    let (mut neg, mut pos) = if fa < 0.0 { (a, b) } else { (b, a) };
    let secant = a + (b - a) * (fa / (fa - fb));
    let mut x = if secant > lo && secant < hi { secant } else { 0.5 * (lo + hi) };
    let (mut step, mut last) = (hi - lo, hi - lo);
    for _ in 0..MAX_STEPS {
        let (fx, dfx) = f(x);
        if fx == 0.0 {
            break;
        }
        if fx < 0.0 {
            neg = x;
        } else {
            pos = x;
        }
        let (l, h) = if neg < pos { (neg, pos) } else { (pos, neg) };
        let newton = x - fx / dfx;
        let inside = newton > l && newton < h;
        if inside && (newton - x).abs() <= tol {
            return newton;
        }
        let next = if inside && (newton - x).abs() <= 0.5 * last { newton } else { 0.5 * (l + h) };
        if !(next > l && next < h) {
            break;
        }
        (last, step) = (step, (next - x).abs());
        x = next;
    }
    x
}

/// Newton steps this small, in ulps of the larger end of the interval,
/// end [`real_roots`]' refinement: below it the polynomial's own rounding
/// decides.
const STOP_ULPS: f64 = 2.0;

/// The real roots of `p = c[0] + c[1] x + … + c[n] xⁿ` (`n <= 4`, `c[n] != 0`)
/// in `[lo, hi]` where `p` changes sign, ascending (above degree 2, each
/// refined on `p`).
/// A root where `p` only touches zero (even multiplicity) is not one.
#[must_use]
pub fn real_roots(c: &[f64], lo: f64, hi: f64) -> Roots {
    let mut out = Roots::new();
    let n = c.len().saturating_sub(1);
    if n == 0 || !(lo <= hi) {
        return out;
    }
    if n == 1 {
        let x = -c[0] / c[1];
        if lo <= x && x <= hi {
            out.push(Root { x, rising: c[1] > 0.0 });
        }
        return out;
    }
    if n == 2 {
        // Closed form, without cancellation (half-coefficient form).
        if let Some((x0, x1)) = quadratic::roots(c[2], 0.5 * c[1], c[0])
            && x0 < x1
        {
            for (x, rising) in [(x0, c[2] < 0.0), (x1, c[2] > 0.0)] {
                if lo <= x && x <= hi {
                    out.push(Root { x, rising });
                }
            }
        }
        return out;
    }
    let mut nodes: SmallVec<[f64; 5]> = SmallVec::new();
    nodes.push(lo);
    let mut d = [0.0; 4];
    for i in 1..=n {
        d[i - 1] = i as f64 * c[i];
    }
    nodes.extend(real_roots(&d[..n], lo, hi).iter().map(|r| r.x).filter(|&x| lo < x && x < hi));
    nodes.push(hi);
    let p = |x: f64| eval(c, x);
    let tol = STOP_ULPS * f64::EPSILON * lo.abs().max(hi.abs());
    let mut prev = (lo, p(lo).0);
    for &b in &nodes[1..] {
        let pb = p(b).0;
        let (a, pa) = prev;
        if (pa < 0.0) != (pb < 0.0) {
            out.push(Root { x: refine(p, (a, pa), (b, pb), tol), rising: pa < 0.0 });
        }
        prev = (b, pb);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use twofloat::TwoFloat;

    /// `p(x)` and `p'(x)` in double-double arithmetic.
    fn eval_dd(c: &[f64], x: TwoFloat) -> (TwoFloat, TwoFloat) {
        let (mut p, mut dp) = (TwoFloat::from(0.0), TwoFloat::from(0.0));
        for &a in c.iter().rev() {
            dp = dp * x + p;
            p = p * x + TwoFloat::from(a);
        }
        (p, dp)
    }

    /// The root of the exact polynomial with these (f64) coefficients
    /// nearest `x`, by Newton's method in double-double arithmetic.
    fn reference_root(c: &[f64], x: f64) -> f64 {
        let mut r = TwoFloat::from(x);
        for _ in 0..60 {
            let (p, dp) = eval_dd(c, r);
            if dp == TwoFloat::from(0.0) {
                break;
            }
            r -= p / dp;
        }
        r.hi() + r.lo()
    }

    /// Multiplies out `Π (x − roots[i])`, lowest coefficient first.
    fn from_roots(roots: &[f64]) -> Vec<f64> {
        let mut c = vec![1.0];
        for &r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (i, &a) in c.iter().enumerate() {
                next[i + 1] += a;
                next[i] -= r * a;
            }
            c = next;
        }
        c
    }

    #[test]
    fn roots_of_products_are_found_in_order() {
        let c = from_roots(&[-1.5, -0.25, 0.5, 2.0]);
        let r = real_roots(&c, -3.0, 3.0);
        let xs: Vec<f64> = r.iter().map(|r| r.x).collect();
        for (x, want) in xs.iter().zip([-1.5, -0.25, 0.5, 2.0]) {
            assert!((x - want).abs() <= 4.0 * f64::EPSILON, "{xs:?}");
        }
        assert_eq!(r.iter().map(|r| r.rising).collect::<Vec<_>>(), [false, true, false, true]);
        // Only the roots inside the interval.
        assert_eq!(real_roots(&c, 0.0, 1.0).len(), 1);
        // (x² + 1)(x² + 4) has no real roots.
        assert!(real_roots(&[4.0, 0.0, 5.0, 0.0, 1.0], -10.0, 10.0).is_empty());
        // A cubic and a quadratic.
        let cubic = from_roots(&[-1.0, 0.0, 3.0]);
        assert_eq!(real_roots(&cubic, -5.0, 5.0).iter().map(|r| r.x).collect::<Vec<_>>(), [-1.0, 0.0, 3.0]);
        assert_eq!(
            real_roots(&[-4.0, 0.0, 1.0], -5.0, 5.0).iter().map(|r| r.x).collect::<Vec<_>>(),
            [-2.0, 2.0]
        );
    }

    #[test]
    fn clustered_roots_are_separated() {
        // Two roots 1e-6 apart: the closed form's discriminant would have
        // to resolve 1e-12 against 1.
        let c = from_roots(&[-0.7, 0.3, 0.3 + 1e-6, 1.1]);
        let r = real_roots(&c, -2.0, 2.0);
        assert_eq!(r.len(), 4, "{r:?}");
        for root in &r {
            let want = reference_root(&c, root.x);
            assert!((root.x - want).abs() <= 1e-9, "{} vs {want}", root.x);
        }
    }

    /// Random quartics with four real roots in [-2, 2]: every root is found,
    /// within a few ulps of the double-double root of the same (rounded)
    /// coefficients, scaled by the root's conditioning. Reports the worst.
    #[test]
    fn roots_match_a_double_double_reference() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut worst_ulps: f64 = 0.0;
        let mut worst_raw: f64 = 0.0;
        for _ in 0..20_000 {
            let mut roots: Vec<f64> = (0..4).map(|_| 4.0 * rng.unit() - 2.0).collect();
            roots.sort_by(f64::total_cmp);
            if roots.windows(2).any(|w| w[1] - w[0] < 1e-3) {
                continue;
            }
            let c = from_roots(&roots);
            let got = real_roots(&c, -3.0, 3.0);
            assert_eq!(got.len(), 4, "{roots:?}: {got:?}");
            for g in &got {
                let want = reference_root(&c, g.x);
                let err = (g.x - want).abs();
                // Forward error over the evaluation error's bound: the
                // rounding of Horner's rule, Σ|c_i||x|^i ε, divided by |p'|.
                let (_, dp) = eval(&c, want);
                let scale: f64 = c.iter().enumerate().map(|(i, a)| a.abs() * want.abs().powi(i as i32)).sum();
                let ulps = err * dp.abs() / (scale * f64::EPSILON);
                worst_ulps = worst_ulps.max(ulps);
                worst_raw = worst_raw.max(err / (f64::EPSILON * want.abs().max(1.0)));
            }
        }
        println!("worst root error: {worst_ulps:.2} ulps of the evaluation bound, {worst_raw:.1} ulps raw");
        assert!(worst_ulps <= 4.0, "worst {worst_ulps} ulps");
    }
}
