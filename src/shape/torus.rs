//! The ring torus `(√(x² + y²) − R)² + z² <= r²` about +z, `0 < r < R`.

use glam::DVec3;
use smallvec::SmallVec;

use super::quartic;
use super::{LocalSpan, Precision};
use crate::span::Part;

/// Newton steps on the distance this small (units of the major radius)
/// end a crossing's refinement: the distance itself is computed to a few
/// ulps of 1, so smaller steps would only follow its rounding.
const STOP: f64 = 2.0 * f64::EPSILON;

/// The signed distance from `p` to the torus surface of tube radius `r`
/// about the unit circle (units of the major radius), and its derivative
/// along the unit direction `u`. Exact to a few ulps near the surface, so
/// it decides signs and refines roots where the expanded quartic, which
/// sums terms of size 1 to a value near 0, would not.
#[inline]
fn distance(p: DVec3, u: DVec3, r: f64) -> (f64, f64) {
    // |p| <= 3 here: no overflow or underflow to guard against.
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let e = rho - 1.0;
    let dist = (e * e + p.z * p.z).sqrt();
    let drho = if rho > 0.0 { (p.x * u.x + p.y * u.y) / rho } else { 0.0 };
    let slope = if dist > 0.0 { (e * drho + p.z * u.z) / dist } else { 0.0 };
    (dist - r, slope)
}

/// The intervals (at most two) where `o + t d` is inside the torus, in
/// order.
///
/// The problem is scaled first: the direction to unit length and lengths
/// to units of `major`, so the ray is `p(s) = O + s u`, and the solver sees
/// numbers near 1 (the caller has moved `o` near the centre). Along it,
/// `f(s) = (|p|² + 1 − r²)² − 4 (p_x² + p_y²)`, a monic quartic, has the
/// sign of the distance to the surface; it can only vanish within the
/// sphere of radius `1 + r`, so the search runs over the chord of the
/// sphere of radius `1 + 2r`, whose ends are outside.
///
/// The roots of `f'` (by [`quartic::real_roots`]) split that chord into
/// pieces where `f` is monotonic. At each local minimum the ray is inside
/// when its distance to the surface is below `−noise`, at each local
/// maximum when it is below `+noise` and a neighbouring minimum is inside:
/// a ray that passes the surface within the noise of tangency (the top and
/// bottom circles, the equators, from inside or out) neither adds a chord
/// nor splits one. Each change of inside between two consecutive points
/// is a crossing, refined on the distance function by
/// [`quartic::refine`]; where the distance does not change sign there
/// (possible only within the noise), the point nearer the surface is the
/// crossing.
#[must_use]
pub fn spans(major: f64, minor: f64, o: DVec3, d: DVec3, prec: Precision) -> [Option<LocalSpan>; 2] {
    let none = [None, None];
    let len = d.length();
    if !(len > 0.0) || !o.is_finite() {
        return none;
    }
    let u = d / len;
    let inv = 1.0 / major;
    let (o, r, noise) = (o * inv, minor * inv, prec.noise * inv);
    // The ray's closest approach to the centre, squared.
    let b = o.dot(u);
    let oo = o.length_squared();
    let m2 = (oo - b * b).max(0.0);
    if m2 >= (1.0 + r) * (1.0 + r) {
        return none;
    }
    let wide = 1.0 + 2.0 * r;
    let half = (wide * wide - m2).sqrt();
    let (lo, hi) = (-b - half, -b + half);
    // |p|² + 1 − r² = s² + 2 b s + k; p_x² + p_y² = a2 s² + 2 a1 s + a0.
    let k = oo + (1.0 - r) * (1.0 + r);
    let a2 = u.x * u.x + u.y * u.y;
    let a1 = o.x * u.x + o.y * u.y;
    let c3 = 4.0 * b;
    let c2 = 4.0 * b * b + 2.0 * k - 4.0 * a2;
    let c1 = 4.0 * b * k - 8.0 * a1;
    let dist = |s: f64| distance(o + u * s, u, r);
    // The pieces: chord ends (outside) and the critical points of f.
    // (s, distance, is a minimum, inside)
    let mut pts: SmallVec<[(f64, f64, bool, bool); 5]> = SmallVec::new();
    pts.push((lo, dist(lo).0, false, false));
    for c in quartic::real_roots(&[c1, 2.0 * c2, 3.0 * c3, 4.0], lo, hi) {
        let h = dist(c.x).0;
        pts.push((c.x, h, c.rising, c.rising && h < -noise));
    }
    pts.push((hi, dist(hi).0, false, false));
    for i in 1..pts.len() - 1 {
        let (_, h, min, _) = pts[i];
        if !min {
            pts[i].3 = h < noise && (pts[i - 1].3 || pts[i + 1].3);
        }
    }
    let crossing = |(sa, ha): (f64, f64), (sb, hb): (f64, f64)| {
        if (ha < 0.0) != (hb < 0.0) {
            quartic::refine(dist, (sa, ha), (sb, hb), STOP)
        } else if ha.abs() <= hb.abs() {
            sa
        } else {
            sb
        }
    };
    let mut out = none;
    let (mut n, mut enter) = (0, None);
    for w in pts.windows(2) {
        let ((sa, ha, _, ia), (sb, hb, _, ib)) = (w[0], w[1]);
        if ia == ib {
            continue;
        }
        let s = crossing((sa, ha), (sb, hb));
        if ib {
            enter = Some(s);
        } else if let Some(s0) = enter.take()
            && n < 2
        {
            let t = |s: f64| s * major / len;
            out[n] = Some(LocalSpan { t0: t(s0), p0: Part::Torus, t1: t(s), p1: Part::Torus });
            n += 1;
        }
    }
    out
}

/// The outward normal (not normalized) at `p`: `p` minus the nearest point
/// of the tube's centre circle. On the axis, which a ring torus never
/// reaches, the axis direction is used.
#[must_use]
pub fn normal(major: f64, p: DVec3) -> DVec3 {
    let rho = p.x.hypot(p.y);
    if rho > 0.0 {
        let k = 1.0 - major / rho;
        DVec3::new(p.x * k, p.y * k, p.z)
    } else {
        DVec3::new(0.0, 0.0, p.z)
    }
}

/// The exact distance from `p` to the surface.
#[must_use]
pub fn surface_distance(major: f64, minor: f64, p: DVec3) -> f64 {
    ((p.x.hypot(p.y) - major).hypot(p.z) - minor).abs()
}

/// The point farthest along `v`: on the outer side of the tube, above the
/// centre-circle point farthest along `v`'s horizontal part. For `v`
/// along the axis (the top or bottom circle ties), the circle's centre.
#[must_use]
pub fn support(major: f64, minor: f64, v: DVec3) -> DVec3 {
    (glam::DVec2::new(v.x, v.y).normalize_or_zero() * major).extend(0.0) + v.normalize_or_zero() * minor
}

#[cfg(test)]
mod tests {
    use super::*;
    use twofloat::TwoFloat;

    fn ends(major: f64, minor: f64, o: DVec3, d: DVec3) -> Vec<(f64, f64)> {
        spans(major, minor, o, d, Precision::EXACT).into_iter().flatten().map(|s| (s.t0, s.t1)).collect()
    }

    #[test]
    fn closed_form_lines() {
        // Through the centre in the z = 0 plane: ends at ±(R ± r).
        let got = ends(2.0, 0.5, DVec3::ZERO, DVec3::X);
        assert_eq!(got.len(), 2);
        for ((a, b), (wa, wb)) in got.iter().zip([(-2.5, -1.5), (1.5, 2.5)]) {
            assert!((a - wa).abs() <= 4.0 * f64::EPSILON && (b - wb).abs() <= 4.0 * f64::EPSILON, "{got:?}");
        }
        // Along the axis: through the hole.
        assert!(ends(2.0, 0.5, DVec3::ZERO, DVec3::Z).is_empty());
        // Vertical through the tube's centre circle: z from −r to r; t
        // scales with 1/|d|.
        let got = ends(2.0, 0.5, DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 0.0, 2.0));
        assert_eq!(got.len(), 1);
        assert!((got[0].0 + 0.25).abs() <= 1e-15 && (got[0].1 - 0.25).abs() <= 1e-15, "{got:?}");
        // Far off: nothing.
        assert!(ends(2.0, 0.5, DVec3::new(0.0, 3.0, 0.0), DVec3::X).is_empty());
    }

    /// The torus quartic f(s) in double-double, for the scaled ray.
    fn quartic_dd(o: DVec3, u: DVec3, r: f64, s: TwoFloat) -> (TwoFloat, TwoFloat) {
        let tf = TwoFloat::from;
        let p = [tf(o.x) + s * tf(u.x), tf(o.y) + s * tf(u.y), tf(o.z) + s * tf(u.z)];
        let dp = [tf(u.x), tf(u.y), tf(u.z)];
        let pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        let q = pp + tf(1.0) - tf(r) * tf(r);
        let xy = p[0] * p[0] + p[1] * p[1];
        let dq = tf(2.0) * (p[0] * dp[0] + p[1] * dp[1] + p[2] * dp[2]);
        let dxy = tf(2.0) * (p[0] * dp[0] + p[1] * dp[1]);
        (q * q - tf(4.0) * xy, tf(2.0) * q * dq - tf(4.0) * dxy)
    }

    /// Random rays through a torus of R = 1: every span end lies within a
    /// few ulps (of the torus size, over the sine of the angle the ray
    /// meets the surface at) of the double-double root of the exact
    /// quartic for the same f64 ray. The worst is reported.
    #[test]
    fn span_ends_match_a_double_double_reference() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut unit = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut worst, mut worst_raw, mut ends_checked) = (0.0f64, 0.0f64, 0);
        for k in 0..20_000 {
            let r = [0.1, 0.3, 0.6, 0.9][k % 4];
            let u = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            let target = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5) * DVec3::new(3.0, 3.0, 2.0 * r);
            let o = target - u * target.dot(u);
            for span in spans(1.0, r, o, u, Precision::EXACT).into_iter().flatten() {
                for s in [span.t0, span.t1] {
                    let mut x = TwoFloat::from(s);
                    for _ in 0..40 {
                        let (f, df) = quartic_dd(o, u, r, x);
                        if df == TwoFloat::from(0.0) {
                            break;
                        }
                        x -= f / df;
                    }
                    let want = x.hi() + x.lo();
                    let err = (s - want).abs() / f64::EPSILON;
                    // How steeply the ray meets the surface: |d dist / ds|.
                    let slope = distance(o + u * want, u, r).1.abs();
                    worst = worst.max(err * slope);
                    worst_raw = worst_raw.max(err);
                    ends_checked += 1;
                }
            }
        }
        println!(
            "{ends_checked} span ends: worst {worst:.2} ulps times the crossing's sine, {worst_raw:.1} ulps raw"
        );
        assert!(ends_checked > 10_000);
        assert!(worst <= 8.0, "worst {worst} ulps");
    }

    /// Random lines through the torus's box, sampled densely: every point
    /// clearly inside (by the distance function) lies in a span, every point
    /// clearly outside in none.
    #[test]
    fn spans_cover_exactly_the_inside() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut unit = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..5_000 {
            let r = [0.1, 0.3, 0.6, 0.9][k % 4];
            let u = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            let target = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5) * DVec3::new(3.0, 3.0, 2.0 * r);
            let o = target - u * target.dot(u);
            let got: Vec<(f64, f64)> = ends(1.0, r, o, u);
            for i in 0..=4000 {
                let s = -3.0 + 6.0 * f64::from(i) / 4000.0;
                let h = distance(o + u * s, u, r).0;
                if h.abs() < 1e-9 {
                    continue;
                }
                let inside = got.iter().any(|&(a, b)| a <= s && s <= b);
                assert_eq!(inside, h < 0.0, "r {r} o {o} u {u} s {s} h {h}: {got:?}");
            }
        }
    }

    #[test]
    fn normal_and_support() {
        let n = normal(2.0, DVec3::new(2.5, 0.0, 0.0));
        assert!((n - DVec3::new(0.5, 0.0, 0.0)).length() <= 1e-15, "{n}");
        let n = normal(2.0, DVec3::new(0.0, 2.0, 0.5));
        assert!((n - DVec3::new(0.0, 0.0, 0.5)).length() <= 1e-15, "{n}");
        let v = DVec3::new(1.0, 1.0, 1.0);
        let p = support(2.0, 0.5, v);
        // On the surface, with its normal along v.
        assert!(surface_distance(2.0, 0.5, p) <= 1e-15);
        assert!(normal(2.0, p).normalize().dot(v.normalize()) >= 1.0 - 1e-15);
        assert_eq!(support(2.0, 0.5, DVec3::Z), DVec3::new(0.0, 0.0, 0.5));
    }
}
